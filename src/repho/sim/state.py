"""Reference frames <-> simulator states (S.1 "Kinematic to Simulation HOI States").

A simulator state is MuJoCo's ``mj_getState`` vector for :data:`STATE_SPEC` (time, qpos, qvel,
act, history, plugin state and the solver warmstart), float64, so it can be put into any
``MjData`` with ``mj_setState`` and restarts a rollout bit-exactly. :class:`StateLayout` says where
the humanoid root, the 51 x 3 hinges and the object sit in it.

Reference -> state: the root and the object take the reference pose directly (S.1), the hinge
angles come from the continuous intrinsic-XYZ decomposition (:mod:`repho.sim.hinges`), and the
velocities are finite differences over the reference (central inside, one-sided at the ends).
MuJoCo's free-joint velocity is (linear velocity of the body origin in world, angular velocity in
the body frame); hinge velocities are the angle rates. State -> :class:`HOISequence` inverts the
pose part (root position, per-joint axis-angle, object pose).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import mujoco
import numpy as np
from scipy.signal import savgol_filter

from repho.data.rotations import (
    axis_angle_to_matrix,
    matrix_to_axis_angle,
    matrix_to_quat,
    quat_to_matrix,
)
from repho.data.sequence import HOISequence
from repho.data.skeleton import NUM_JOINTS
from repho.sim.hinges import axis_angle_from_hinge_angles, continuous_hinge_angles

if TYPE_CHECKING:
    from repho.assets.scene import Scene

STATE_SPEC = int(mujoco.mjtState.mjSTATE_FULLPHYSICS) | int(mujoco.mjtState.mjSTATE_WARMSTART)
"""The ``mjtState`` bits of a simulator state: everything that decides the next physics step."""

NUM_HINGE_JOINTS = NUM_JOINTS - 1
"""SMPL-H joints 1..51 carry three hinges each; joint 0 is the free root."""


def _component_offset(model: mujoco.MjModel, spec: int, bit: int) -> int:
    """Offset of component ``bit`` in a state vector of ``spec`` (components follow bit order)."""
    offset = 0
    for b in range(int(mujoco.mjtState.mjNSTATE)):
        flag = 1 << b
        if flag == bit:
            return offset
        if spec & flag:
            offset += mujoco.mj_stateSize(model, flag)
    raise ValueError(f"state bit {bit} not found")


@dataclass(frozen=True)
class StateLayout:
    """Where things are in a model's qpos / qvel and in a :data:`STATE_SPEC` state vector."""

    nq: int
    """Model qpos size."""
    nv: int
    """Model qvel size."""
    state_dim: int
    """Length of a state vector (``mj_stateSize(model, STATE_SPEC)``)."""
    time: int
    """Index of the simulation time in a state vector."""
    qpos: slice
    """qpos inside a state vector."""
    qvel: slice
    """qvel inside a state vector."""
    warmstart: slice
    """Solver warmstart (``qacc_warmstart``, nv) inside a state vector."""
    root_qpos: int
    """Humanoid free joint: qpos[root_qpos : +3] = pelvis position, [+3 : +7] = quaternion wxyz."""
    root_dof: int
    """Humanoid free joint: qvel[root_dof : +3] = linear (world), [+3 : +6] = angular (body frame)."""
    hinge_qpos: np.ndarray
    """(51, 3) int qpos address of the x, y, z hinge of SMPL-H joints 1..51."""
    hinge_dof: np.ndarray
    """(51, 3) int qvel address of the same hinges."""
    object_qpos: int
    """Object free joint qpos address (position, quaternion wxyz)."""
    object_dof: int
    """Object free joint qvel address (linear world, angular body frame)."""
    qpos0: np.ndarray
    """(nq,) the model's default qpos, used for coordinates a reference does not set."""

    @classmethod
    def from_model(
        cls,
        model: mujoco.MjModel,
        root_qpos: int,
        root_dof: int,
        hinge_qpos: np.ndarray,
        hinge_dof: np.ndarray,
        object_qpos: int,
        object_dof: int,
    ) -> StateLayout:
        """Layout of ``model`` given the joint addresses (as held by a ``Scene``)."""
        qpos_bit = int(mujoco.mjtState.mjSTATE_QPOS)
        qvel_bit = int(mujoco.mjtState.mjSTATE_QVEL)
        ws_bit = int(mujoco.mjtState.mjSTATE_WARMSTART)
        q0 = _component_offset(model, STATE_SPEC, qpos_bit)
        v0 = _component_offset(model, STATE_SPEC, qvel_bit)
        w0 = _component_offset(model, STATE_SPEC, ws_bit)
        return cls(
            nq=int(model.nq),
            nv=int(model.nv),
            state_dim=int(mujoco.mj_stateSize(model, STATE_SPEC)),
            time=_component_offset(model, STATE_SPEC, int(mujoco.mjtState.mjSTATE_TIME)),
            qpos=slice(q0, q0 + model.nq),
            qvel=slice(v0, v0 + model.nv),
            warmstart=slice(w0, w0 + model.nv),
            root_qpos=int(root_qpos),
            root_dof=int(root_dof),
            hinge_qpos=np.asarray(hinge_qpos, dtype=np.int64).reshape(NUM_HINGE_JOINTS, 3),
            hinge_dof=np.asarray(hinge_dof, dtype=np.int64).reshape(NUM_HINGE_JOINTS, 3),
            object_qpos=int(object_qpos),
            object_dof=int(object_dof),
            qpos0=np.array(model.qpos0, dtype=np.float64),
        )

    @classmethod
    def from_scene(cls, scene: Scene) -> StateLayout:
        """Layout of a built scene (its model and index maps)."""
        return cls.from_model(
            scene.model, scene.root_qpos, scene.root_dof, scene.hinge_qpos, scene.hinge_dof,
            scene.object_qpos, scene.object_dof,
        )


