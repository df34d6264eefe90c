"""One (sequence, method) job of a benchmark or batch: run the method, evaluate, cache the result.

Jobs are resumable: a finished run folder (``result.npz``) is not run again, and its evaluation
(``metrics.json`` + ``curves.npz``) is reused while it is newer than the result and was made by
the current :data:`EVALUATION_VERSION`. :func:`run_jobs`
runs every job as a Ray task with its CPU / GPU request, on a local Ray instance by default or an
existing cluster (``address``).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from repho.errors import RephoError
from repho.eval.config import METRICS, MetricConfig
from repho.pipeline.evaluate import evaluate_path, summary
from repho.pipeline.methods import method_fn
from repho.pipeline.run_result import RESULT_NPZ, is_run_folder
from repho.presets import RunConfig
from repho.utils.atomic import atomic_path, write_text_atomic

METRICS_JSON = "metrics.json"
"""Evaluation of a finished run (``repho evaluate --json`` payload)."""
CURVES_NPZ = "curves.npz"
"""Per-frame curves of that evaluation (for plots)."""
EVALUATION_VERSION = 2
"""Stored in metrics.json; bumped when the per-sequence metrics change meaning, so older cached
evaluations are redone (2: SR-F on the counted segment, ``coverage``, 3D metrics on that segment)."""


@dataclass(frozen=True)
class Job:
    """One method on one input."""

    name: str
    """Sequence name (table row key, folder name)."""
    method: str
    """Method name (:mod:`repho.pipeline.methods`)."""
    input_path: Path
    """The kinematic input the method tracks."""
    gt_path: Path | None
    """Ground truth for the 3D metrics (None: user sequences without ground truth)."""
    run_dir: Path
    """The run folder of this job."""


@dataclass(frozen=True)
class Resources:
    """What each job asks Ray for, and where Ray runs."""

    cpus_per_job: float
    """CPUs per job (Ray ``num_cpus``)."""
    gpus_per_job: float
    """GPUs per job (Ray ``num_gpus``; 0 on CPU machines)."""
    address: str | None
    """Ray cluster address (``--address``); None starts a local Ray instance."""
    local_cpus: int | None
    """CPUs the local Ray instance may use (None: all); ignored with ``address``."""


def run_job(job: Job, budget_s: float, init: Path | None, run_cfg: RunConfig, cfg: MetricConfig = METRICS,
            body_models: Path | None = None) -> dict[str, Any]:
    """Run (unless finished) and evaluate (unless cached) one job; returns its metrics payload.

    ``run_cfg``: the methods' resolved config (preset and ``--set`` overrides); ``body_models``:
    SMPL-H model folder for the mesh human surface (None: collision geoms).
    """
    run_dir = Path(job.run_dir)
    if not is_run_folder(run_dir):
        method_fn(job.method)(Path(job.input_path), run_dir, budget_s, init, run_cfg)
    metrics_path, curves_path = run_dir / METRICS_JSON, run_dir / CURVES_NPZ
    result_time = (run_dir / RESULT_NPZ).stat().st_mtime
    if metrics_path.is_file() and curves_path.is_file() and metrics_path.stat().st_mtime >= result_time:
        cached = json.loads(metrics_path.read_text())
        if cached.get("evaluation_version") == EVALUATION_VERSION:
            return cached
    evaluation = evaluate_path(run_dir, job.gt_path, None, cfg, body_models)
    with atomic_path(curves_path) as tmp:
        with open(tmp, "wb") as fh:
            np.savez(fh, **evaluation.curves)
    payload = {**summary(evaluation), "evaluation_version": EVALUATION_VERSION}
    write_text_atomic(metrics_path, json.dumps(payload, indent=2) + "\n")
    return payload


def load_curves(job: Job) -> dict[str, np.ndarray]:
    """The cached per-frame curves of a finished job."""
    with np.load(Path(job.run_dir) / CURVES_NPZ) as npz:
        return {k: npz[k] for k in npz.files}


def run_jobs(jobs: list[Job], budget_s: float, init: Path | None, run_cfg: RunConfig, resources: Resources,
             cfg: MetricConfig = METRICS, on_done=None, body_models: Path | None = None) -> list[dict[str, Any]]:
    """Run every job as a Ray task; results in job order. ``on_done(job, payload)`` after each.

    A user error in a job (RephoError) stops the whole run with that message prefixed by
    ``method/name``; finished jobs stay cached, so running again resumes.
    """
    import ray

    started = False
    if not ray.is_initialized():
        if resources.address:
            ray.init(address=resources.address, log_to_driver=False)
        else:
            # a local instance serves this machine only: bind it to the loopback address
            ray.init(num_cpus=resources.local_cpus, include_dashboard=False, log_to_driver=False,
                     _node_ip_address="127.0.0.1")
        started = True
    try:
        remote = ray.remote(run_job).options(num_cpus=resources.cpus_per_job, num_gpus=resources.gpus_per_job)
        pending = {remote.remote(job, budget_s, init, run_cfg, cfg, body_models): i for i, job in enumerate(jobs)}
        results: list[dict[str, Any] | None] = [None] * len(jobs)
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            i = pending.pop(done[0])
            try:
                results[i] = ray.get(done[0])
            except ray.exceptions.RayTaskError as exc:
                cause = getattr(exc, "cause", None)
                if isinstance(cause, RephoError):
                    raise RephoError(f"{jobs[i].method}/{jobs[i].name}: {cause}") from None
                raise
            if on_done is not None:
                on_done(jobs[i], results[i])
        return results
    finally:
        if started:
            ray.shutdown()
