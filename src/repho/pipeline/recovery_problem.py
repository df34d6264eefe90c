"""What ``repho recover`` needs from one input sequence: envs of both directions sharing one
reference, K as simulator states, the S.6 check against the input, and states -> sequence.

:func:`build_recovery_problem` builds it on MuJoCo (scene, the backend of ``cfg.sim``, ``TrackingEnv``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from repho.assets.scene import build_scene
from repho.data.sequence import HOISequence
from repho.pipeline.inputs import for_simulation
from repho.presets import RunConfig
from repho.recovery.protocols import RecoveryEnv
from repho.recovery.result import KinematicCheck
from repho.recovery.tracking_env import RecoveryTrackingEnv
from repho.sim.config import RenderConfig
from repho.sim.factory import make_backend
from repho.sim.render import render_side_by_side, write_video
from repho.sim.state import StateLayout, sequence_from_states
from repho.task.config import TaskConfig
from repho.task.env import TrackingEnv
from repho.task.reference import Reference, StateTargets, build_reference


EnvFactory = Callable[[int, int, TaskConfig], RecoveryEnv]
"""``(direction, num_envs, task config) -> env``."""


@dataclass(frozen=True, eq=False)
class RecoveryProblem:
    """One sequence prepared for the recovery."""

    sequence: HOISequence
    """The kinematic input K (the S.6 reference of the final evaluation)."""
    open_envs: Callable[[], EnvFactory]
    """A fresh tracking reference (targets = the input) and the factory of envs that share it;
    one per run, since the recovery's tracking-target updates rewrite that reference."""
    kinematic_states: Callable[[int], np.ndarray]
    """``direction -> (T, D)`` K[t] as simulator states in that direction's time."""
    kinematic_check: KinematicCheck
    """The input as the S.6 rules see it."""
    sequence_from_states: Callable[[np.ndarray], HOISequence]
    """``(T, D)`` simulator states -> the input sequence with that pose."""
    render_video: Callable[[np.ndarray, Path], Path] | None
    """``(result states (T, D), path) -> path``: input and result side by side as mp4 (None: no scene)."""

    @property
    def num_frames(self) -> int:
        """T."""
        return self.sequence.num_frames


def result_task_config(task: TaskConfig, num_frames: int) -> TaskConfig:
    """The task config of the final inference: S.6 early termination off (failures are detected
    afterwards against the input) and no time limit within the sequence."""
    term = dataclasses.replace(task.termination, enabled=False, max_episode_length=num_frames + 1)
    return dataclasses.replace(task, termination=term)


def kinematic_check(reference: Reference) -> KinematicCheck:
    """The input as the S.6 rules see it, from a reference whose targets are still the input's."""
    frames = torch.arange(reference.num_frames)
    fwd = torch.ones(reference.num_frames, dtype=torch.long)
    return KinematicCheck(
        joints=reference.frames(frames, fwd).body_pos.cpu().numpy().astype(np.float64),
        object_points=reference.reference_points(frames, fwd).cpu().numpy().astype(np.float64),
        contact=reference.contact.cpu().numpy().astype(bool).copy(),
    )


def build_recovery_problem(seq: HOISequence, cfg: RunConfig) -> RecoveryProblem:
    """Scene and state layout of ``seq``; each :attr:`RecoveryProblem.open_envs` call builds a
    fresh :class:`repho.task.reference.Reference` shared by the envs of one run. ``seq`` is first
    brought to the control rate and prepared (:func:`repho.pipeline.inputs.for_simulation`)."""
    seq, _ = for_simulation(seq, cfg.scene.timestep, cfg.sim.substeps, cfg.input)
    scene = build_scene(seq, cfg.scene)
    layout = StateLayout.from_scene(scene)
    reference = build_reference(seq, scene, cfg.task)
    frames = np.arange(seq.num_frames)
    check = kinematic_check(reference)  # this reference is never given to an env: it keeps the input
    targets_from_states = StateTargets(scene)

    def open_envs() -> EnvFactory:
        shared = build_reference(seq, scene, cfg.task)

        def make_env(direction: int, num_envs: int, task: TaskConfig) -> RecoveryEnv:
            env = TrackingEnv(make_backend(scene, num_envs, cfg.sim), shared, task)
            return RecoveryTrackingEnv(env, direction, targets_from_states, layout.qvel)

        return make_env

    kin_qpos = reference.kinematic_states(frames, 1)[:, layout.qpos]

    def render_video(states: np.ndarray, path: Path) -> Path:
        panels = [kin_qpos, np.asarray(states)[:, layout.qpos]]
        images = render_side_by_side(scene.model, panels, ["input", "result"], seq.root_pos, RenderConfig())
        return write_video(images, path, seq.fps)

    return RecoveryProblem(
        sequence=seq,
        open_envs=open_envs,
        kinematic_states=lambda d: reference.kinematic_states(frames, d),
        kinematic_check=check,
        sequence_from_states=lambda states: sequence_from_states(layout, states, seq),
        render_video=render_video,
    )
