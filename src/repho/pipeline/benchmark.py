"""``repho benchmark``: noisy inputs from clean clips, every method with the same budget, one table.

Layout of ``--out DIR`` (every step resumable: existing inputs, finished runs and cached
evaluations are kept)::

    DIR/inputs/<clip>/gt.npz, noisy.npz    the clean clip and its noisy version (eval/noise.py)
    DIR/runs/<method>/<clip>/               one run folder per (clip, method) + metrics.json, curves.npz
    DIR/table.md, DIR/table.json            Table S.4 widened with coverage, 3D and plausibility columns
                                            (3D on each method's own segment: Table 1 protocol), and
                                            3D metrics on the intersection with the baseline's
                                            segment (Table 2 / S.6 protocol) when ``baseline`` ran
    DIR/segments.md                         the counted successful segment per (clip, method), as
                                            Table S.5, and its intersection with the baseline's, as S.6
    DIR/plots/                              bars per method, per-clip error curves and contact timelines
    DIR/intersection_cache.json             the Table 2 pairs already scored (reused while both runs'
                                            results, the frames and the scoring settings are the same)

With several noise draws (``--draws N``) every draw is such a folder, ``DIR/draw<d>/`` (the folder
``--seed S+d`` alone would write), and ``DIR/table.md`` / ``DIR/table.json`` / ``DIR/plots/methods.png``
pool them: each method over every (draw, clip) run, and its SR-B / SR-F per draw beside the pooled one.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from repho.data.loaders.registry import LoadOptions, load_sequence
from repho.data.sequence import load, save
from repho.errors import RephoError
from repho.eval import plots
from repho.eval.config import METRICS, MetricConfig
from repho.eval.noise import NO_NOISE, add_noise, check_level
from repho.eval.report import INTERSECTION_COLUMNS, SequenceEvaluation, aggregate, aggregate_accuracy, markdown_table
from repho.eval.success import counted_segment, intersection, segments
from repho.pipeline.evaluate import accuracy_on_run
from repho.pipeline.jobs import EVALUATION_VERSION, Job, Resources, load_curves, run_jobs
from repho.pipeline.methods import check_methods
from repho.pipeline.run_result import RESULT_NPZ
from repho.presets import resolve
from repho.utils.atomic import write_text_atomic


BASELINE = "baseline"
"""The method whose successful frames the Table 2 protocol intersects with (InterMimic's place in the
paper's Table 2 and Table S.6)."""

TABLE1_NOTE = (
    "SR-F: frames of each clip's one counted successful segment (its longest successful run, as in "
    "Table S.5) over all frames; SR-B: clips whose counted segment covers every frame; Coverage: "
    "successful frames in any simulated piece (kinematic fallback between pieces) over all frames. "
    "Success: S.6 rules vs each method's input. 3D metrics on each method's own counted segment "
    "(Table 1 protocol; VisTracker alignment); plausibility on all frames (docs/metrics.md)."
)
"""Explanation printed under the main table of table.md."""
TABLE2_NOTE = (
    "Per clip, the frames inside both the method's and the baseline's counted segments (segments.md, "
    "Table S.6 layout); both rows of a pair are scored on the same frames, the similarity alignment "
    "refitted on them. Frames: scored frames over all clips (ground-truth-valid frames only)."
)
"""Explanation printed under the Table 2 protocol table."""


@dataclass(frozen=True)
class BenchmarkPlan:
    """What ``repho benchmark`` runs."""

    clips: tuple[Path, ...]
    """Clean input clips (any supported format); their noisy versions are the methods' input."""
    noise: str
    """Noise level (``low``, ``medium``, ``high``)."""
    seed: int
    """Noise seed (clip k uses ``seed + k``; with :attr:`draws`, draw d's clip k ``seed + d + k``)."""
    budget_minutes: float
    """Wall-clock budget per (clip, method) run, minutes (the same for every method)."""
    methods: tuple[str, ...]
    """Methods in table order (``kinematic``, ``baseline``, ``recover``)."""
    out: Path
    """Output folder."""
    init: Path | None
    """Pre-trained policy checkpoint (pi_pre) handed to the learning methods."""
    preset: str
    """Config preset of the methods."""
    overrides: dict[str, Any] = field(default_factory=dict)
    """Dotted-key config overrides (``--set``) on top of ``preset``, the same for every method."""
    body_models: Path | None = None
    """SMPL-H model folder: human metrics on the SMPL-H mesh (None: the humanoid's collision geoms)."""
    draws: int = 1
    """Noise draws: draw d is the benchmark with noise seed ``seed + d`` in ``out/draw<d>``, and
    ``out``'s table pools them (1: one draw, in ``out`` itself)."""


def config_label(preset: str, overrides: dict[str, Any]) -> str:
    """The config a table was made with, for its title: ``preset cpu`` and any ``--set`` overrides."""
    return f"preset {preset}" + "".join(f", --set {k}={json.dumps(v)}" for k, v in overrides.items())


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


def _span(frames) -> tuple[str, str]:
    """(start, end inclusive) of a one-run (T,) bool mask as table cells; – when empty."""
    seg = counted_segment(frames)
    return ("–", "–") if seg is None else (str(seg[0]), str(seg[1] - 1))


INTERSECTION_CACHE = "intersection_cache.json"
"""File of :func:`intersection_block`'s cache in a benchmark folder."""


def _pair_key(job: Job, base_job: Job, seg: list[int] | None, cfg: MetricConfig,
              body_models: Path | None) -> dict[str, Any]:
    """What one clip's Table 2 pair depends on: both runs' results and the gt files (path and
    modification time), the intersection (one interval), the metric settings and the body models."""
    def stamp(path: Path | None) -> list | None:
        return None if path is None else [str(path), Path(path).stat().st_mtime_ns]

    return {"results": [stamp(Path(j.run_dir) / RESULT_NPZ) for j in (job, base_job)],
            "gt": [stamp(j.gt_path) for j in (job, base_job)],
            "segment": seg, "metric_config": repr(cfg), "evaluation_version": EVALUATION_VERSION,
            "body_models": None if body_models is None else str(body_models)}


def _read_cache(path: Path | None) -> dict[str, Any]:
    if path is None or not path.is_file():
        return {}
    try:
        cached = json.loads(path.read_text())
    except (OSError, ValueError):
        return {}  # a damaged cache is scored again, never trusted
    return cached if isinstance(cached, dict) else {}


def intersection_block(jobs: Sequence[Job], evaluations: Sequence[SequenceEvaluation], cfg: MetricConfig = METRICS,
                       body_models: Path | None = None, cache: Path | None = None) -> dict[str, dict[str, Any]] | None:
    """Table 2 / S.6 protocol: per method other than :data:`BASELINE`, the 3D metrics of that method
    and of the baseline, both on the frames inside both methods' counted segments, over the clips
    both ran (aggregated as :func:`repho.eval.report.aggregate_accuracy`). None when the baseline
    did not run.

    Returns method -> ``{"method": metrics, "baseline": metrics, "segments": clip -> [start, end]
    or None, "clips": clip -> {"method": metrics, "baseline": metrics}}`` (``clips``: each clip's
    pair, which the aggregates are made of).

    ``cache``: a JSON file of pairs already scored (:data:`INTERSECTION_CACHE`); a pair is reused
    while everything it depends on (:func:`_pair_key`) is unchanged, else scored again, and the file
    is rewritten with this call's pairs.
    """
    baseline = {job.name: (job, ev) for job, ev in zip(jobs, evaluations) if job.method == BASELINE}
    if not baseline:
        return None
    cached, scored = _read_cache(cache), {}
    pairs: dict[str, dict[str, Any]] = {}
    for job, ev in zip(jobs, evaluations):
        if job.method == BASELINE or job.name not in baseline:
            continue
        base_job, base_ev = baseline[job.name]
        frames = intersection(ev.success, base_ev.success)
        pair = pairs.setdefault(job.method, {"segments": {}, "clips": {}})
        seg = counted_segment(frames)
        seg = None if seg is None else [seg[0], seg[1] - 1]
        pair["segments"][job.name] = seg
        key, entry = _pair_key(job, base_job, seg, cfg, body_models), f"{job.method}/{job.name}"
        old = cached.get(entry)
        if isinstance(old, dict) and old.get("key") == key:
            clip_pair = old["pair"]
        else:
            clip_pair = {
                "method": accuracy_on_run(job.run_dir, job.gt_path, frames, cfg, body_models),
                "baseline": accuracy_on_run(base_job.run_dir, base_job.gt_path, frames, cfg, body_models),
            }
        pair["clips"][job.name] = clip_pair
        scored[entry] = {"key": key, "pair": clip_pair}
    if cache is not None:
        write_text_atomic(cache, json.dumps(scored, indent=1, default=float) + "\n")
    return {m: _aggregated_pair(p) for m, p in pairs.items()}


def _aggregated_pair(pair: dict[str, Any]) -> dict[str, Any]:
    """One method's intersection entry from its ``segments`` and per-clip ``clips`` pairs."""
    clips = pair["clips"].values()
    return {"method": aggregate_accuracy([c["method"] for c in clips]),
            "baseline": aggregate_accuracy([c["baseline"] for c in clips]),
            "segments": pair["segments"], "clips": pair["clips"]}


def pool_intersection_blocks(blocks: Sequence[dict[str, dict[str, Any]] | None],
                             prefixes: Sequence[str]) -> dict[str, dict[str, Any]] | None:
    """Several draws' :func:`intersection_block` results as one, each clip's pair as its draw scored
    it, renamed ``prefix/clip`` (what :func:`intersection_block` gives on the pooled runs, without
    scoring them again). None when the baseline did not run."""
    if any(block is None for block in blocks):
        return None
    pooled: dict[str, dict[str, Any]] = {}
    for prefix, block in zip(prefixes, blocks):
        for method, pair in block.items():
            entry = pooled.setdefault(method, {"segments": {}, "clips": {}})
            for name, seg in pair["segments"].items():
                entry["segments"][f"{prefix}/{name}"] = seg
                entry["clips"][f"{prefix}/{name}"] = pair["clips"][name]
    return {m: _aggregated_pair(p) for m, p in pooled.items()}


def _table2_markdown(block: dict[str, dict[str, Any]] | None) -> str:
    head = "## Each method and the baseline on the frames where both succeed (Table 2 / S.6 protocol)\n\n"
    if block is None:
        return head + (f"No `{BASELINE}` run in this benchmark: the 3D metrics on the intersection with the "
                       "baseline's successful frames are omitted.\n")
    if not block:
        return head + f"Only `{BASELINE}` ran: there is no other method to intersect with.\n"
    rows = {}
    for method, pair in block.items():
        rows[f"{method} on {method} ∩ {BASELINE}"] = pair["method"]
        rows[f"{BASELINE} on {method} ∩ {BASELINE}"] = pair["baseline"]
    return head + markdown_table(rows, INTERSECTION_COLUMNS) + "\n" + TABLE2_NOTE + "\n"


def _segments_markdown(jobs: Sequence[Job], evaluations: Sequence[SequenceEvaluation],
                       block: dict[str, dict[str, Any]] | None) -> str:
    lines = ["# Successful segments", "", "## The segment SR-F counts, per (clip, method) (Table S.5 layout)", "",
             "| Sequence | Method | Start Frame | End Frame | All successful pieces |", "|---|---|---:|---:|---|"]
    for job, ev in zip(jobs, evaluations):
        start, end = _span(ev.segment)
        pieces = ", ".join(f"{a}-{b}" for a, b in segments(ev.success)) or "–"
        lines.append(f"| {job.name} | {job.method} | {start} | {end} | {pieces} |")
    if block:
        lines += ["", f"## Intersection with the `{BASELINE}` segment (Table S.6 layout)", "",
                  "| Sequence | Method | Start Frame | End Frame |", "|---|---|---:|---:|"]
        for method, pair in block.items():
            for name, seg in pair["segments"].items():
                start, end = ("–", "–") if seg is None else (str(seg[0]), str(seg[1]))
                lines.append(f"| {name} | {method} ∩ {BASELINE} | {start} | {end} |")
    return "\n".join(lines) + "\n"


def write_report(out: Path, methods: tuple[str, ...], jobs: list[Job], payloads: list[dict[str, Any]],
                 fps_of: dict[str, float], title: str, cfg: MetricConfig = METRICS,
                 body_models: Path | None = None) -> dict[str, Any]:
    """table.md, table.json, segments.md and plots/ from finished jobs; returns the table.json content.

    ``cfg`` / ``body_models``: how the Table 2 protocol block rescores the runs on the intersections
    (the same settings the jobs were evaluated with)."""
    per_method: dict[str, list[SequenceEvaluation]] = {m: [] for m in methods}
    per_clip: dict[str, dict[str, dict]] = {}
    evaluations = []
    for job, payload in zip(jobs, payloads):
        ev = _evaluation(job, payload)
        evaluations.append(ev)
        per_method[job.method].append(ev)
        per_clip.setdefault(job.name, {})[job.method] = ev.curves
    rows = {m: aggregate(evs) for m, evs in per_method.items() if evs}
    block = intersection_block(jobs, evaluations, cfg, body_models, Path(out) / INTERSECTION_CACHE)
    table = {
        "title": title,
        "methods": rows,
        "intersection": block,
        "sequences": {f"{job.method}/{job.name}": payload for job, payload in zip(jobs, payloads)},
    }
    write_text_atomic(Path(out) / "table.json", json.dumps(table, indent=2, default=float) + "\n")
    write_text_atomic(Path(out) / "table.md", f"# {title}\n\n"
                      "## Each method on its own successful segment (Table 1 protocol)\n\n" + markdown_table(rows) +
                      "\n" + TABLE1_NOTE + "\n\n" + _table2_markdown(block))
    write_text_atomic(Path(out) / "segments.md", _segments_markdown(jobs, evaluations, block))
    plot_dir = Path(out) / "plots"
    plots.plot_method_bars(rows, plot_dir / "methods.png")
    for name, curves in per_clip.items():
        plots.plot_error_curves(curves, fps_of[name], name, plot_dir / f"{name}_errors.png")
        plots.plot_contact_timelines(curves, fps_of[name], name, plot_dir / f"{name}_contacts.png")
    return table


DRAWS_NOTE = (
    "Pooled over the draws: SR-B over every (draw, clip) run, SR-F over all their frames, 3D metrics "
    "weighted by scored frames, plausibility averaged over the runs (each draw's own table is in its "
    "folder). Per draw: SR-B / SR-F of that draw alone; the range is the lowest and highest SR-F."
)
"""Explanation printed under the pooled tables of a several-draw table.md."""


def _per_draw_markdown(methods: tuple[str, ...], per_draw: dict[str, list[dict[str, Any]]]) -> str:
    seeds = [d["seed"] for d in next(iter(per_draw.values()))]
    lines = ["| Method | " + " | ".join(f"draw {k} (seed {s})" for k, s in enumerate(seeds)) + " | SR-F range |",
             "|---|" + "---:|" * (len(seeds) + 1)]
    for method in methods:
        draws = per_draw[method]
        cells = [f"{d['sr_b']:.1f} / {d['sr_f']:.1f}" for d in draws]
        srf = [d["sr_f"] for d in draws]
        lines.append(f"| {method} | " + " | ".join(cells) + f" | {min(srf):.1f}-{max(srf):.1f} |")
    return "\n".join(lines) + "\n"


def write_draws_report(plan: BenchmarkPlan, jobs: list[Job], payloads: list[dict[str, Any]],
                       tables: list[dict[str, Any]]) -> dict[str, Any]:
    """The pooled table.md, table.json, segments.md and plots/methods.png of a several-draw benchmark
    in ``plan.out``; returns the table.json content.

    ``jobs``: every draw's jobs, named ``draw<d>/<clip>``, with their ``payloads``; ``tables``: each
    draw's own table.json content, in draw order. The Table 2 block pools the draws' own blocks
    (:func:`pool_intersection_blocks`)."""
    evaluations = [_evaluation(job, payload) for job, payload in zip(jobs, payloads)]
    rows = {m: aggregate([ev for job, ev in zip(jobs, evaluations) if job.method == m]) for m in plan.methods}
    block = pool_intersection_blocks([t["intersection"] for t in tables], [f"draw{d}" for d in range(len(tables))])
    per_draw = {m: [{"seed": plan.seed + d, "sr_b": t["methods"][m]["sr_b"], "sr_f": t["methods"][m]["sr_f"]}
                    for d, t in enumerate(tables)] for m in plan.methods}
    title = _title(plan, len(plan.clips))
    table = {
        "title": title,
        "draws": [{"seed": plan.seed + d, "folder": f"draw{d}"} for d in range(plan.draws)],
        "methods": rows,
        "per_draw": per_draw,
        "intersection": block,
        "sequences": {f"{job.method}/{job.name}": payload for job, payload in zip(jobs, payloads)},
    }
    out = Path(plan.out)
    write_text_atomic(out / "table.json", json.dumps(table, indent=2, default=float) + "\n")
    write_text_atomic(out / "table.md", f"# {title}\n\n"
                      "## Each method on its own successful segment, all draws (Table 1 protocol)\n\n" +
                      markdown_table(rows) + "\n## SR-B / SR-F per draw\n\n" +
                      _per_draw_markdown(plan.methods, per_draw) + "\n" + DRAWS_NOTE + " " + TABLE1_NOTE +
                      "\n\n" + _table2_markdown(block))
    write_text_atomic(out / "segments.md", _segments_markdown(jobs, evaluations, block))
    plots.plot_method_bars(rows, out / "plots" / "methods.png")
    return table


def draw_plans(plan: BenchmarkPlan) -> list[BenchmarkPlan]:
    """The one-draw benchmarks of ``plan``: itself for one draw, else draw d with noise seed
    ``seed + d`` in ``out/draw<d>``."""
    if plan.draws == 1:
        return [plan]
    return [replace(plan, seed=plan.seed + d, out=Path(plan.out) / f"draw{d}", draws=1) for d in range(plan.draws)]


def _title(plan: BenchmarkPlan, clips: int) -> str:
    draws = "" if plan.draws == 1 else f", {plan.draws} noise draws (seeds {plan.seed}-{plan.seed + plan.draws - 1})"
    return (f"Benchmark: {clips} clips, noise {plan.noise}{draws}, budget {plan.budget_minutes:g} min per run, "
            f"{config_label(plan.preset, plan.overrides)}")


def benchmark(plan: BenchmarkPlan, resources: Resources, cfg: MetricConfig = METRICS, on_done=None) -> dict[str, Any]:
    """Run the whole benchmark (resumable) and return the table.json content (with several draws,
    the pooled one; every draw's own is in its folder). All runs of all draws share one Ray pool."""
    if not plan.clips:
        raise RephoError("--clips: give at least one clip")
    if plan.budget_minutes <= 0:
        raise RephoError(f"--budget: must be positive minutes, got {plan.budget_minutes}")
    if plan.draws < 1:
        raise RephoError(f"--draws: must be at least 1, got {plan.draws}")
    if plan.draws > 1 and plan.noise == NO_NOISE:
        raise RephoError(f"--draws: the clean clips (--noise {NO_NOISE}) have one draw, got {plan.draws}")
    check_methods(list(plan.methods))
    missing = [str(c) for c in plan.clips if not Path(c).exists()]
    if missing:
        raise RephoError(f"--clips: {missing[0]}: not found" + (f" (and {len(missing) - 1} more)" if len(missing) > 1 else ""))
    run_cfg = resolve(plan.preset, plan.overrides)
    draws = [(one, prepare_inputs(one)) for one in draw_plans(plan)]
    jobs = [plan_jobs(one, inputs) for one, inputs in draws]
    pooled = [job if plan.draws == 1 else replace(job, name=f"draw{d}/{job.name}")
              for d, draw_jobs in enumerate(jobs) for job in draw_jobs]
    payloads = run_jobs(pooled, plan.budget_minutes * 60.0, plan.init, run_cfg, resources, cfg, on_done,
                        plan.body_models)
    tables, start = [], 0
    for (one, inputs), draw_jobs in zip(draws, jobs):
        fps_of = {name: load(gt).fps for name, gt, _ in inputs}
        tables.append(write_report(one.out, one.methods, draw_jobs, payloads[start:start + len(draw_jobs)], fps_of,
                                   _title(one, len(inputs)), cfg, one.body_models))
        start += len(draw_jobs)
    if plan.draws == 1:
        return tables[0]
    return write_draws_report(plan, pooled, payloads, tables)
