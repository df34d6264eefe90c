"""``repho track``: the sampling tracker on one sequence (docs/tracking.md)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import typer

from repho.errors import RephoError
from repho.presets import PRESETS, overrides_differing, parse_overrides, resolve

SET_HELP = "Override one config value, KEY=VALUE with a dotted key (e.g. control.elites=8); repeatable."
DIRECTIONS = {"forward": 1, "backward": -1}


def register(app: typer.Typer) -> None:
    """Add ``track`` to the app."""

    @app.command("track")
    def track_cmd(
        input_path: Path = typer.Argument(..., metavar="INPUT", help="Input sequence (any supported format)."),
        out: Path = typer.Option(..., "--out", help="Run folder."),
        preset: str = typer.Option(None, "--preset", help=f"One of {', '.join(PRESETS)} (default cpu)."),
        direction: str = typer.Option(None, "--direction", help="forward (frame 0 to the end, the default) or backward."),
        samples: int = typer.Option(None, "--samples", min=1, help="Candidates per round (default: the preset's control.samples)."),
        elites: int = typer.Option(None, "--elites", min=1, help="Elite states kept per window (default: control.elites)."),
        seed: int = typer.Option(None, "--seed", help="Seed of the search (default 0; on --resume the run's)."),
        budget_minutes: float = typer.Option(None, "--budget-minutes", min=0.0, help="Stop searching after about this long (partial result)."),
        max_frames: int = typer.Option(None, "--max-frames", min=1, help="Stop after tracking this many frames (partial result)."),
        resume: bool = typer.Option(False, "--resume", help="Continue the search in --out from its last window boundary "
                                    "(with the run's stored config, seed and direction; options that repeat them are accepted)."),
        overrides: list[str] = typer.Option([], "--set", help=SET_HELP),
        no_video: bool = typer.Option(False, "--no-video", help="Do not render track.mp4."),
        checkpoint_seconds: float = typer.Option(10.0, "--checkpoint-seconds", min=0.0, help="Save the search state at a window boundary this often (0: every window)."),
    ) -> None:
        """Track a sequence in the simulator by searching PD-target offsets (no learning)."""
        from repho.data.loaders.registry import LoadOptions, load_sequence
        from repho.pipeline.run_folder import create, reopen
        from repho.pipeline.track import SEARCH_STATE, TrackRequest, build_track_problem, track

        if direction is not None and direction not in DIRECTIONS:
            raise RephoError(f"--direction: unknown {direction!r}; use forward or backward")
        if resume:
            folder, cfg = reopen(out, SEARCH_STATE)
            _check_resume_options(out, cfg, preset, overrides, samples, elites)
        else:
            cfg = resolve(preset or "cpu", parse_overrides(overrides))
            sizes = {k: v for k, v in (("samples", samples), ("elites", elites)) if v is not None}
            if sizes:
                cfg = dataclasses.replace(cfg, control=cfg.control.replace(**sizes))
        seq = load_sequence(input_path, None, LoadOptions()).sequence
        problem = build_track_problem(seq, cfg)
        if not resume:
            folder = create(out, cfg, input_path)
        if resume:
            request = TrackRequest(direction=None if direction is None else DIRECTIONS[direction], seed=seed)
        else:
            request = TrackRequest(direction=DIRECTIONS[direction or "forward"], seed=0 if seed is None else seed)
        budget = None if budget_minutes is None else 60.0 * budget_minutes
        with _Bar(problem.sequence.num_frames - 1) as bar:
            report = track(problem, folder, cfg, request, resume=resume, budget_s=budget, max_frames=max_frames,
                           on_progress=bar.update, render=not no_video, checkpoint_every_s=checkpoint_seconds)
        _print_report(folder.root, report)


def _check_resume_options(out: Path, cfg, preset: str | None, overrides: list[str], samples: int | None,
                          elites: int | None) -> None:
    """On ``--resume`` the stored config is used: options that repeat it are fine, a change is refused."""
    changed = overrides_differing(cfg, parse_overrides(overrides))
    if preset is not None and preset != cfg.preset:
        changed.insert(0, f"--preset {preset} (the run's: {cfg.preset})")
    for flag, value, stored in (("--samples", samples, cfg.control.samples), ("--elites", elites, cfg.control.elites)):
        if value is not None and value != stored:
            changed.append(f"{flag} {value} (the run's: {stored})")
    if changed:
        raise RephoError(f"{out}: --resume continues with the run's stored config; these change it: {', '.join(changed)}")


class _Bar:
    """A tqdm bar over the frames to track: frame reached, elites alive, samples/s, ETA."""

    def __init__(self, total: int) -> None:
        self.total = total
        self.bar = None

    def __enter__(self) -> _Bar:
        from tqdm import tqdm

        self.bar = tqdm(total=self.total, unit="frame", dynamic_ncols=True)
        return self

    def update(self, progress) -> None:
        self.bar.n = progress.frames_done
        self.bar.set_postfix({"frame": progress.frame, "elites": progress.elites,
                              "samples/s": f"{progress.samples_per_s:.0f}", "backtracks": progress.backtracks},
                             refresh=False)
        self.bar.refresh()

    def __exit__(self, *exc) -> bool:
        self.bar.close()
        return False


def _print_report(root: Path, report: dict) -> None:
    from repho.control.search import deaths_text

    err = report["errors_against_input"]
    state = "finished" if report["finished"] else "PARTIAL"
    print(f"run folder: {root}")
    print(f"{state}: {report['frames_tracked']} of {report['frames']} frames tracked {report['direction']} "
          f"in {report['seconds']:.0f} s ({report['control_steps']} control steps, {report['backtracks']} backtracks)")
    print(f"stopped: {report['stopped']}")
    stall, last = report["last_failed_window"], report["last_frame_against_input"]
    if not report["finished"] and stall is not None:
        print(f"last window with no survivor: after frame {stall['after_frame']} "
              f"(candidates failed by: {deaths_text(stall['candidates_failed_by'])})")
    if not report["finished"]:
        print(f"at frame {last['frame']}: object points {last['object_points_m']:.2f} m from the input "
              f"(S.6 (i) at {last['object_points_threshold_m']:.2f}), joints {last['joints_m']:.2f} m "
              f"((iv) at {last['joints_threshold_m']:.2f})")
    print(f"against the input: MPJPE {err['mpjpe_body_cm']:.1f} cm, object {err['object_position_cm']:.1f} cm / "
          f"{err['object_rotation_deg']:.1f} deg")
    outputs = report["outputs"]
    print(f"result:   {outputs['result']}")
    print(f"video:    {outputs.get('video', 'not rendered (no renderer in this build, or --no-video)')}")
    print(f"report:   {root / 'track.json'}")
