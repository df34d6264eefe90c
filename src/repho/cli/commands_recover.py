"""``repho recover`` (the RePHO recovery of one sequence) and ``repho demo`` (it on the built-in example)."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import TYPE_CHECKING

import typer

from repho.cli.shared_options import INIT_HELP
from repho.errors import RephoError
from repho.presets import PRESETS, RunConfig, parse_overrides, resolve
from repho.recovery.config import TRACKERS

if TYPE_CHECKING:
    from repho.pipeline.run_folder import RunFolder

SET_HELP = "Override one config value, KEY=VALUE with a dotted key (e.g. rl.num_envs=32); repeatable."


def register(app: typer.Typer) -> None:
    """Add ``recover`` and ``demo`` to the app."""

    @app.command("recover")
    def recover_cmd(
        input_path: Path = typer.Argument(..., metavar="INPUT", help="Input sequence (any supported format)."),
        out: Path = typer.Option(..., "--out", help="Run folder."),
        preset: str = typer.Option("cpu", "--preset", help=f"One of {', '.join(PRESETS)}."),
        epochs: int = typer.Option(None, "--epochs", help="Epochs to train (default: the preset's rl.max_epochs)."),
        resume: bool = typer.Option(False, "--resume", help="Continue the run in --out from its last checkpoint "
                                    "(its stored config; --epochs and --budget-minutes may be given again)."),
        init: Path = typer.Option(None, "--init", help="Both directions start from this policy. " + INIT_HELP),
        no_adaptive: bool = typer.Option(False, "--no-adaptive-sampling", help="Ablation: traverse RSI only."),
        no_kin_update: bool = typer.Option(False, "--no-kinematic-update", help="Ablation: keep the kinematic input in the buffers and as tracking target."),
        forward_only: bool = typer.Option(False, "--forward-only", help="Ablation: no backward policy, no dual propagation."),
        overrides: list[str] = typer.Option([], "--set", help=SET_HELP),
        budget_minutes: float = typer.Option(None, "--budget-minutes", help="Stop training after about this long."),
        no_video: bool = typer.Option(False, "--no-video", help="Do not render recover.mp4."),
        tracker: str = typer.Option(None, "--tracker", help="sampling (searches controls, the cpu preset's "
                                    "default) or ppo (the paper's policies, the paper preset's default)."),
    ) -> None:
        """Recover a physically plausible HOI from a noisy kinematic sequence (RePHO, S.3)."""
        from repho.data.loaders.registry import LoadOptions, load_sequence
        from repho.pipeline.init_policy import init_policy_state
        from repho.pipeline.recover import recover
        from repho.pipeline.recover_search import recover_search, set_search_max_epochs
        from repho.pipeline.recovery_problem import build_recovery_problem
        from repho.pipeline.run_folder import create, reopen, stored_run
        from repho.pipeline.train import set_max_epochs

        ablations = {"adaptive_sampling": not no_adaptive, "kinematic_update": not no_kin_update,
                     "forward_only": forward_only}
        if tracker is not None and tracker not in TRACKERS:
            raise RephoError(f"--tracker: {tracker!r}: choose one of {', '.join(TRACKERS)}")
        if resume:
            if no_adaptive or no_kin_update or forward_only or overrides:
                raise RephoError(f"{out}: --resume: the run's stored config is used; drop the ablation flags and --set")
            sampling = resumed_tracker(*stored_run(out), tracker) == "sampling"
            if sampling and init is not None:
                raise RephoError(f"{out}: --resume: --init: the sampling tracker learns no policy; drop --init")
            folder, cfg = reopen(out, checkpoint=None if sampling else "checkpoints/last.pt")
            if epochs is not None:
                cfg = (set_search_max_epochs if sampling else set_max_epochs)(folder, cfg, epochs)
        else:
            cfg = resolve(preset, parse_overrides(overrides))
            chosen = tracker or cfg.search_recovery.tracker
            cfg = dataclasses.replace(cfg, recovery=cfg.recovery.replace(**ablations),
                                      search_recovery=dataclasses.replace(cfg.search_recovery, tracker=chosen))
            sampling = chosen == "sampling"
            if sampling and init is not None:
                raise RephoError("--init: the sampling tracker learns no policy; use it with --tracker ppo")
            if init is not None:
                init_policy_state(init, cfg)  # a broken or refused --init fails before anything is built or written
            if epochs is not None and sampling:
                cfg = dataclasses.replace(cfg, search_recovery=dataclasses.replace(cfg.search_recovery,
                                                                                   max_epochs=epochs))
            elif epochs is not None:
                cfg = dataclasses.replace(cfg, rl=dataclasses.replace(cfg.rl, max_epochs=epochs))
            folder = create(out, cfg, input_path)
        seq = load_sequence(input_path, None, LoadOptions()).sequence
        budget = None if budget_minutes is None else 60.0 * budget_minutes
        if sampling:
            with _PhaseBar() as bar:
                summary = recover_search(seq, folder, cfg, budget_s=budget, on_phase=bar.update,
                                         render=not no_video, resume=resume)
        else:
            with _Bar(cfg.rl.max_epochs) as bar:
                summary = recover(build_recovery_problem(seq, cfg), folder, cfg, resume=resume, init=init,
                                  budget_s=budget, on_progress=bar.update, render=not no_video)
        _print_summary(folder.root, summary)

    @app.command("demo")
    def demo_cmd(
        out: Path = typer.Option(..., "--out", help="Run folder."),
        minutes: float = typer.Option(9.0, "--minutes", help="Recovery budget (the whole demo ends within ~10 minutes on 2 cores)."),
        noise: str = typer.Option("medium", "--noise", help="Noise level added to the example (low, medium, high)."),
        tracker: str = typer.Option("sampling", "--tracker", help="sampling (searches controls) or ppo (trains the paper's policies)."),
    ) -> None:
        """Recover a noisy version of the built-in example with the cpu preset."""
        from repho.pipeline.demo import run_demo

        if tracker not in TRACKERS:
            raise RephoError(f"--tracker: {tracker!r}: choose one of {', '.join(TRACKERS)}")
        with (_PhaseBar() if tracker == "sampling" else _Bar(None)) as bar:
            summary = run_demo(out, 60.0 * minutes, noise, tracker, on_progress=bar.update)
        _print_summary(Path(summary["run_folder"]), summary)


def resumed_tracker(folder: RunFolder, cfg: RunConfig, given: str | None) -> str:
    """The tracker a ``--resume`` of ``folder`` continues with: the one whose checkpoint is there
    (``checkpoints/search.npz``: sampling, ``checkpoints/last.pt``: ppo; run folders of earlier
    versions did not store the tracker ``--tracker`` chose), else the stored config's or ``given``.
    A ``given`` one that differs from the checkpoint's is refused."""
    if folder.search_checkpoint.is_file():
        found = "sampling"
    elif folder.last_checkpoint.is_file():
        found = "ppo"
    else:
        return given or cfg.search_recovery.tracker
    if given is not None and given != found:
        raise RephoError(f"{folder.root}: --resume: --tracker {given}: this run's checkpoint is of the {found} "
                         "tracker; drop --tracker")
    return found


