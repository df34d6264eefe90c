"""The rl toy env (a point following a curve, no physics) with the members the recovery steers."""

from __future__ import annotations

import numpy as np
import torch
from rl_toy_env import ToyTrackingEnv

from repho.recovery.buffers import NUM_HAND_JOINTS
from repho.recovery.protocols import Measurement


class ToyRecoveryEnv(ToyTrackingEnv):
    """``set_tracking_target`` overwrites the curve; contact points are always undefined."""

    def __init__(self, num_envs: int, num_frames: int = 60, dim: int = 4, terminations: bool = True) -> None:
        super().__init__(num_envs, num_frames, dim)
        self.terminations = terminations
        self.kinematic = self.reference.copy()
        self.contact_table = None
        self.target_calls: list[tuple[np.ndarray, int]] = []

    def set_tracking_target(self, frames, states, source_direction) -> None:
        self.reference[np.asarray(frames)] = states
        self.target_calls.append((np.asarray(frames).copy(), source_direction))

    def step(self, actions):
        out = super().step(actions)
        if self.terminations:
            return out
        end = out.truncated
        off = torch.zeros_like(out.terminated)
        info = {**out.info, "termination": {"deviation": off}}
        return type(out)(obs=out.obs, reward=out.reward, done=end, terminated=off, truncated=end, info=info)

    def time_reversed(self, states):
        return np.asarray(states).copy()

    def set_contact_table(self, table) -> None:
        self.contact_table = np.asarray(table).copy()

    def measure(self) -> Measurement:
        e = self.num_envs
        return Measurement(
            contact_points=np.full((e, NUM_HAND_JOINTS), -1, dtype=np.int32),
            joints=np.tile([0.0, 0.0, 1.0], (e, 52, 1)),  # standing: root 1 m above the ground
            object_points=np.zeros((e, 4, 3)),
            hand_contact=np.zeros((e, 2), dtype=bool),
        )
