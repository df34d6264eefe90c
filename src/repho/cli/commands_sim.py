"""``repho replay`` (PD replay of a reference, video + S.6 failure frames) and ``repho bench``."""

from __future__ import annotations

from pathlib import Path

import typer

from repho.cli.output import emit
from repho.errors import RephoError


def _env_counts(text: str) -> tuple[int, ...]:
    try:
        counts = tuple(int(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise RephoError(f"--envs: expected comma-separated integers, got {text!r}") from None
    if not counts or min(counts) < 1:
        raise RephoError(f"--envs: expected positive integers, got {text!r}")
    return counts


def register(app: typer.Typer) -> None:
    """Add ``replay`` and ``bench`` to the app."""

    @app.command("replay")
    def replay_cmd(
        input_path: Path = typer.Argument(..., metavar="INPUT", help="Input file or folder (any supported format)."),
        out: Path = typer.Option(..., "--out", help="Output folder (replay.json, replay.mp4, replay_frame0.png)."),
        fmt: str = typer.Option(None, "--format", help="Force the input format."),
        no_video: bool = typer.Option(False, "--no-video", help="Write replay.json only."),
        as_json: bool = typer.Option(False, "--json", help="Print the report as JSON."),
    ) -> None:
        """Drive the simulated humanoid with the reference hinge angles (PD, no policy).

        Writes the reference and the simulation side by side (replay.mp4; headless machines need
        MUJOCO_GL=egl or osmesa) and the first frame where each S.6 failure rule fires (replay.json).
        """
        from repho.pipeline.replay import ReplayConfig, replay

        report = replay(input_path, out, fmt, cfg=ReplayConfig(video=not no_video))
        first = report["first_failure"]
        lines = [
            f"frames: {report['frames']} at {report['fps']:g} fps",
            f"frames until failure: {report['frames_until_failure']}",
            "first failure per rule: " + ", ".join(f"{k}={v}" for k, v in first.items()),
        ]
        lines += [f"warning: {w}" for w in report["warnings"]]
        lines.append(f"wrote {out / 'replay.json'}" + (f", {report['video']}" if "video" in report else ""))
        emit(report, as_json, lines)

    @app.command("bench")
    def bench_cmd(
        input_path: Path = typer.Argument(None, metavar="[INPUT]", help="Sequence to simulate (default: the built-in example)."),
        fmt: str = typer.Option(None, "--format", help="Force the input format."),
        envs: str = typer.Option("64,256", "--envs", help="Comma-separated env counts."),
        steps: int = typer.Option(20, "--steps", min=1, help="Control steps per timed run."),
        repeats: int = typer.Option(3, "--repeats", min=1, help="Timed runs per kind (best kept)."),
        threads: int = typer.Option(0, "--threads", min=0, help="Worker threads (0 = all cores)."),
        as_json: bool = typer.Option(False, "--json", help="Print JSON."),
        tracker: bool = typer.Option(False, "--tracker", help="Measure the sampling tracker's candidate simulation against raw mujoco.rollout instead (one window of control.samples candidates)."),
        preset: str = typer.Option("cpu", "--preset", help="Preset of --tracker (its control.samples, window, look-ahead)."),
    ) -> None:
        """Raw mujoco.rollout physics steps/s vs the backend's control steps/s on one scene."""
        import os

        if tracker:
            _bench_tracker(input_path, fmt, repeats, threads, preset, as_json)
            return

        import mujoco
        import numpy as np

        from repho.assets.config import SceneConfig
        from repho.assets.scene import build_scene
        from repho.data.example import generate_example
        from repho.data.loaders.registry import LoadOptions, load_sequence
        from repho.sim.benchmark import benchmark
        from repho.sim.config import SimConfig
        from repho.sim.state import StateLayout, reference_states

        seq = generate_example() if input_path is None else load_sequence(input_path, fmt, LoadOptions()).sequence
        scene = build_scene(seq, SceneConfig())
        ref = reference_states(seq, StateLayout.from_scene(scene))
        picks = np.linspace(0, seq.num_frames - 1, min(seq.num_frames, 32)).round().astype(int)
        cfg = SimConfig(num_threads=threads)
        results = benchmark(scene, ref.states[picks], ref.hinges[picks].reshape(len(picks), -1),
                            _env_counts(envs), steps, repeats, cfg)
        payload = {
            "input": "built-in example" if input_path is None else str(input_path),
            "threads": threads or os.cpu_count(),
            "cpu_count": os.cpu_count(),
            "mujoco": mujoco.__version__,
            "substeps": cfg.substeps,
            "results": [r.__dict__ for r in results],
        }
        lines = [f"{payload['input']}: {payload['threads']} threads, MuJoCo {payload['mujoco']}"]
        for r in results:
            lines.append(
                f"E={r.num_envs:4d}  raw rollout {r.raw_physics_steps_per_s:8.0f} physics steps/s   "
                f"backend {r.backend_control_steps_per_s:7.0f} control steps/s "
                f"(= {r.backend_physics_steps_per_s:7.0f} physics steps/s)   ratio {r.ratio:.2f}"
                f"   [per CPU-second: raw {r.raw_physics_steps_per_cpu_s:.0f}, backend "
                f"{r.backend_physics_steps_per_cpu_s:.0f}, ratio {r.cpu_ratio:.2f}]"
            )
        emit(payload, as_json, lines)


def _bench_tracker(input_path: Path | None, fmt: str | None, repeats: int, threads: int, preset: str,
                   as_json: bool) -> None:
    """``repho bench --tracker``: :func:`repho.pipeline.track_bench.tracker_throughput`."""
    import dataclasses

    from repho.data.example import generate_example
    from repho.data.loaders.registry import LoadOptions, load_sequence
    from repho.pipeline.track import build_track_problem
    from repho.pipeline.track_bench import tracker_throughput
    from repho.presets import resolve

    cfg = resolve(preset)
    cfg = dataclasses.replace(cfg, sim=dataclasses.replace(cfg.sim, num_threads=threads))
    seq = generate_example() if input_path is None else load_sequence(input_path, fmt, LoadOptions()).sequence
    r = tracker_throughput(build_track_problem(seq, cfg), cfg, repeats)
    payload = {"input": "built-in example" if input_path is None else str(input_path), **r}
    lines = [f"{payload['input']}: {r['candidates']} candidates x {r['control_steps_per_candidate']} control steps, "
             f"{r['threads']} threads",
             f"tracker {r['tracker_physics_steps_per_s']:8.0f} physics steps/s   raw rollout "
             f"{r['raw_physics_steps_per_s']:8.0f}   ratio {r['ratio']:.2f}   [per CPU-second: ratio {r['cpu_ratio']:.2f}]"]
    emit(payload, as_json, lines)
