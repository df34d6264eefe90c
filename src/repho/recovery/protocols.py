"""What the recovery needs from a tracking env beyond :class:`repho.rl.protocols.VecEnv`.

``repho.recovery.tracking_env.RecoveryTrackingEnv`` adapts ``repho.task.env.TrackingEnv`` to it;
the tests use a toy env with the same members.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from repho.rl.protocols import StepOutLike


@dataclass(frozen=True, eq=False)
class Measurement:
    """The simulated quantities of S.2 / S.6 for every env, at its current frame."""

    contact_points: np.ndarray
    """(E, H) int32 contact points observed now (:func:`repho.recovery.contact_points.contact_points`)."""
    joints: np.ndarray
    """(E, 52, 3) joint (body) positions, SMPL-H order."""
    object_points: np.ndarray
    """(E, P, 3) the env's object surface points in world."""
    hand_contact: np.ndarray
    """(E, 2) bool simulated hand contact (left, right)."""


class RecoveryEnv(Protocol):
    """A vectorised tracking env of one direction that the recovery trainer can steer."""

    num_envs: int
    obs_dim: int
    action_dim: int

    def reset(self, env_ids: np.ndarray, frames: np.ndarray, states: np.ndarray, direction: int):
        """As ``VecEnv.reset``; returns observations ``(n, obs_dim)``."""
        ...

    def step(self, actions) -> StepOutLike:
        """As ``VecEnv.step``."""
        ...

    def set_tracking_target(self, frames: np.ndarray, states: np.ndarray, source_direction: int) -> None:
        """Make the simulator ``states (n, D)`` the reference at ``frames (n,)`` that rewards,
        observations and early termination use from now on (B_track^d, Alg. 3 lines 66/69);
        ``source_direction`` is the direction of the rollout the states came from."""
        ...

    def time_reversed(self, states: np.ndarray) -> np.ndarray:
        """(n, D) states with every velocity negated (the same configuration moving backwards)."""
        ...

    def set_contact_table(self, table: np.ndarray) -> None:
        """(T, H) contact points the E^cp term (Eq. 10) uses at each reference frame (-1 = none)."""
        ...

    def measure(self) -> Measurement:
        """The current simulated quantities of every env (after a step, before any reset)."""
        ...
