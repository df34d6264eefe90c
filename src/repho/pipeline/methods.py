"""The methods ``repho benchmark`` / ``repho batch`` can run on one input, by name.

Each is ``fn(input_path, run_dir, budget_s, init, preset) -> None`` and leaves a finished run folder
(:func:`repho.pipeline.run_result.write_run_result`). ``kinematic`` is the input itself;
``baseline``, ``recover`` and ``track`` call the train / recover / track pipelines' ``run_for_benchmark`` entry point
(same signature; docs/architecture.md), which each pipeline module provides.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from pathlib import Path

from repho.data.loaders.registry import LoadOptions, load_sequence
from repho.errors import RephoError
from repho.pipeline.run_result import write_run_result

MethodFn = Callable[[Path, Path, float, "Path | None", str], None]


def kinematic(input_path: Path, run_dir: Path, budget_s: float, init: Path | None, preset: str) -> None:
    """The kinematic input as the output (no simulation; budget, init and preset unused)."""
    seq = load_sequence(input_path, None, LoadOptions()).sequence
    write_run_result(run_dir, seq, seq, None, None)


PIPELINE_ENTRIES = {
    "baseline": "repho.pipeline.train",
    "recover": "repho.pipeline.recover",
    "track": "repho.pipeline.track",
    "recover_no_backward": "repho.pipeline.recover_search:run_no_backward",
    "recover_no_kin_update": "repho.pipeline.recover_search:run_no_kinematic_update",
    "recover_no_adaptive": "repho.pipeline.recover_search:run_no_adaptive_sampling",
}
"""Method -> module whose ``run_for_benchmark`` runs it (``repho train`` / ``repho recover``), or
``module:function`` for another entry of the same signature. ``track`` is the sampling tracker's
baseline (one forward search over the input, no buffers, no backward direction, no target
updates); the ``recover_no_*`` methods are the ablations of the recovery on the sampling tracker."""

METHODS = ("kinematic",) + tuple(PIPELINE_ENTRIES)
"""Method names in table order."""


def method_fn(name: str) -> MethodFn:
    """The function of a method name; an unknown or unavailable method raises RephoError."""
    if name == "kinematic":
        return kinematic
    if name not in PIPELINE_ENTRIES:
        raise RephoError(f"--methods: unknown method {name!r}; choose from {', '.join(METHODS)}")
    module, _, attr = PIPELINE_ENTRIES[name].partition(":")
    try:
        fn = getattr(importlib.import_module(module), attr or "run_for_benchmark")
    except (ImportError, AttributeError):
        raise RephoError(f"--methods: {name} needs {module}.run_for_benchmark, which this build of repho "
                         "does not have yet") from None
    return fn


def check_methods(names: list[str]) -> list[str]:
    """Validate a method list (unknown or unavailable names raise RephoError before any work starts)."""
    if not names:
        raise RephoError("--methods: give at least one method")
    for name in names:
        method_fn(name)
    return names