@dataclass(frozen=True)
class ReferenceStates:
    """A reference sequence as simulator quantities, one row per frame."""

    hinges: np.ndarray
    """(T, 51, 3) continuous hinge angles (the PD targets that reproduce the reference pose)."""
    qpos: np.ndarray
    """(T, nq) generalized positions."""
    qvel: np.ndarray
    """(T, nv) finite-difference generalized velocities."""
    states: np.ndarray
    """(T, state_dim) full states (time 0, zero warmstart) to reset an env at any frame."""


@dataclass(frozen=True)
class Pose:
    """The pose part of a HOISequence, per frame."""

    root_pos: np.ndarray
    """(T, 3) pelvis position."""
    joint_rot: np.ndarray
    """(T, 52, 3) local axis-angle per joint (0 = root orientation in world)."""
    object_pos: np.ndarray
    """(T, 3) object position."""
    object_rot: np.ndarray
    """(T, 3, 3) world-from-object rotation."""


def reference_hinges(seq: HOISequence, first: np.ndarray | None = None) -> np.ndarray:
    """(T, 51, 3) hinge angles of SMPL-H joints 1..51, continuous over the sequence.

    ``first`` (51, 3) picks frame 0's branch nearest to it (default: the smaller-norm branch).
    """
    return continuous_hinge_angles(axis_angle_to_matrix(seq.joint_rot[:, 1:]), first)


def angular_velocity_local(rot: np.ndarray, dt: float) -> np.ndarray:
    """(T, 3, 3) orientations sampled every ``dt`` -> (T, 3) angular velocity in the body frame.

    ``log(R_t^T R_{t+1}) / dt`` per interval; frame t averages its two intervals (central
    difference), the end frames take their one interval. (The axis of ``R_t^T R_{t+1}`` is the
    same in the frames of R_t and R_{t+1}, so the two intervals may be averaged.)
    """
    step = matrix_to_axis_angle(np.swapaxes(rot[:-1], -1, -2) @ rot[1:]) / dt
    out = np.empty(rot.shape[:-2] + (3,))
    out[0] = step[0]
    out[-1] = step[-1]
    out[1:-1] = 0.5 * (step[:-1] + step[1:])
    return out


