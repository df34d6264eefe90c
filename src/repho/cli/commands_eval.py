"""``repho evaluate``, ``repho benchmark``, ``repho batch`` and ``repho curves``."""

from __future__ import annotations

from pathlib import Path

import typer

from repho.cli.output import emit
from repho.cli.shared_options import INIT_HELP, METHODS_SET_HELP

BODY_HELP = ("Folder of SMPL-H model files (or $REPHO_BODY_MODELS): the human surface becomes the SMPL-H "
             "mesh instead of the humanoid's collision geoms.")

EXTRA = {"allow_extra_args": True, "ignore_unknown_options": False}
"""Lets ``--clips a b c`` take several paths: the ones after the first arrive as extra arguments."""


def _fmt(value: object) -> str:
    return f"{value:.3f}" if isinstance(value, float) else str(value)


def _paths(first: list[Path], extra: list[str]) -> tuple[Path, ...]:
    items = [str(p) for p in first] + list(extra)
    return tuple(Path(part) for item in items for part in item.split(",") if part)


def _methods(text: str) -> tuple[str, ...]:
    return tuple(m.strip() for m in text.split(",") if m.strip())


def _resources(address: str | None, cpus: int | None, cpus_per_run: float, gpus_per_run: float):
    from repho.pipeline.jobs import Resources

    return Resources(cpus_per_job=cpus_per_run, gpus_per_job=gpus_per_run, address=address, local_cpus=cpus)


def _overrides(items: list[str]) -> dict:
    from repho.presets import parse_overrides

    return parse_overrides(items)


def _progress(job, payload) -> None:
    print(f"done {job.method}/{job.name}: SR-F {payload['sr_f']:.1f}% (segment {payload['segment'] or 'none'}), "
          f"coverage {payload['coverage']:.1f}%", flush=True)


