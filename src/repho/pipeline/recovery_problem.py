"""What ``repho recover`` needs from one input sequence: envs of both directions sharing one
reference, K as simulator states, the S.6 check against the input, and states -> sequence.

:func:`build_recovery_problem` builds it on MuJoCo (scene, ``MujocoCPUBackend``, ``TrackingEnv``);
tests can build a :class:`RecoveryProblem` on any env with the recovery's env members.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from repho.assets.scene import build_scene
from repho.data.kinematics import forward_kinematics
from repho.data.rotations import matrix_to_quat
from repho.data.sequence import HOISequence
from repho.presets import RunConfig
from repho.recovery.protocols import RecoveryEnv
from repho.recovery.result import KinematicCheck
from repho.recovery.tracking_env import RecoveryTrackingEnv
from repho.sim.mujoco_cpu import MujocoCPUBackend
from repho.sim.state import StateLayout, pose_from_qpos, reference_states, sequence_from_states
from repho.task.config import TaskConfig
from repho.task.distance_field import build_distance_field
from repho.task.env import TrackingEnv
from repho.task.reference import Reference, Targets, forward_targets, reference_contact, sample_object_points


@dataclass(frozen=True, eq=False)
class RecoveryProblem:
    """One sequence prepared for the recovery."""

    sequence: HOISequence
    """The kinematic input K (the S.6 reference of the final evaluation)."""
    make_env: Callable[[int, int, TaskConfig], RecoveryEnv]
    """``(direction, num_envs, task config) -> env``; every env shares one tracking reference."""
    kinematic_states: Callable[[int], np.ndarray]
    """``direction -> (T, D)`` K[t] as simulator states in that direction's time."""
    kinematic_check: KinematicCheck
    """The input as the S.6 rules see it."""
    sequence_from_states: Callable[[np.ndarray], HOISequence]
    """``(T, D)`` simulator states -> the input sequence with that pose."""

    @property
    def num_frames(self) -> int:
        """T."""
        return self.sequence.num_frames


def result_task_config(task: TaskConfig, num_frames: int) -> TaskConfig:
    """The task config of the final inference: S.6 early termination off (failures are detected
    afterwards against the input) and no time limit within the sequence."""
    term = dataclasses.replace(task.termination, enabled=False, max_episode_length=num_frames + 1)
    return dataclasses.replace(task, termination=term)


def build_recovery_problem(seq: HOISequence, cfg: RunConfig) -> RecoveryProblem:
    """Scene, state layout and one shared :class:`repho.task.reference.Reference` for ``seq``."""
    scene = build_scene(seq, cfg.scene)
    layout = StateLayout.from_scene(scene)
    ref_states = reference_states(seq, layout)
    targets, joints = forward_targets(seq, ref_states.hinges)
    contact, notes = reference_contact(seq, joints)
    points = sample_object_points(seq, cfg.task.num_object_points, cfg.task.object_points_seed)
    field = build_distance_field(seq.object_vertices, seq.object_faces, cfg.task.distance_field)
    reference = Reference(seq.fps, targets, contact, points, ref_states.states, layout.qvel, field, notes=notes)
    kin_points = np.einsum("tij,pj->tpi", seq.object_rot, points) + seq.object_pos[:, None]
    check = KinematicCheck(joints=np.asarray(joints), object_points=kin_points, contact=np.asarray(contact, dtype=bool))
    o = layout.object_dof

    def targets_from_states(states: np.ndarray) -> Targets:
        qpos = states[:, layout.qpos]
        pose = pose_from_qpos(layout, qpos)
        pos, rot = forward_kinematics(pose.root_pos, pose.joint_rot, seq.skeleton_offsets)
        return Targets(
            body_pos=pos, body_quat=matrix_to_quat(rot), hinge=qpos[:, layout.hinge_qpos],
            object_pos=pose.object_pos, object_quat=matrix_to_quat(pose.object_rot),
            object_linvel=states[:, layout.qvel][:, o : o + 3],
        )

    def make_env(direction: int, num_envs: int, task: TaskConfig) -> RecoveryEnv:
        backend = MujocoCPUBackend(scene, num_envs, cfg.sim)
        env = TrackingEnv(backend, reference, task)
        return RecoveryTrackingEnv(env, direction, targets_from_states, layout.qvel)

    frames = np.arange(seq.num_frames)
    return RecoveryProblem(
        sequence=seq,
        make_env=make_env,
        kinematic_states=lambda d: reference.kinematic_states(frames, d),
        kinematic_check=check,
        sequence_from_states=lambda states: sequence_from_states(layout, states, seq),
    )
