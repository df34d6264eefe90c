"""``repho.task.env.TrackingEnv`` seen as a :class:`~repho.recovery.protocols.RecoveryEnv` of one direction.

The tracking target B_track^d is the env reference's targets of direction d
(``Reference.replace_targets``); the contact points of E^cp are its contact-point table
(``Reference.set_contact_points``). Several envs (training, inference, result) may share one
``Reference``: each adapter writes only its own direction.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch

from repho.recovery.buffers import HAND_JOINTS
from repho.recovery.contact_points import contact_points
from repho.recovery.protocols import Measurement
from repho.task.env import StepOut, TrackingEnv
from repho.task.reference import Targets
from repho.task.torch_rotations import quat_to_matrix


class RecoveryTrackingEnv:
    """A TrackingEnv whose envs all run in ``direction``."""

    def __init__(
        self, env: TrackingEnv, direction: int, targets_from_states: Callable[[np.ndarray], Targets],
        velocity_columns: slice,
    ) -> None:
        """``targets_from_states``: (n, D) simulator states -> their :class:`Targets`;
        ``velocity_columns``: the state columns holding velocities."""
        self.env = env
        self.direction = direction
        self.targets_from_states = targets_from_states
        self.velocity_columns = velocity_columns
        self.num_envs, self.obs_dim, self.action_dim = env.num_envs, env.obs_dim, env.action_dim
        self._hand = torch.as_tensor(HAND_JOINTS, device=env.device)

    def reset(self, env_ids: np.ndarray, frames: np.ndarray, states: np.ndarray, direction: int) -> torch.Tensor:
        """``TrackingEnv.reset``."""
        return self.env.reset(env_ids, frames, states, direction)

    def step(self, actions: torch.Tensor) -> StepOut:
        """``TrackingEnv.step``."""
        return self.env.step(actions)

    def set_tracking_target(self, frames: np.ndarray, states: np.ndarray, source_direction: int) -> None:
        """B_track^d[frames] <- states (Alg. 3 lines 66 / 69)."""
        targets = self.targets_from_states(np.asarray(states, dtype=np.float64))
        self.env.reference.replace_targets(self.direction, np.asarray(frames), targets, source_direction)

    def time_reversed(self, states: np.ndarray) -> np.ndarray:
        """States with their velocity columns negated."""
        out = np.array(states, dtype=np.float64, copy=True)
        out[:, self.velocity_columns] *= -1.0
        return out

    def set_contact_table(self, table: np.ndarray) -> None:
        """The (T, 32) contact points E^cp uses in this direction."""
        self.env.reference.set_contact_points(self.direction, table)

    def measure(self) -> Measurement:
        """Joints, object points, hand contact and contact points (S.2) of every env, from the simulator."""
        env = self.env
        sim = env.backend.frame()
        body = sim.body_pos.to(env.device)
        points = env.reference.world_points(sim.object_pos.to(env.device), quat_to_matrix(sim.object_quat.to(env.device)))
        hand = sim.hand_force.to(env.device) > env.cfg.contact_force_threshold
        ref = env.reference.contact[env.reference.clamp(env.frame)]
        cps = contact_points(body[:, self._hand], points, hand, ref, env.cfg.contact_point_distance)
        return Measurement(
            contact_points=cps, joints=body.cpu().numpy().astype(np.float64),
            object_points=points.cpu().numpy().astype(np.float64), hand_contact=hand.cpu().numpy(),
        )