def register(app: typer.Typer) -> None:
    """Add ``evaluate``, ``benchmark``, ``batch`` and ``curves`` to the app."""

    @app.command("curves", context_settings=EXTRA)
    def curves_cmd(
        ctx: typer.Context,
        runs: list[Path] = typer.Argument(..., metavar="RUN...", help="Run folders of repho train / recover."),
        out: Path = typer.Option(None, "--out", help="Write the curves as a PNG here."),
        as_json: bool = typer.Option(False, "--json", help="Print JSON."),
    ) -> None:
        """Learning curves: mean episode length and reward per epoch (start, end, max, growth)."""
        from repho.eval.curves import read_run_curves, run_summary

        folders = _paths(runs, ctx.args)
        summaries = [run_summary(f) for f in folders]
        if out is not None:
            from repho.eval.plots import plot_learning_curves

            plot_learning_curves({f.name: read_run_curves(f) for f in folders}, out)
        lines = []
        for s in summaries:
            lines.append(str(s["run"]))
            for tag, v in s.items():
                if isinstance(v, dict):
                    lines.append(f"  {tag}: {v['start']:.3f} -> {v['end']:.3f} (x{v['growth']:.2f}, max "
                                 f"{v['max']:.3f}) over {v['epochs']} epochs, {v['minutes']:.1f} min")
            if "fraction_tracked_from_frame_0" in s:
                lines.append(f"  tracked from frame 0: {100 * s['fraction_tracked_from_frame_0']:.1f} % of frames")
        emit({"runs": summaries}, as_json, lines)

    @app.command("evaluate")
    def evaluate_cmd(
        pred: Path = typer.Argument(..., metavar="PRED", help="A finished run folder or a sequence file."),
        gt: Path = typer.Option(None, "--gt", help="Ground-truth sequence for the 3D metrics."),
        ref: Path = typer.Option(None, "--ref", help="Kinematic reference for the S.6 failure rules "
                                 "(default: the run's input; for a plain file --gt, else the file itself)."),
        body_models: Path = typer.Option(None, "--body-models", help=BODY_HELP),
        as_json: bool = typer.Option(False, "--json", help="Print JSON."),
    ) -> None:
        """Success (SR-F, SR-B, coverage, segments), 3D accuracy vs --gt and physical plausibility of one result."""
        from repho.eval.config import METRICS
        from repho.pipeline.evaluate import evaluate_path, summary

        payload = summary(evaluate_path(pred, gt, ref, METRICS, body_models))
        lines = [f"{k}: {_fmt(v)}" for k, v in payload.items() if k != "failures"]
        emit(payload, as_json, lines)

    @app.command("benchmark", context_settings=EXTRA)
    def benchmark_cmd(
        ctx: typer.Context,
        clips: list[Path] = typer.Option(..., "--clips", help="Clean clips (several after one --clips, or comma-separated)."),
        noise: str = typer.Option("medium", "--noise", help="Noise level: none (the clean clips), low, medium or high."),
        budget: float = typer.Option(..., "--budget", help="Minutes per (clip, method) run, the same for every method."),
        methods: str = typer.Option("kinematic,baseline,recover", "--methods", help="Comma-separated methods."),
        out: Path = typer.Option(..., "--out", help="Output folder (resumable)."),
        init: Path = typer.Option(None, "--init", help="The learning methods' pi_pre. " + INIT_HELP),
        seed: int = typer.Option(0, "--seed", help="Noise seed (clip k uses seed + k)."),
        draws: int = typer.Option(1, "--draws", help="Noise draws: draw d is the benchmark with --seed SEED+d, "
                                  "in OUT/draw<d>; OUT/table.md pools them."),
        preset: str = typer.Option("cpu", "--preset", help="Config preset of the methods."),
        overrides: list[str] = typer.Option([], "--set", help=METHODS_SET_HELP),
        address: str = typer.Option(None, "--address", help="Ray cluster address (default: a local Ray)."),
        cpus: int = typer.Option(None, "--cpus", help="CPUs of the local Ray instance (default: all)."),
        cpus_per_run: float = typer.Option(1.0, "--cpus-per-run", help="CPUs each run asks Ray for."),
        gpus_per_run: float = typer.Option(0.0, "--gpus-per-run", help="GPUs each run asks Ray for."),
        body_models: Path = typer.Option(None, "--body-models", help=BODY_HELP),
        as_json: bool = typer.Option(False, "--json", help="Print table.json instead of table.md."),
    ) -> None:
        """Noisy inputs from clean clips, every method with the same budget, Table S.4 widened."""
        from repho.pipeline.benchmark import BenchmarkPlan, benchmark

        plan = BenchmarkPlan(clips=_paths(clips, ctx.args), noise=noise, seed=seed, budget_minutes=budget,
                             methods=_methods(methods), out=out, init=init, preset=preset,
                             overrides=_overrides(overrides), body_models=body_models, draws=draws)
        table = benchmark(plan, _resources(address, cpus, cpus_per_run, gpus_per_run), on_done=_progress)
        emit(table, as_json, [(out / "table.md").read_text().rstrip()])

    @app.command("batch", context_settings=EXTRA)
    def batch_cmd(
        ctx: typer.Context,
        inputs: list[Path] = typer.Argument(..., metavar="INPUTS...", help="Sequences to process."),
        out: Path = typer.Option(..., "--out", help="Output folder (resumable)."),
        methods: str = typer.Option("recover", "--methods", help="Comma-separated methods."),
        budget: float = typer.Option(60.0, "--budget", help="Minutes per (sequence, method) run."),
        init: Path = typer.Option(None, "--init", help=INIT_HELP),
        preset: str = typer.Option("cpu", "--preset", help="Config preset."),
        overrides: list[str] = typer.Option([], "--set", help=METHODS_SET_HELP),
        address: str = typer.Option(None, "--address", help="Ray cluster address (default: a local Ray)."),
        cpus: int = typer.Option(None, "--cpus", help="CPUs of the local Ray instance (default: all)."),
        cpus_per_run: float = typer.Option(1.0, "--cpus-per-run", help="CPUs each run asks Ray for."),
        gpus_per_run: float = typer.Option(0.0, "--gpus-per-run", help="GPUs each run asks Ray for."),
        body_models: Path = typer.Option(None, "--body-models", help=BODY_HELP),
        as_json: bool = typer.Option(False, "--json", help="Print table.json instead of table.md."),
    ) -> None:
        """Run methods on your own sequences (no ground truth): success and plausibility per sequence."""
        from repho.pipeline.batch import batch

        table = batch(_paths(inputs, ctx.args), out, _methods(methods), budget, init, preset,
                      _resources(address, cpus, cpus_per_run, gpus_per_run), on_done=_progress,
                      body_models=body_models, overrides=_overrides(overrides))
        emit(table, as_json, [(out / "table.md").read_text().rstrip()])
