"""``repho benchmark``: noisy inputs from clean clips, every method with the same budget, one table.

Layout of ``--out DIR`` (every step resumable: existing inputs, finished runs and cached
evaluations are kept)::

    DIR/inputs/<clip>/gt.npz, noisy.npz    the clean clip and its noisy version (eval/noise.py)
    DIR/runs/<method>/<clip>/               one run folder per (clip, method) + metrics.json, curves.npz
    DIR/table.md, DIR/table.json            Table S.4 widened with 3D and plausibility columns
    DIR/segments.md                         successful segments per (clip, method), as Table S.5
    DIR/plots/                              bars per method, per-clip error curves and contact timelines
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from repho.data.loaders.registry import LoadOptions, load_sequence
from repho.data.sequence import load, save
from repho.errors import RephoError
from repho.eval import plots
from repho.eval.config import METRICS, MetricConfig
from repho.eval.noise import add_noise, check_level
from repho.eval.report import SequenceEvaluation, aggregate, markdown_table
from repho.pipeline.jobs import Job, Resources, load_curves, run_jobs
from repho.pipeline.methods import check_methods
from repho.utils.atomic import write_text_atomic


@dataclass(frozen=True)
class BenchmarkPlan:
    """What ``repho benchmark`` runs."""

    clips: tuple[Path, ...]
    """Clean input clips (any supported format); their noisy versions are the methods' input."""
    noise: str
    """Noise level (``low``, ``medium``, ``high``)."""
    seed: int
    """Noise seed (clip k uses ``seed + k``)."""
    budget_minutes: float
    """Wall-clock budget per (clip, method) run, minutes (the same for every method)."""
    methods: tuple[str, ...]
    """Methods in table order (``kinematic``, ``baseline``, ``recover``)."""
    out: Path
    """Output folder."""
    init: Path | None
    """Pre-trained policy checkpoint (pi_pre) handed to the learning methods."""
    preset: str
    """Config preset of the learning methods."""
    body_models: Path | None = None
    """SMPL-H model folder: human metrics on the SMPL-H mesh (None: the humanoid's collision geoms)."""


def clip_names(paths: tuple[Path, ...]) -> list[str]:
    """Folder-safe unique names (file stem, ``_2``, ``_3``... on repeats)."""
    names: list[str] = []
    for p in paths:
        base = Path(p).stem or Path(p).name
        name, k = base, 2
        while name in names:
            name, k = f"{base}_{k}", k + 1
        names.append(name)
    return names


def prepare_inputs(plan: BenchmarkPlan) -> list[tuple[str, Path, Path]]:
    """(name, gt path, noisy path) per clip, writing the ones that do not exist yet."""
    check_level(plan.noise)
    out = []
    for k, (name, clip) in enumerate(zip(clip_names(plan.clips), plan.clips)):
        folder = Path(plan.out) / "inputs" / name
        gt_path, noisy_path = folder / "gt.npz", folder / "noisy.npz"
        if not gt_path.is_file():
            save(load_sequence(clip, None, LoadOptions()).sequence, gt_path)
        if not noisy_path.is_file():
            save(add_noise(load(gt_path), plan.noise, plan.seed + k), noisy_path)
        out.append((name, gt_path, noisy_path))
    return out


def plan_jobs(plan: BenchmarkPlan, inputs: list[tuple[str, Path, Path]]) -> list[Job]:
    """One job per (clip, method)."""
    return [Job(name, method, noisy, gt, Path(plan.out) / "runs" / method / name)
            for method in plan.methods for name, gt, noisy in inputs]


def _evaluation(job: Job, payload: dict[str, Any]) -> SequenceEvaluation:
    curves = load_curves(job)
    return SequenceEvaluation(metrics=payload, success=curves["success"].astype(bool),
                              failures=payload["failures"], curves=curves)


def write_report(out: Path, methods: tuple[str, ...], jobs: list[Job], payloads: list[dict[str, Any]],
                 fps_of: dict[str, float], title: str) -> dict[str, Any]:
    """table.md, table.json, segments.md and plots/ from finished jobs; returns the table.json content."""
    per_method: dict[str, list[SequenceEvaluation]] = {m: [] for m in methods}
    per_clip: dict[str, dict[str, dict]] = {}
    for job, payload in zip(jobs, payloads):
        ev = _evaluation(job, payload)
        per_method[job.method].append(ev)
        per_clip.setdefault(job.name, {})[job.method] = ev.curves
    rows = {m: aggregate(evs) for m, evs in per_method.items() if evs}
    table = {
        "title": title,
        "methods": rows,
        "sequences": {f"{job.method}/{job.name}": payload for job, payload in zip(jobs, payloads)},
    }
    write_text_atomic(Path(out) / "table.json", json.dumps(table, indent=2, default=float) + "\n")
    write_text_atomic(Path(out) / "table.md", f"# {title}\n\n" + markdown_table(rows) +
                      "\nSR-B / SR-F: S.6 rules vs each method's input; 3D metrics on successful frames "
                      "(VisTracker protocol); plausibility on all frames (docs/metrics.md).\n")
    seg_lines = ["| Sequence | Method | Start Frame | End Frame |", "|---|---|---:|---:|"]
    for job, payload in zip(jobs, payloads):
        for seg in filter(None, payload["segments"].split(";")):
            start, end = seg.split("-")
            seg_lines.append(f"| {job.name} | {job.method} | {start} | {end} |")
    write_text_atomic(Path(out) / "segments.md", "# Successful segments (Table S.5 layout)\n\n" +
                      "\n".join(seg_lines) + "\n")
    plot_dir = Path(out) / "plots"
    plots.plot_method_bars(rows, plot_dir / "methods.png")
    for name, curves in per_clip.items():
        plots.plot_error_curves(curves, fps_of[name], name, plot_dir / f"{name}_errors.png")
        plots.plot_contact_timelines(curves, fps_of[name], name, plot_dir / f"{name}_contacts.png")
    return table


def benchmark(plan: BenchmarkPlan, resources: Resources, cfg: MetricConfig = METRICS, on_done=None) -> dict[str, Any]:
    """Run the whole benchmark (resumable) and return the table.json content."""
    if not plan.clips:
        raise RephoError("--clips: give at least one clip")
    if plan.budget_minutes <= 0:
        raise RephoError(f"--budget: must be positive minutes, got {plan.budget_minutes}")
    check_methods(list(plan.methods))
    missing = [str(c) for c in plan.clips if not Path(c).exists()]
    if missing:
        raise RephoError(f"--clips: {missing[0]}: not found" + (f" (and {len(missing) - 1} more)" if len(missing) > 1 else ""))
    inputs = prepare_inputs(plan)
    jobs = plan_jobs(plan, inputs)
    payloads = run_jobs(jobs, plan.budget_minutes * 60.0, plan.init, plan.preset, resources, cfg, on_done,
                        plan.body_models)
    fps_of = {name: load(gt).fps for name, gt, _ in inputs}
    title = f"Benchmark: {len(inputs)} clips, noise {plan.noise}, budget {plan.budget_minutes:g} min per run"
    return write_report(plan.out, plan.methods, jobs, payloads, fps_of, title)
