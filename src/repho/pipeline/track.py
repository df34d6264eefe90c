"""``repho track``: one sequence tracked by the sampling tracker (:mod:`repho.control`).

Outputs in the run folder (besides config.json and run.json of :mod:`repho.pipeline.run_folder`):

| file | content |
|---|---|
| result.npz, result_frames.npz, input.npz | the run result contract (docs/architecture.md): the simulated motion as a ``repho.hoi/1`` sequence, kinematic input on frames the search did not reach |
| controls.npz | the PD targets of every control step, the start state, the frames, the seed (``repho.controls/1``; replaying the targets open loop reproduces the states bit-exactly) |
| segments.json | the simulated range and the fallback, like ``repho recover`` |
| track.json | frames tracked, why it stopped, wall time, control / physics steps, samples/s, start-state fix, which start velocities the result began with, errors against the input |
| track.mp4 | input and result side by side (needs OpenGL) |
| track_cost.png | the tracking cost per frame |
| search_state.npz | the search at its last window boundary (``--resume`` continues from it) |
"""

from __future__ import annotations

import json
import textwrap
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from repho.assets.scene import Scene, build_scene
from repho.control.candidates import make_simulator
from repho.control.result import TrackResult
from repho.control.search import END, Progress, SamplingTracker, SearchState, new_search, ranked_deaths, result_of
from repho.control.start_state import valid_start_state
from repho.control.start_velocity import StartVelocities
from repho.control.state_io import load_search_state, save_search_state
from repho.data.sequence import HOISequence
from repho.errors import RephoError, input_error
from repho.pipeline.inputs import at_control_rate, for_simulation
from repho.pipeline.run_folder import RunFolder
from repho.pipeline.run_result import write_run_result
from repho.presets import RunConfig
from repho.recovery.result import FALLBACK, Segment, merge_fallback
from repho.sim.config import RenderConfig
from repho.sim.factory import make_backend
from repho.sim.render import render_side_by_side, write_video
from repho.sim.state import StateLayout, sequence_from_states
from repho.task.config import TerminationConfig
from repho.task.reference import Reference, StateTargets, build_reference
from repho.task.terminations import mean_distance
from repho.task.torch_rotations import quat_to_matrix as torch_quat_to_matrix
from repho.utils.atomic import atomic_path, write_text_atomic

SEARCH_STATE = "search_state.npz"
CONTROLS_NPZ = "controls.npz"
TRACK_JSON = "track.json"
SEGMENTS_JSON = "segments.json"
VIDEO_MP4 = "track.mp4"
COST_PNG = "track_cost.png"
CONTROLS_SCHEMA = "repho.controls/1"

CHECKPOINT_EVERY_S = 10.0
"""Default seconds between search-state saves (also saved at the end and on Ctrl-C / SIGTERM)."""


@dataclass(frozen=True)
class TrackRequest:
    """What one ``repho track`` run was asked for (stored in track.json, checked on --resume)."""

    direction: int | None
    """+1 forward (frame 0 to the end), -1 backward (last frame to 0, time-reversed reference);
    None on a resume: the stored run's."""
    seed: int | None
    """Seed of the search; None on a resume: the stored run's."""


@dataclass(frozen=True, eq=False)
class TrackProblem:
    """A sequence ready to track: scene, layout, reference."""

    sequence: HOISequence
    """The input at the control rate."""
    scene: Scene
    """The compiled scene."""
    layout: StateLayout
    """State layout of the scene."""
    reference: Reference
    """Targets of both directions."""
    notes: list[str]
    """Warnings about the input (resampling, label source)."""


def build_track_problem(seq: HOISequence, cfg: RunConfig, prepared: bool = False) -> TrackProblem:
    """Scene and reference of ``seq`` brought to the control rate and prepared by ``cfg.input``
    (:func:`repho.pipeline.inputs.for_simulation`); ``prepared``: ``seq`` is a run's ``input.npz``,
    already prepared, and is used as it is."""
    if prepared:
        seq, notes = at_control_rate(seq, cfg.scene.timestep, cfg.sim.substeps), []
    else:
        seq, notes = for_simulation(seq, cfg.scene.timestep, cfg.sim.substeps, cfg.input)
    if seq.num_frames < 2:
        raise input_error(seq.source or "<sequence>", "frames", f"{seq.num_frames} frame(s): nothing to track")
    scene = build_scene(seq, cfg.scene)
    reference = build_reference(seq, scene, cfg.task)
    return TrackProblem(seq, scene, StateLayout.from_scene(scene), reference, notes + list(reference.notes))


