"""Start-frame choice of RePHO (Alg. 2 lines 10-20), batched over the environments to reset.

- Traverse RSI (lines 13-15): start frames drawn uniformly *without replacement*: a shuffled queue
  of all start frames is consumed; when it runs out it is refilled with a fresh permutation. The
  start state is the kinematic input K[t].
- Adaptive sampling (lines 17-19): P(t) ∝ sum_s L[t, s] and P(s | t) ∝ L[t, s], i.e. the pair
  (t, s) is drawn with probability L[t, s] / sum L. All three slots are candidates (line 18:
  s in {1, 2, 3}), slot 3 included: it holds the states the opponent direction reached, and
  sampling them is how dual propagation takes effect. The start state is B_self^d[t][s].Kin.
- The switch (lines 10-12): once epoch > Traverse_RSI_Epochs and more than 3 slots hold
  L > L_valid,1, the direction is in adaptive mode for good.

A direction's last frame (T-1 forward, 0 backward) is never a start: a rollout from there has no
frame to track. Its sampling weight is set to 0 (under the ``as_printed`` reading of Alg. 3 line
49 a large L can land there).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from repho.recovery.buffers import FORWARD, DirectionBuffers
from repho.recovery.config import RecoveryConfig


def start_frames(num_frames: int, direction: int) -> np.ndarray:
    """Frames a rollout of ``direction`` may start at: 0..T-2 forward, 1..T-1 backward."""
    return np.arange(num_frames - 1) if direction == FORWARD else np.arange(1, num_frames)


def should_switch(length: np.ndarray, epoch: int, cfg: RecoveryConfig) -> bool:
    """Alg. 2 line 10: epoch > Traverse_RSI_Epochs and #{(t, s): L > L_valid,1} > 3.

    ``length`` (T, 3). ``cfg.adaptive_sampling`` False never switches (ablation).
    """
    if not cfg.adaptive_sampling:
        return False
    return epoch > cfg.traverse_rsi_epochs and int((length > cfg.l_valid_1).sum()) > cfg.min_valid_slots


def adaptive_probabilities(length: np.ndarray, direction: int) -> np.ndarray:
    """(T, 3) P(t, s) = L[t, s] / sum L, with the direction's last frame at 0 (Alg. 2 l. 17-18)."""
    w = np.asarray(length, dtype=np.float64).copy()
    w[-1 if direction == FORWARD else 0] = 0.0
    total = w.sum()
    if total <= 0:
        raise ValueError("adaptive sampling needs some slot with L > 0")
    return w / total


def adaptive_sample(length: np.ndarray, direction: int, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """``n`` draws of (t_start, s_start) from :func:`adaptive_probabilities`; (n,), (n,) int64."""
    p = adaptive_probabilities(length, direction)
    flat = rng.choice(p.size, size=n, replace=True, p=p.ravel())
    return flat // p.shape[1], flat % p.shape[1]


def traverse_rsi(queue: np.ndarray, candidates: np.ndarray, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """``n`` frames drawn without replacement from ``queue``; refilled with a permutation of
    ``candidates`` whenever it runs out (Alg. 2 line 14). Returns (frames (n,), new queue)."""
    out = []
    queue = np.asarray(queue, dtype=np.int64)
    while len(out) < n:
        if len(queue) == 0:
            queue = rng.permutation(candidates).astype(np.int64)
        take = min(n - len(out), len(queue))
        out.extend(queue[:take].tolist())
        queue = queue[take:]
    return np.asarray(out, dtype=np.int64), queue


@dataclass(eq=False)
class DirectionSampler:
    """The sampling state of one direction: its mode and the traverse-RSI queue."""

    direction: int
    """+1 forward, -1 backward."""
    adaptive: bool
    """AdaptiveMode^d (Alg. 2 line 6)."""
    queue: np.ndarray
    """Frames left in the current traverse-RSI permutation."""


@dataclass(frozen=True, eq=False)
class Starts:
    """Start frames and states for the environments being reset."""

    frames: np.ndarray
    """(n,) int64 t_start."""
    slots: np.ndarray
    """(n,) int64 slot the state came from, -1 for the kinematic input (traverse RSI)."""
    states: np.ndarray
    """(n, D) float64 Kin_init."""
    cps: np.ndarray
    """(n, H) int32 contact points stored with the state (-1 = none)."""


def new_sampler(direction: int) -> DirectionSampler:
    """Alg. 2 line 6: not adaptive, empty queue (filled at the first draw)."""
    return DirectionSampler(direction=direction, adaptive=False, queue=np.zeros(0, dtype=np.int64))


def maybe_switch(sampler: DirectionSampler, bufs: DirectionBuffers, epoch: int, cfg: RecoveryConfig) -> bool:
    """Alg. 2 lines 10-12, in place; returns True when the switch happened now."""
    if not sampler.adaptive and should_switch(bufs.self_.length, epoch, cfg):
        sampler.adaptive = True
        return True
    return False


def sample_starts(
    sampler: DirectionSampler, bufs: DirectionBuffers, kin_states: np.ndarray, n: int, rng: np.random.Generator
) -> Starts:
    """Alg. 2 lines 13-20 for ``n`` environments (updates the sampler's queue)."""
    if not sampler.adaptive:
        frames, sampler.queue = traverse_rsi(sampler.queue, start_frames(bufs.num_frames, sampler.direction), n, rng)
        slots = np.full(n, -1, dtype=np.int64)
        states = np.asarray(kin_states, dtype=np.float64)[frames]
        cps = np.full((n, bufs.self_.cp.shape[2]), -1, dtype=np.int32)
    else:
        frames, slots = adaptive_sample(bufs.self_.length, sampler.direction, n, rng)
        states = bufs.self_.state[frames, slots].copy()
        cps = bufs.self_.cp[frames, slots].copy()
    return Starts(frames=frames, slots=slots, states=states, cps=cps)
