"""One finished rollout (Alg. 2 lines 21-22) and the per-frame L and R computed along it.

A rollout of direction d starts at reference frame ``frames[0]`` = t_start and ends at
``frames[-1]`` = t_end (the frame where it terminated or was truncated). ``rewards[k]`` is the
reward of the step from ``frames[k]`` to ``frames[k+1]``, so n steps give n + 1 frames.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, eq=False)
class Rollout:
    """The trajectory tau of one environment between a reset and the end of its episode."""

    direction: int
    """+1 forward, -1 backward."""
    frames: np.ndarray
    """(n+1,) int reference frames passed, t_start first and t_end last."""
    states: np.ndarray
    """(n+1, D) float64 simulator state at each of those frames (row 0 = the start state)."""
    cps: np.ndarray
    """(n+1, H) int32 contact points observed at each frame (-1 = none)."""
    rewards: np.ndarray
    """(n,) float step rewards."""

    def __post_init__(self) -> None:
        n = len(self.rewards)
        if self.frames.shape != (n + 1,) or len(self.states) != n + 1 or len(self.cps) != n + 1:
            raise ValueError(
                f"rollout: frames {self.frames.shape}, states {self.states.shape}, cps "
                f"{self.cps.shape} must all have len(rewards) + 1 = {n + 1} rows"
            )

    @property
    def t_start(self) -> int:
        """First frame."""
        return int(self.frames[0])

    @property
    def t_end(self) -> int:
        """Last frame."""
        return int(self.frames[-1])

    @property
    def steps(self) -> int:
        """n = |t_end - t_start| when the env advances one frame per step."""
        return len(self.rewards)


def remaining_lengths(frames: np.ndarray, t_end: int) -> np.ndarray:
    """L_new^self = |t_end - t| for every frame (Alg. 2 line 26); counts frames in the direction of
    travel, so a backward rollout from 50 ending at 20 gives L(40) = 20."""
    return np.abs(int(t_end) - np.asarray(frames, dtype=np.int64))


def travelled_lengths(frames: np.ndarray, t_start: int) -> np.ndarray:
    """L_new^cross = |t - t_start| for every frame (Alg. 2 line 33)."""
    return np.abs(np.asarray(frames, dtype=np.int64) - int(t_start))


def discounted_returns(rewards: np.ndarray, gamma: float) -> np.ndarray:
    """(n+1,) R_k = sum_j gamma^j r_{k+j} over the steps after frame k (Alg. 2 line 27).

    The paper's sum runs k = 0..L_new with L_new = |t_end - t|; a rollout has exactly L_new step
    rewards after frame t, so we sum those L_new (the last frame's return is 0).
    """
    r = np.asarray(rewards, dtype=np.float64)
    out = np.zeros(len(r) + 1)
    acc = 0.0
    for k in range(len(r) - 1, -1, -1):
        acc = r[k] + gamma * acc
        out[k] = acc
    return out