def start_search(problem: TrackProblem, request: TrackRequest,
                 velocities: StartVelocities) -> tuple[SearchState, dict]:
    """A new search from the input's first frame in the direction, its start state made valid, with
    the other start velocities of ``velocities``."""
    t = problem.sequence.num_frames
    start, end = (0, t - 1) if request.direction == 1 else (t - 1, 0)
    raw = problem.reference.kinematic_states(np.array([start]), request.direction)[0]
    state, report = valid_start_state(problem.scene.model, problem.layout, raw)
    alternatives = velocities.alternatives(raw, state, start, request.direction)
    return (new_search(state, start, end, request.direction, request.seed, start_alternatives=alternatives),
            report.to_json())


def track(problem: TrackProblem, folder: RunFolder, cfg: RunConfig, request: TrackRequest, resume: bool = False,
          budget_s: float | None = None, max_frames: int | None = None,
          on_progress: Callable[[Progress], None] | None = None, render: bool = True,
          checkpoint_every_s: float = CHECKPOINT_EVERY_S) -> dict:
    """Run (or continue) the search in ``folder`` and write its outputs; returns the track.json dict.
    The search state is saved at a window boundary every ``checkpoint_every_s`` seconds (0: every
    window), at the end, and on Ctrl-C / SIGTERM."""
    root = folder.root
    velocities = StartVelocities(problem.reference, problem.layout, cfg.control.start_velocity_windows)
    if resume:
        state = load_search_state(root / SEARCH_STATE)
        before = json.loads((root / TRACK_JSON).read_text()) if (root / TRACK_JSON).is_file() else {}
        start_report = before.get("start_state", {})
        asked = (state.direction if request.direction is None else request.direction,
                 state.seed if request.seed is None else request.seed)
        if (state.direction, state.seed) != asked:
            raise input_error(root / SEARCH_STATE, None, f"was run with direction {state.direction} and seed "
                                                          f"{state.seed}; resume it with the same (or leave them out)")
        request = TrackRequest(state.direction, state.seed)
        state.stopped = "" if state.stopped != END else END
    else:
        state, start_report = start_search(problem, request, velocities)
    scene = problem.scene
    backend = make_backend(scene, cfg.control.samples, cfg.sim)
    last_save = [time.perf_counter()]

    def checkpoint(s: SearchState, force: bool = False) -> None:
        if force or time.perf_counter() - last_save[0] >= checkpoint_every_s:
            save_search_state(s, root / SEARCH_STATE)
            last_save[0] = time.perf_counter()

    try:
        sim = make_simulator(backend, scene, problem.reference, cfg.task, cfg.control, cfg.sim.substeps)
        tracker = SamplingTracker(sim, cfg.control)
        try:
            tracker.run(state, budget_s=budget_s, max_frames=max_frames, on_window=checkpoint, on_progress=on_progress)
        except KeyboardInterrupt:
            checkpoint(state, force=True)
            raise
        checkpoint(state, force=True)
    finally:
        backend.close()
    result = result_of(state)
    chosen = velocities.describe(result.states[0], state.start_state, state.direction, state.start_frame)
    return write_outputs(problem, root, cfg, result, start_report, render, chosen)


