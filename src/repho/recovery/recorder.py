"""Per-env trajectories between a reset and the end of the episode, turned into :class:`Rollout`.

An episode of the tracking env spans several PPO horizons; the recorder keeps each env's frames,
states, contact points and rewards until the env is done, so the buffer update of Alg. 2 runs once
per finished rollout.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from repho.recovery.rollout import Rollout


class EpisodeRecorder:
    """Preallocated (E, max_steps + 1, ...) arrays, one row of frames per env."""

    def __init__(self, num_envs: int, max_steps: int, state_dim: int, num_hand_joints: int, direction: int) -> None:
        """``max_steps``: the longest episode (steps); a longer one raises."""
        self.direction = direction
        self.max_steps = max_steps
        self.frames = np.zeros((num_envs, max_steps + 1), dtype=np.int64)
        self.states = np.zeros((num_envs, max_steps + 1, state_dim))
        self.cps = np.full((num_envs, max_steps + 1, num_hand_joints), -1, dtype=np.int32)
        self.rewards = np.zeros((num_envs, max_steps))
        self.steps = np.zeros(num_envs, dtype=np.int64)
        self.start_slot = np.full(num_envs, -1, dtype=np.int64)

    def begin(self, env_ids: np.ndarray, frames: np.ndarray, states: np.ndarray, cps: np.ndarray, slots: np.ndarray) -> None:
        """Envs ``env_ids (n,)`` start at ``frames (n,)`` in ``states (n, D)`` with ``cps (n, H)``."""
        self.frames[env_ids, 0] = frames
        self.states[env_ids, 0] = states
        self.cps[env_ids, 0] = cps
        self.start_slot[env_ids] = slots
        self.steps[env_ids] = 0

    def record(self, frames: np.ndarray, states: np.ndarray, rewards: np.ndarray, cps: np.ndarray) -> None:
        """One step of every env: ``frames (E,)`` reached, ``states (E, D)`` after it, ``rewards (E,)``."""
        k = self.steps
        if int(k.max()) >= self.max_steps:
            raise RuntimeError(f"episode longer than {self.max_steps} steps")
        rows = np.arange(len(k))
        self.rewards[rows, k] = rewards
        self.frames[rows, k + 1] = frames
        self.states[rows, k + 1] = states
        self.cps[rows, k + 1] = cps
        self.steps += 1

    def rollout(self, env: int) -> Rollout:
        """The recorded trajectory of env ``env`` (copies)."""
        n = int(self.steps[env])
        return Rollout(
            direction=self.direction,
            frames=self.frames[env, : n + 1].copy(),
            states=self.states[env, : n + 1].copy(),
            cps=self.cps[env, : n + 1].copy(),
            rewards=self.rewards[env, :n].copy(),
        )

    def starts(self) -> dict[str, Any]:
        """Start frame, state, contact points and slot of every env's current episode."""
        return {
            "frames": self.frames[:, 0].copy(), "states": self.states[:, 0].copy(), "cps": self.cps[:, 0].copy(),
            "slots": self.start_slot.copy(),
        }