def linear_velocity(x: np.ndarray, dt: float) -> np.ndarray:
    """(T, ...) samples every ``dt`` -> (T, ...) rates (central inside, one-sided at the ends)."""
    return np.gradient(np.asarray(x, dtype=np.float64), dt, axis=0)


def reference_qpos(seq: HOISequence, layout: StateLayout, hinges: np.ndarray) -> np.ndarray:
    """(T, nq) qpos of every frame: root and object pose from the reference, hinges given (T, 51, 3)."""
    t = seq.num_frames
    qpos = np.tile(layout.qpos0, (t, 1))
    r = layout.root_qpos
    qpos[:, r : r + 3] = seq.root_pos
    qpos[:, r + 3 : r + 7] = matrix_to_quat(axis_angle_to_matrix(seq.joint_rot[:, 0]))
    qpos[:, layout.hinge_qpos] = hinges
    o = layout.object_qpos
    qpos[:, o : o + 3] = seq.object_pos
    qpos[:, o + 3 : o + 7] = matrix_to_quat(seq.object_rot)
    return qpos


def fit_window(window: int, frames: int) -> int:
    """The odd Savitzky-Golay window actually used: ``window`` made odd (one less), at most the
    odd number of frames there are; below 3 it is 1 (central differences)."""
    w = min(window, frames)
    w = w if w % 2 == 1 else w - 1
    return w if w >= 3 else 1


def smoothed(x: np.ndarray, window: int) -> np.ndarray:
    """(T, ...) -> (T, ...) a local quadratic fit over ``window`` frames (Savitzky-Golay), the ends
    fitted to the first and last window; unchanged for a window of 1."""
    w = fit_window(window, x.shape[0])
    if w == 1:
        return np.asarray(x, dtype=np.float64)
    return savgol_filter(np.asarray(x, dtype=np.float64), w, 2, axis=0, mode="interp")


def smoothed_rate(x: np.ndarray, dt: float, window: int) -> np.ndarray:
    """(T, ...) samples every ``dt`` -> (T, ...) rates: the derivative of a local quadratic fit over
    ``window`` frames (Savitzky-Golay), or :func:`linear_velocity` for a window of 1."""
    w = fit_window(window, x.shape[0])
    if w == 1:
        return linear_velocity(x, dt)
    return savgol_filter(np.asarray(x, dtype=np.float64), w, 2, deriv=1, delta=dt, axis=0, mode="interp")


def reference_qvel(seq: HOISequence, layout: StateLayout, hinges: np.ndarray, window: int = 1) -> np.ndarray:
    """(T, nv) velocities of the reference (free joints as MuJoCo defines them): central
    differences for ``window`` 1, else the rates of a local quadratic fit over ``window`` frames
    (:func:`smoothed_rate`; the angular velocities are smoothed by the same fit), so that a
    reconstruction's per-frame jitter does not become a start state's velocity
    (:attr:`repho.task.config.TaskConfig.state_velocity_window`). Hinge angles are unwrapped
    first (a hinge passing +-pi is not a full turn in one frame)."""
    return _rates(layout, 1.0 / seq.fps, window, seq.root_pos, axis_angle_to_matrix(seq.joint_rot[:, 0]), hinges,
                  seq.object_pos, seq.object_rot)


def qvel_from_qpos(layout: StateLayout, qpos: np.ndarray, fps: float, window: int) -> np.ndarray:
    """(T, nq) positions of consecutive frames -> (T, nv) their velocities as :func:`reference_qvel`
    computes them from the sequence (the same fit over ``window`` frames; 0: at rest, all zero), for
    the start states of other velocity estimates (:mod:`repho.control.start_velocity`)."""
    qpos = np.asarray(qpos, dtype=np.float64)
    if window == 0:
        return np.zeros((qpos.shape[0], layout.nv))
    r, o = layout.root_qpos, layout.object_qpos
    return _rates(layout, 1.0 / fps, window, qpos[:, r : r + 3], quat_to_matrix(_unit(qpos[:, r + 3 : r + 7])),
                  qpos[:, layout.hinge_qpos], qpos[:, o : o + 3], quat_to_matrix(_unit(qpos[:, o + 3 : o + 7])))