class _Bar:
    """A tqdm progress bar over epochs (or over the time budget when there is one); events are
    printed above it."""

    def __init__(self, total: int | None) -> None:
        self.total = total
        self.bar = None

    def __enter__(self) -> _Bar:
        from tqdm import tqdm

        self.bar = tqdm(total=self.total, unit="epoch", dynamic_ncols=True)
        return self

    def update(self, progress) -> None:
        postfix = {f"L_{k}": f"{v:.1f}" for k, v in progress.mean_length.items()}
        if progress.budget_s is None:  # the epoch count decides the end
            self.bar.total, self.bar.n = progress.max_epochs, progress.epoch
        else:  # the time budget does: show seconds of it, and the epoch beside
            self.bar.unit = "s"
            self.bar.total = int(round(progress.budget_s))
            self.bar.n = int(min(progress.elapsed_s, progress.budget_s))
            postfix = {"epoch": progress.epoch, **postfix}
        self.bar.set_postfix(postfix, refresh=False)
        self.bar.refresh()
        for event in progress.events:
            self.bar.write(f"epoch {progress.epoch}: {event}")

    def __exit__(self, *exc) -> bool:
        self.bar.close()
        return False


class _PhaseBar:
    """A tqdm bar over the wall budget of the sampling recovery, its phase beside it; drawn from
    the first phase on, so an error while the run is set up (a refused checkpoint) stays one line."""

    def __init__(self) -> None:
        self.bar = None

    def __enter__(self) -> _PhaseBar:
        return self

    def update(self, phase) -> None:
        if self.bar is None:
            from tqdm import tqdm

            self.bar = tqdm(total=None, unit="s", dynamic_ncols=True)
        self.bar.total = int(round(phase.budget_s))
        self.bar.n = int(min(phase.elapsed_s, phase.budget_s))
        self.bar.set_description(phase.name, refresh=False)
        self.bar.refresh()

    def __exit__(self, *exc) -> bool:
        if self.bar is not None:
            self.bar.close()
        return False


def _print_summary(root: Path, summary: dict) -> None:
    outputs = summary["outputs"]
    print(f"run folder: {root}")
    print(f"epochs: {summary['epochs']} ({summary['stopped_by']}), simulated frames: "
          f"{100 * summary['fraction_simulated']:.1f} %")
    for seg in summary["segments"]:
        kind = "simulated" if seg["simulated"] else "fallback "
        print(f"  {kind} {seg['start']:4d}-{seg['end']:4d}  ended by {seg['ended_by']}")
    if "video" in outputs:
        print(f"video:    {outputs['video']}")
    else:
        print("video:    not rendered (no renderer in this build, or --no-video)")
    if "metrics" in outputs:
        print(f"metrics:  {outputs['metrics']}")
    print(f"segments: {outputs['segments']}")
    print(f"plots:    {outputs['heatmap']}")
    if (Path(root) / "tb").is_dir():
        print(f"tensorboard --logdir {Path(root) / 'tb'}")
