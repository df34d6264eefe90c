"""The methods ``repho benchmark`` / ``repho batch`` can run on one input, by name.

Each is ``fn(input_path, run_dir, budget_s, init, cfg) -> None`` (``cfg`` the resolved
:class:`repho.presets.RunConfig`, the same for every method of a run) and leaves a finished run folder
(:func:`repho.pipeline.run_result.write_run_result`). ``kinematic`` is the input itself;
``baseline``, ``recover`` and ``track`` call the train / recover / track (or baseline_search) pipelines'
``run_for_benchmark`` entry point
(same signature; docs/architecture.md), which each pipeline module provides.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from pathlib import Path

from repho.data.loaders.registry import LoadOptions, load_sequence
from repho.errors import RephoError
from repho.pipeline.run_result import write_run_result
from repho.presets import RunConfig

MethodFn = Callable[[Path, Path, float, "Path | None", RunConfig], None]


def kinematic(input_path: Path, run_dir: Path, budget_s: float, init: Path | None, cfg: RunConfig) -> None:
    """The kinematic input as the output (no simulation; budget, init and config unused)."""
    seq = load_sequence(input_path, None, LoadOptions()).sequence
    write_run_result(run_dir, seq, seq, None, None)


PIPELINE_ENTRIES: dict[str, str | dict[str, str]] = {
    "baseline": {"ppo": "repho.pipeline.train", "sampling": "repho.pipeline.baseline_search"},
    "recover": {"ppo": "repho.pipeline.recover", "sampling": "repho.pipeline.recover_search"},
    "track": "repho.pipeline.track",
    "recover_no_backward": "repho.pipeline.recover_search:run_no_backward",
    "recover_no_kin_update": "repho.pipeline.recover_search:run_no_kinematic_update",
    "recover_no_adaptive": "repho.pipeline.recover_search:run_no_adaptive_sampling",
}
"""Method -> the module whose ``run_for_benchmark`` runs it, or ``module:function`` for another
entry of the same signature; a dict picks the entry by the config's tracker
(``search_recovery.tracker``). ``baseline`` is the tracker without the paper's mechanism: RSI-trained
PPO (``repho train``), or on the sampling tracker the recovery's result pass alone
(pipeline/baseline_search.py: the forward search over the input with the same restart rule as the
recovery, no buffers, no backward direction, no target updates; ``track`` is one forward search
without restarts); ``recover`` is ``repho recover``
on the same tracker; the ``recover_no_*`` methods are the ablations of the recovery on the
sampling tracker."""

METHODS = ("kinematic",) + tuple(PIPELINE_ENTRIES)
"""Method names in table order."""


def _entry(name: str, spec: str) -> MethodFn:
    module, _, attr = spec.partition(":")
    try:
        return getattr(importlib.import_module(module), attr or "run_for_benchmark")
    except (ImportError, AttributeError):
        raise RephoError(f"--methods: {name} needs {module}.{attr or 'run_for_benchmark'}, which this build of "
                         "repho does not have yet") from None


def method_fn(name: str) -> MethodFn:
    """The function of a method name; an unknown or unavailable method raises RephoError."""
    if name == "kinematic":
        return kinematic
    if name not in PIPELINE_ENTRIES:
        raise RephoError(f"--methods: unknown method {name!r}; choose from {', '.join(METHODS)}")
    spec = PIPELINE_ENTRIES[name]
    if isinstance(spec, str):
        return _entry(name, spec)
    by_tracker = {tracker: _entry(name, entry) for tracker, entry in spec.items()}

    def run(input_path: Path, run_dir: Path, budget_s: float, init: Path | None, cfg: RunConfig) -> None:
        by_tracker[cfg.search_recovery.tracker](input_path, run_dir, budget_s, init, cfg)

    return run


def check_methods(names: list[str]) -> list[str]:
    """Validate a method list (unknown or unavailable names raise RephoError before any work starts)."""
    if not names:
        raise RephoError("--methods: give at least one method")
    for name in names:
        method_fn(name)
    return names