def _rates(layout: StateLayout, dt: float, window: int, root_pos: np.ndarray, root_rot: np.ndarray,
           hinges: np.ndarray, object_pos: np.ndarray, object_rot: np.ndarray) -> np.ndarray:
    """(T, nv) the velocities of :func:`reference_qvel` from the per-frame quantities."""
    qvel = np.zeros((root_pos.shape[0], layout.nv))
    r = layout.root_dof
    qvel[:, r : r + 3] = smoothed_rate(root_pos, dt, window)
    qvel[:, r + 3 : r + 6] = smoothed(angular_velocity_local(root_rot, dt), window)
    qvel[:, layout.hinge_dof] = smoothed_rate(np.unwrap(hinges, axis=0), dt, window)
    o = layout.object_dof
    qvel[:, o : o + 3] = smoothed_rate(object_pos, dt, window)
    qvel[:, o + 3 : o + 6] = smoothed(angular_velocity_local(object_rot, dt), window)
    return qvel


def states_from_qpos_qvel(layout: StateLayout, qpos: np.ndarray, qvel: np.ndarray) -> np.ndarray:
    """(T, nq), (T, nv) -> (T, state_dim) states with time 0, no activation and zero warmstart."""
    states = np.zeros((qpos.shape[0], layout.state_dim))
    states[:, layout.qpos] = qpos
    states[:, layout.qvel] = qvel
    return states


def reference_states(seq: HOISequence, layout: StateLayout, first: np.ndarray | None = None,
                     velocity_window: int = 1) -> ReferenceStates:
    """Every frame of ``seq`` as simulator quantities (S.1); ``first`` as in :func:`reference_hinges`,
    ``velocity_window`` as in :func:`reference_qvel`."""
    hinges = reference_hinges(seq, first)
    qpos = reference_qpos(seq, layout, hinges)
    qvel = reference_qvel(seq, layout, hinges, velocity_window)
    return ReferenceStates(hinges=hinges, qpos=qpos, qvel=qvel, states=states_from_qpos_qvel(layout, qpos, qvel))


def pose_from_qpos(layout: StateLayout, qpos: np.ndarray) -> Pose:
    """(T, nq) qpos -> the HOISequence pose fields (quaternions are normalised first)."""
    qpos = np.asarray(qpos, dtype=np.float64)
    r, o = layout.root_qpos, layout.object_qpos
    joint_rot = np.empty((qpos.shape[0], NUM_JOINTS, 3))
    joint_rot[:, 0] = matrix_to_axis_angle(quat_to_matrix(_unit(qpos[:, r + 3 : r + 7])))
    joint_rot[:, 1:] = axis_angle_from_hinge_angles(qpos[:, layout.hinge_qpos])
    return Pose(
        root_pos=qpos[:, r : r + 3].copy(),
        joint_rot=joint_rot,
        object_pos=qpos[:, o : o + 3].copy(),
        object_rot=quat_to_matrix(_unit(qpos[:, o + 3 : o + 7])),
    )


def sequence_from_states(layout: StateLayout, states: np.ndarray, template: HOISequence) -> HOISequence:
    """(T, state_dim) simulated states -> ``template`` with its pose replaced (same T required).

    Everything that is not pose (fps, skeleton, mesh, contact labels, validity) comes from
    ``template``, so a recovered result keeps the input's metadata.
    """
    pose = pose_from_qpos(layout, np.asarray(states)[:, layout.qpos])
    return template.replace(
        root_pos=pose.root_pos, joint_rot=pose.joint_rot, object_pos=pose.object_pos, object_rot=pose.object_rot
    )


def _unit(q: np.ndarray) -> np.ndarray:
    return q / np.linalg.norm(q, axis=-1, keepdims=True)
