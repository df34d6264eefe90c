"""Baseline start sampler: reference state initialisation (RSI) at uniformly random frames."""

from __future__ import annotations

import numpy as np


class UniformStartSampler:
    """Ordinary RSI: each reset env starts at a uniform random frame in its reference state.

    No buffers are updated; this is the baseline the recovery's Alg. 2 sampler replaces.
    """

    def __init__(self, reference_states: np.ndarray, first: int, last: int) -> None:
        """``reference_states (T, S)``: the simulator state of every reference frame; starts are drawn
        uniformly from frames ``first .. last`` inclusive (forward: 0 .. T - 2; backward: 1 .. T - 1,
        so that at least one step remains)."""
        self.reference_states = np.asarray(reference_states, dtype=np.float64)
        num_frames = self.reference_states.shape[0]
        if not 0 <= first <= last < num_frames:
            raise ValueError(f"start frames {first}..{last} not inside 0..{num_frames - 1}")
        self.first, self.last = first, last

    def __call__(self, env_ids: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """Frames ``(n,)`` uniform in first..last and their reference states ``(n, S)``."""
        frames = rng.integers(self.first, self.last + 1, size=len(env_ids))
        return frames, self.reference_states[frames].copy()
