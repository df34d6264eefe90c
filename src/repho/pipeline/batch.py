"""``repho batch``: one method on many user sequences (no ground truth), as Ray tasks, resumable.

Layout of ``--out DIR``: ``DIR/runs/<method>/<input>/`` run folders (+ metrics.json, curves.npz),
``DIR/table.md`` / ``table.json`` (success and plausibility; 3D columns stay empty) and ``DIR/plots/``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from repho.data.loaders.registry import LoadOptions, load_sequence
from repho.errors import RephoError
from repho.eval.config import METRICS, MetricConfig
from repho.pipeline.benchmark import clip_names, config_label, write_report
from repho.pipeline.jobs import Job, Resources, run_jobs
from repho.pipeline.methods import check_methods
from repho.presets import resolve


def batch(inputs: tuple[Path, ...], out: Path, methods: tuple[str, ...], budget_minutes: float,
          init: Path | None, preset: str, resources: Resources, cfg: MetricConfig = METRICS,
          on_done=None, body_models: Path | None = None, overrides: dict[str, Any] | None = None) -> dict[str, Any]:
    """Run ``methods`` on every input and write the summary; returns the table.json content.

    ``body_models``: SMPL-H model folder for the mesh human surface (None: collision geoms);
    ``overrides``: dotted-key config overrides (``--set``) on top of ``preset``, for every method.
    """
    if not inputs:
        raise RephoError("INPUTS: give at least one input sequence")
    if budget_minutes <= 0:
        raise RephoError(f"--budget: must be positive minutes, got {budget_minutes}")
    check_methods(list(methods))
    overrides = dict(overrides or {})
    run_cfg = resolve(preset, overrides)
    fps_of = {}
    for name, path in zip(clip_names(inputs), inputs):
        fps_of[name] = load_sequence(path, None, LoadOptions()).sequence.fps
    jobs = [Job(name, m, Path(path), None, Path(out) / "runs" / m / name)
            for m in methods for name, path in zip(clip_names(inputs), inputs)]
    payloads = run_jobs(jobs, budget_minutes * 60.0, init, run_cfg, resources, cfg, on_done, body_models)
    title = f"Batch: {len(inputs)} sequences, budget {budget_minutes:g} min per run, {config_label(preset, overrides)}"
    return write_report(out, methods, jobs, payloads, fps_of, title, cfg, body_models)
