"""A tiny tracking env with the TrackingEnv protocol, for the rl tests (no physics).

Each env holds a point ``x (D,)`` that must follow a reference curve ``ref (T, D)``: an action
moves it by ``STEP * clip(a, -1, 1)``; reward ``exp(-10 |x - ref[next]|^2)``; terminated when the
mean deviation exceeds 0.5; truncated at the reference end. Observation ``[x - ref[f], ref[f+d] - ref[f]]``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

STEP = 0.2


@dataclass
class ToyStepOut:
    obs: torch.Tensor
    reward: torch.Tensor
    done: torch.Tensor
    terminated: torch.Tensor
    truncated: torch.Tensor
    info: dict[str, Any]


class ToyTrackingEnv:
    def __init__(self, num_envs: int, num_frames: int = 60, dim: int = 4) -> None:
        self.num_envs, self.num_frames, self.dim = num_envs, num_frames, dim
        self.obs_dim, self.action_dim = 2 * dim, dim
        t = np.arange(num_frames)[:, None]
        self.reference = (0.5 * np.sin(0.15 * t + np.arange(dim)[None, :])).astype(np.float64)
        self.x = np.zeros((num_envs, dim))
        self.frame = np.zeros(num_envs, dtype=np.int64)
        self.direction = 1

    def reference_states(self) -> np.ndarray:
        return self.reference.copy()

    def _obs(self, ids: np.ndarray) -> torch.Tensor:
        f = self.frame[ids]
        nxt = np.clip(f + self.direction, 0, self.num_frames - 1)
        obs = np.concatenate([self.x[ids] - self.reference[f], self.reference[nxt] - self.reference[f]], axis=1)
        return torch.as_tensor(obs, dtype=torch.float32)

    def reset(self, env_ids, frames, states, direction) -> torch.Tensor:
        env_ids = np.asarray(env_ids)
        self.direction = direction
        self.frame[env_ids] = frames
        self.x[env_ids] = states
        return self._obs(env_ids)

    def step(self, actions: torch.Tensor) -> ToyStepOut:
        a = np.clip(actions.detach().cpu().numpy().astype(np.float64), -1.0, 1.0)
        self.x = self.x + STEP * a
        self.frame = np.clip(self.frame + self.direction, 0, self.num_frames - 1)
        err = self.x - self.reference[self.frame]
        reward = np.exp(-10.0 * (err ** 2).sum(axis=1))
        deviation = np.abs(err).mean(axis=1) > 0.5
        end = self.frame == (self.num_frames - 1 if self.direction > 0 else 0)
        truncated = end & ~deviation
        ids = np.arange(self.num_envs)
        return ToyStepOut(
            obs=self._obs(ids),
            reward=torch.as_tensor(reward, dtype=torch.float32),
            done=torch.as_tensor(deviation | truncated),
            terminated=torch.as_tensor(deviation),
            truncated=torch.as_tensor(truncated),
            info={
                "frame": self.frame.copy(), "reward_terms": {"track": torch.as_tensor(reward)},
                "termination": {"deviation": torch.as_tensor(deviation)}, "state": self.x.copy(),
                "nonfinite": torch.zeros(self.num_envs, dtype=torch.bool),
            },
        )