def _in_frame_order(result: TrackResult) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Frames, states and contact of the result sorted by frame (a backward run is reversed)."""
    order = np.argsort(result.frames, kind="stable")
    return result.frames[order], result.states[order], result.hand_contact[order]


def write_outputs(problem: TrackProblem, root: Path, cfg: RunConfig, result: TrackResult, start_report: dict,
                  render: bool, start_velocities: str) -> dict:
    """Every output file of the module table; returns the track.json content. ``start_velocities``:
    which velocities the result's start state has (:meth:`StartVelocities.describe`)."""
    seq, layout, ref = problem.sequence, problem.layout, problem.reference
    t_all = seq.num_frames
    frames, states, contact = _in_frame_order(result)
    kin = ref.kinematic_states(np.arange(t_all), 1)
    full = kin.copy()
    full[frames] = states
    simulated = np.zeros(t_all, dtype=bool)
    simulated[frames] = True
    hand = np.zeros((t_all, 2), dtype=bool)
    hand[frames] = contact
    output = merge_fallback(sequence_from_states(layout, full, seq), seq, simulated)
    write_controls(root / CONTROLS_NPZ, result)
    segments = _segments(result, t_all)
    write_text_atomic(root / SEGMENTS_JSON, json.dumps({
        "frames": t_all, "simulated_frames": int(simulated.sum()), "fraction_simulated": float(simulated.mean()),
        "failure_reference": "kinematic input",
        "segments": [{"start": s.start, "end": s.end, "simulated": s.simulated, "ended_by": s.ended_by}
                     for s in segments],
    }, indent=2) + "\n")
    report = {
        "input": seq.source,
        "frames": t_all,
        "direction": "forward" if result.direction == 1 else "backward",
        "seed": result.seed,
        "frames_tracked": int(len(frames)),
        "finished": result.finished,
        "stopped": result.stopped,
        "partial": not result.finished,
        "seconds": round(result.seconds, 2),
        "control_steps": result.control_steps,
        "physics_steps": result.physics_steps,
        "control_steps_per_s": round(result.control_steps / max(result.seconds, 1e-9), 1),
        "backtracks": result.backtracks,
        "last_failed_window": last_failed_window(result),
        "start_state": start_report,
        "start_velocities": start_velocities,
        "errors_against_input": errors_against_reference(problem, result),
        "last_frame_against_input": last_frame_errors(problem, result, cfg.task.termination),
        "notes": problem.notes,
        "outputs": {"result": str(root / "result.npz"), "controls": str(root / CONTROLS_NPZ),
                    "segments": str(root / SEGMENTS_JSON), "cost_plot": str(root / COST_PNG)},
    }
    plot_cost(result, root / COST_PNG)
    if render:
        panels = [kin[:, layout.qpos], full[:, layout.qpos]]
        try:
            images = render_side_by_side(problem.scene.model, panels, ["input", "result"], seq.root_pos,
                                         RenderConfig())
            report["outputs"]["video"] = str(write_video(images, root / VIDEO_MP4, seq.fps))
        except RephoError as exc:  # no OpenGL here: every other output is still written
            report["video_skipped"] = str(exc)
            print(f"repho: {VIDEO_MP4} not rendered: {exc}", flush=True)
    write_text_atomic(root / TRACK_JSON, json.dumps(report, indent=2) + "\n")
    write_run_result(root, output, seq, simulated, hand)
    return report


def _segments(result: TrackResult, t_all: int) -> list[Segment]:
    lo, hi = int(result.frames.min()), int(result.frames.max())
    ended = END if result.finished else (result.stopped.split(" (")[0] if result.stopped else "stopped")
    out = []
    if lo > 0:
        out.append(Segment(0, lo - 1, False, FALLBACK))
    out.append(Segment(lo, hi, True, ended))
    if hi < t_all - 1:
        out.append(Segment(hi + 1, t_all - 1, False, FALLBACK))
    return out


