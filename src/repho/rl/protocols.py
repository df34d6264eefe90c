"""What the runner needs from an environment, a start sampler and a per-step hook.

:class:`VecEnv` is the rl view of ``repho.task.env.TrackingEnv`` (docs/architecture.md): envs are
never auto-reset; the runner resets the done ones at frames and states a :class:`StartSampler` picks.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
import torch


class StepOutLike(Protocol):
    """The fields of ``repho.task.env.StepOut`` the runner reads."""

    obs: torch.Tensor
    """(E, obs_dim) observation after the step (before any reset)."""
    reward: torch.Tensor
    """(E,) reward of the step."""
    done: torch.Tensor
    """(E,) bool, terminated | truncated."""
    terminated: torch.Tensor
    """(E,) bool, an early-termination rule fired (S.6): no bootstrap."""
    truncated: torch.Tensor
    """(E,) bool, cut short (end of the reference): bootstrap."""
    info: Mapping[str, Any]
    """``frame (E,)``, ``reward_terms`` {name: (E,)}, ``termination`` {rule: (E,) bool}, ``state (E, S)``."""


class VecEnv(Protocol):
    """A vectorised tracking env (``repho.task.env.TrackingEnv`` satisfies it)."""

    num_envs: int
    obs_dim: int
    action_dim: int

    def reset(self, env_ids: np.ndarray, frames: np.ndarray, states: np.ndarray, direction: int) -> torch.Tensor:
        """Put envs ``env_ids (n,)`` at reference ``frames (n,)`` in physical ``states (n, S)``;
        returns their observations ``(n, obs_dim)``."""
        ...

    def step(self, actions: torch.Tensor) -> StepOutLike:
        """Advance every env one control step with ``actions (E, A)``."""
        ...


class StartSampler(Protocol):
    """Chooses where reset envs start: baseline RSI, or the recovery's Alg. 2 sampling."""

    def __call__(self, env_ids: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """Start ``frames (n,) int`` and ``states (n, S) float64`` for ``env_ids (n,)``."""
        ...


@dataclass(frozen=True)
class StepRecord:
    """What a per-step hook sees after each env step (the recovery builds its buffers from it)."""

    epoch: int
    """Epoch being collected."""
    t: int
    """Step index inside the horizon."""
    start_frame: np.ndarray
    """(E,) reference frame each env's current episode started at."""
    episode_step: np.ndarray
    """(E,) steps taken in the current episode, this one included."""
    actions: torch.Tensor
    """(E, A) actions applied."""
    out: StepOutLike
    """The env's step output (obs, reward, done, terminated, truncated, info with frame and state)."""
    done: np.ndarray
    """(E,) bool, episode ended here (env done or the runner's max-episode-length truncation)."""


class StepHook(Protocol):
    """Called after every env step, before the done envs are reset."""

    def __call__(self, record: StepRecord) -> None:
        """Observe one step."""
        ...
