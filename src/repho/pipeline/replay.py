"""``repho replay``: drive the simulated humanoid with the reference hinge angles (no policy).

The humanoid and the object start at the reference's frame 0 (S.1 state conversion); at each
control step the PD targets are the reference hinge angles of the next frame, so the replay shows
how far plain PD tracking gets before the physics disagrees with the kinematics. Outputs, in the
output folder:

- ``replay.json``: frames simulated and, per S.6 failure rule, the first frame where it fires
  (object points > 0.5 m from the reference on average; a required hand contact lost > 10
  frames; root below 0.15 m; joints > 0.5 m from the reference on average), from
  :func:`repho.task.terminations.first_failure`;
- ``replay.mp4``: reference (left) and simulation (right) side by side;
- ``replay_frame0.png``: the first video frame, to check the start pose at a glance.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from repho.assets.config import SceneConfig
from repho.assets.scene import build_scene
from repho.data.config import InputConfig
from repho.data.loaders.registry import LoadOptions, load_sequence
from repho.pipeline.inputs import for_simulation
from repho.data.sequence import HOISequence
from repho.sim.backend import SimBackend
from repho.sim.config import RenderConfig, SimConfig
from repho.sim.factory import make_backend
from repho.sim.render import check_rendering, render_side_by_side, write_png, write_video
from repho.sim.state import StateLayout, reference_states
from repho.task.config import TaskConfig
from repho.task.reference import reference_contact, sample_object_points
from repho.task.terminations import RULES, first_failure
from repho.utils.atomic import write_text_atomic


@dataclass(frozen=True)
class ReplayConfig:
    """Everything a replay depends on."""

    input: InputConfig = field(default_factory=InputConfig)
    """How the input is prepared (default: left as it is, so the replay shows the input itself)."""
    scene: SceneConfig = field(default_factory=SceneConfig)
    """How the scene is built."""
    sim: SimConfig = field(default_factory=SimConfig)
    """Simulator stepping."""
    task: TaskConfig = field(default_factory=TaskConfig)
    """S.6 thresholds, hand contact force threshold and object point sampling."""
    render: RenderConfig = field(default_factory=RenderConfig)
    """Video panels and camera."""
    video: bool = True
    """Write ``replay.mp4`` and ``replay_frame0.png`` (False: ``replay.json`` only)."""


@dataclass(frozen=True)
class Rollout:
    """What one PD replay produced, per frame t = 0..T-1 (frame 0 is the start state)."""

    qpos: np.ndarray
    """(T, nq) simulated qpos."""
    joints: np.ndarray
    """(T, 52, 3) simulated joint positions."""
    object_pos: np.ndarray
    """(T, 3) simulated object position."""
    object_quat: np.ndarray
    """(T, 4) simulated object orientation (wxyz)."""
    hand_force: np.ndarray
    """(T, 2) hand contact force magnitudes (N)."""
    finite: np.ndarray
    """(T,) bool simulator health."""


def pd_replay(seq: HOISequence, backend: SimBackend, layout: StateLayout) -> tuple[Rollout, np.ndarray]:
    """Run the reference's hinge angles as PD targets in env 0. Returns the rollout and (T, nq) reference qpos."""
    ref = reference_states(seq, layout)
    t_count = seq.num_frames
    backend.set_state(np.array([0]), ref.states[:1])
    qpos = np.empty((t_count, layout.nq))
    joints = np.empty((t_count, 52, 3))
    obj_pos = np.empty((t_count, 3))
    obj_quat = np.empty((t_count, 4))
    hand = np.empty((t_count, 2))
    finite = np.empty(t_count, dtype=bool)
    for t in range(t_count):
        if t > 0:
            backend.step(ref.hinges[t].reshape(1, -1))
        f = backend.frame()
        qpos[t] = backend.get_state(np.array([0]))[0, layout.qpos]
        joints[t] = f.body_pos[0].numpy()
        obj_pos[t] = f.object_pos[0].numpy()
        obj_quat[t] = f.object_quat[0].numpy()
        hand[t] = f.hand_force[0].numpy()
        finite[t] = bool(f.finite[0])
    return Rollout(qpos, joints, obj_pos, obj_quat, hand, finite), ref.qpos


def failure_frames(seq: HOISequence, rollout: Rollout, cfg: TaskConfig) -> tuple[dict[str, int | None], list[str]]:
    """S.6 rules over the replay: rule -> first frame it fires (None: never), and notes."""
    from repho.data.rotations import quat_to_matrix

    ref_joints = seq.joint_positions()
    points = sample_object_points(seq, cfg.num_object_points, cfg.object_points_seed)
    ref_points = np.einsum("tij,pj->tpi", seq.object_rot, points) + seq.object_pos[:, None]
    sim_rot = quat_to_matrix(np.where(np.isfinite(rollout.object_quat), rollout.object_quat, [1.0, 0, 0, 0]))
    sim_points = np.einsum("tij,pj->tpi", sim_rot, points) + rollout.object_pos[:, None]
    labels, notes = reference_contact(seq, ref_joints)
    in_contact = rollout.hand_force > cfg.contact_force_threshold
    first = first_failure(
        rollout.joints, ref_joints, sim_points, ref_points, in_contact, labels, rollout.joints[:, 0, 2],
        cfg.termination,
    )
    return first, list(notes)


def replay(
    input_path: Path,
    out_dir: Path,
    fmt: str | None = None,
    options: LoadOptions | None = None,
    cfg: ReplayConfig | None = None,
) -> dict:
    """Load ``input_path``, replay it with PD targets, write the outputs; returns the report dict."""
    cfg = cfg or ReplayConfig()
    started = time.perf_counter()
    loaded = load_sequence(input_path, fmt, options or LoadOptions())
    seq, input_notes = for_simulation(loaded.sequence, cfg.scene.timestep, cfg.sim.substeps, cfg.input)
    scene = build_scene(seq, cfg.scene)
    if cfg.video:
        check_rendering(scene.model, cfg.render)
    layout = StateLayout.from_scene(scene)
    backend = make_backend(scene, 1, cfg.sim)
    try:
        rollout, ref_qpos = pd_replay(seq, backend, layout)
    finally:
        backend.close()
    first, notes = failure_frames(seq, rollout, cfg.task)
    warnings = list(loaded.warnings) + input_notes + notes
    fired = [v for v in first.values() if v is not None]
    nonfinite = np.flatnonzero(~rollout.finite)
    report = {
        "input": str(input_path),
        "format": loaded.format,
        "frames": seq.num_frames,
        "fps": seq.fps,
        "first_failure": {rule: first[rule] for rule in RULES},
        "failure_frame": min(fired) if fired else None,
        "frames_until_failure": min(fired) if fired else seq.num_frames,
        "first_nonfinite_frame": int(nonfinite[0]) if nonfinite.size else None,
        "warnings": warnings,
    }
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    if cfg.video:
        frames = render_side_by_side(scene.model, [ref_qpos, rollout.qpos], ["reference", "simulation"],
                                     seq.root_pos, cfg.render)
        first_image: list[np.ndarray] = []

        def keep_first(images):
            for image in images:
                if not first_image:
                    first_image.append(image)
                yield image

        report["video"] = str(write_video(keep_first(frames), out_dir / "replay.mp4", seq.fps))
        report["frame0_png"] = str(write_png(first_image[0], out_dir / "replay_frame0.png"))
    report["seconds"] = round(time.perf_counter() - started, 3)
    write_text_atomic(out_dir / "replay.json", json.dumps(report, indent=2) + "\n")
    return report
