"""``repho config`` (print a resolved preset) and ``repho train`` (one PPO policy in a run folder)."""

from __future__ import annotations

import sys
from pathlib import Path

import typer

from repho.cli.output import emit
from repho.cli.shared_options import INIT_HELP
from repho.errors import RephoError
from repho.presets import PRESETS, parse_overrides, resolve, to_json
from repho.utils.config_json import to_dict

SET_HELP = "Override one config value, KEY=VALUE with a dotted key (e.g. rl.num_envs=32); repeatable."


def register(app: typer.Typer) -> None:
    """Add ``config`` and ``train`` to the app."""

    @app.command("config")
    def config_cmd(
        preset: str = typer.Option("cpu", "--preset", help=f"One of {', '.join(PRESETS)}."),
        overrides: list[str] = typer.Option([], "--set", help=SET_HELP),
        as_json: bool = typer.Option(False, "--json", help="Print JSON (the run folder's config.json)."),
    ) -> None:
        """Print the resolved configuration of a preset."""
        cfg = resolve(preset, parse_overrides(overrides))
        if as_json:
            sys.stdout.write(to_json(cfg))
            return
        emit({}, False, [f"{k}: {v}" for k, v in _flatten(to_dict(cfg)).items()])

    @app.command("train")
    def train_cmd(
        input_path: Path = typer.Argument(..., metavar="INPUT", help="Input sequence file or folder."),
        out: Path = typer.Option(..., "--out", help="Run folder to create (or to continue with --resume)."),
        preset: str = typer.Option("cpu", "--preset", help=f"One of {', '.join(PRESETS)}."),
        epochs: int = typer.Option(None, "--epochs", help="Train to this many epochs (default rl.max_epochs)."),
        resume: bool = typer.Option(False, "--resume", help="Continue the run in --out from its last checkpoint."),
        init: Path = typer.Option(None, "--init", help=INIT_HELP),
        overrides: list[str] = typer.Option([], "--set", help=SET_HELP),
        fmt: str = typer.Option(None, "--format", help="Force the input format."),
        budget_minutes: float = typer.Option(None, "--budget-minutes", help="Stop training after about this long."),
        as_json: bool = typer.Option(False, "--json", help="Print the result as JSON."),
    ) -> None:
        """Train a PPO tracking policy (baseline RSI) on one sequence; evaluate it from frame 0."""
        from repho.pipeline import run_folder
        from repho.pipeline.tracking_problem import build_problem
        from repho.pipeline.init_policy import init_policy_state
        from repho.pipeline.train import set_max_epochs, train

        if resume:
            if overrides or init is not None:
                raise RephoError(f"{out}: --resume continues the stored config; --set and --init are not allowed")
            folder, cfg = run_folder.reopen(out)
            if epochs is not None:
                cfg = set_max_epochs(folder, cfg, epochs)
        else:
            values = parse_overrides(overrides)
            if epochs is not None:
                values["rl.max_epochs"] = epochs
            cfg = resolve(preset, values)
            if init is not None:
                init_policy_state(init, cfg)  # a broken or refused --init fails before anything is built or written
            folder = run_folder.create(out, cfg, input_path)
        problem = build_problem(input_path, fmt, cfg)
        budget_s = None if budget_minutes is None else 60.0 * budget_minutes
        with _ProgressBar(cfg.rl.max_epochs, budget_s) as show:
            result = train(problem, folder, cfg, resume=resume, init=init, on_progress=show, budget_s=budget_s)
        emit({"run": str(folder.root), **result}, as_json,
             [f"run: {folder.root}", f"epochs: {result['epochs']}",
              f"fraction tracked from frame 0: {result['fraction_tracked_from_frame_0']:.3f}"])


class _ProgressBar:
    """tqdm bar over epochs (over the seconds of the budget when there is one), showing steps/s,
    mean episode length and the ETA."""

    def __init__(self, total: int, budget_s: float | None) -> None:
        self.total, self.budget_s = total, budget_s

    def __enter__(self):
        import time

        from tqdm import tqdm

        self.started = time.monotonic()
        if self.budget_s is None:
            self.bar = tqdm(total=self.total, unit="epoch", dynamic_ncols=True, file=sys.stderr)
        else:  # the time budget ends the run, so the bar counts its seconds
            self.bar = tqdm(total=int(round(self.budget_s)), unit="s", dynamic_ncols=True, file=sys.stderr)
        return self.show

    def show(self, progress) -> None:
        import time

        postfix = {"steps_s": f"{progress.steps_per_s:.0f}", "ep_len": f"{progress.mean_episode_length:.1f}"}
        if self.budget_s is None:
            self.bar.n = progress.epoch
            postfix["eta"] = f"{progress.eta_s / 60:.1f}min"
        else:
            self.bar.n = int(min(time.monotonic() - self.started, self.budget_s))
            postfix = {"epoch": progress.epoch, **postfix}
        self.bar.set_postfix(postfix, refresh=False)
        self.bar.refresh()

    def __exit__(self, *exc) -> None:
        self.bar.close()


def _flatten(data: dict, prefix: str = "") -> dict:
    out = {}
    for key, value in data.items():
        if isinstance(value, dict):
            out.update(_flatten(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out