def errors_against_reference(problem: TrackProblem, result: TrackResult) -> dict:
    """Mean errors of the tracked frames against the targets the search followed (the input):
    MPJPE over the 22 body joints, root, object position (cm) and rotation (deg)."""
    from repho.data.rotations import quat_to_matrix
    from repho.eval import accuracy

    got = StateTargets(problem.scene)(result.states)
    d, f, ref = (0 if result.direction == 1 else 1), result.frames, problem.reference
    want_pos = ref.body_pos[d, f].double().numpy()
    want_rot = quat_to_matrix(ref.object_quat[d, f].double().numpy())
    return {
        "mpjpe_body_cm": round(100 * float(accuracy.mpjpe(got.body_pos[:, :22], want_pos[:, :22]).mean()), 2),
        "root_cm": round(100 * float(accuracy.object_position_error(got.body_pos[:, 0], want_pos[:, 0]).mean()), 2),
        "object_position_cm": round(100 * float(accuracy.object_position_error(
            got.object_pos, ref.object_pos[d, f].double().numpy()).mean()), 2),
        "object_rotation_deg": round(float(np.degrees(accuracy.object_rotation_error(
            quat_to_matrix(got.object_quat), want_rot)).mean()), 2),
    }


def last_failed_window(result: TrackResult) -> dict | None:
    """Where the search last found no way on and what stopped its candidates (None: it never
    failed a window): ``after_frame``, ``candidates_failed_by`` (S.6 rule -> candidates), most
    frequent first."""
    if result.stall_frame < 0:
        return None
    return {"after_frame": result.stall_frame, "candidates_failed_by": ranked_deaths(result.stall_deaths)}


def last_frame_errors(problem: TrackProblem, result: TrackResult, term: TerminationConfig) -> dict:
    """The farthest frame reached and, there, the S.6 quantities against the target the search
    followed: object points (i) and joints (iv), mean distance in metres, beside their thresholds;
    how near a search that stopped was to the rules."""
    got = StateTargets(problem.scene)(result.states[-1:])
    d, ref = (0 if result.direction == 1 else 1), problem.reference
    frames = torch.as_tensor(result.frames[-1:])
    pos = torch.as_tensor(got.object_pos, dtype=torch.float32)
    rot = torch_quat_to_matrix(torch.as_tensor(got.object_quat, dtype=torch.float32))
    got_points = ref.world_points(pos, rot, term.num_object_points)
    want_points = ref.world_points(ref.object_pos[d, frames], ref.object_rot[d, frames], term.num_object_points)
    joints = torch.as_tensor(got.body_pos, dtype=torch.float32)
    return {
        "frame": int(frames[0]),
        "object_points_m": round(float(mean_distance(got_points, want_points)[0]), 3),
        "object_points_threshold_m": term.object_points_threshold,
        "joints_m": round(float(mean_distance(joints, ref.body_pos[d, frames])[0]), 3),
        "joints_threshold_m": term.joints_threshold,
    }


def write_controls(path: Path, result: TrackResult) -> Path:
    """controls.npz: what an open-loop replay needs (``repho.controls/1``)."""
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            np.savez(fh, schema=np.array(CONTROLS_SCHEMA), targets=result.targets, start_state=result.states[0],
                     states=result.states, frames=result.frames, direction=np.array(result.direction),
                     seed=np.array(result.seed))
    return path


def plot_cost(result: TrackResult, path: Path) -> Path:
    """The per-step tracking cost against the reference frame; the title (frames, why it stopped) is
    wrapped to the figure's width so a long stop reason stays readable."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    title = textwrap.fill(f"sampling tracker: {len(result.frames)} frames, {result.stopped}", width=90)
    fig, ax = plt.subplots(figsize=(7, 3 + 0.2 * title.count("\n")))
    ax.plot(result.frames[1:], result.step_cost[1:], lw=1)
    ax.set_xlabel("reference frame")
    ax.set_ylabel("tracking cost per step")
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=100)
    plt.close(fig)
    return path


def run_for_benchmark(input_path: Path, run_dir: Path, budget_s: float, init: Path | None, cfg: RunConfig,
                      seed: int = 0) -> None:
    """``repho benchmark --methods track``: a forward search of ``input_path`` in ``run_dir`` within
    ``budget_s`` (``init`` is unused: the tracker learns nothing). No video."""
    from repho.data.loaders.registry import LoadOptions, load_sequence
    from repho.pipeline.run_folder import create

    problem = build_track_problem(load_sequence(input_path, None, LoadOptions()).sequence, cfg)
    folder = create(run_dir, cfg, input_path)
    track(problem, folder, cfg, TrackRequest(direction=1, seed=seed), budget_s=budget_s, render=False)
