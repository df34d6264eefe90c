"""The buffer update rules of RePHO as numpy functions (Alg. 2 lines 23-39, Alg. 3 lines 41-73).

The decision rules (:func:`worst_slot`, :func:`self_replace_mask`, ...) are pure; the ``*_update``
functions apply them to :class:`~repho.recovery.buffers.DirectionBuffers` in place and return how
many slots they wrote.

Choices the paper leaves open (also in docs/recovery.md):

- Ties in "argmin_s L" (Alg. 2 line 28): the worst slot is the one with the smallest L, then the
  smallest R, then the lowest index; ties in "argmax" take the lowest index (numpy's argmax).
- Slot 3 is "reserved for inter-direction states" (Alg. 3 line 47), so with dual propagation the
  intra-direction update only considers slots 1-2; only the inter-direction cross update writes slot
  3. With ``forward_only`` nothing could ever write slot 3, so all 3 slots are open to it.
- Alg. 3 line 49: see :func:`inter_cross_update`.
- ``kinematic_update=False`` (ablation): every write stores K[t] instead of the simulated state.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from repho.recovery.buffers import INTER_SLOT, SLOTS, DirectionBuffers
from repho.recovery.config import RecoveryConfig
from repho.recovery.rollout import Rollout, discounted_returns, remaining_lengths, travelled_lengths


def worst_slot(length: np.ndarray, ret: np.ndarray) -> np.ndarray:
    """(N,) index of the worst slot per row: smallest L, ties by smallest R, then lowest index.

    ``length``, ``ret`` (N, S).
    """
    order = np.lexsort((np.broadcast_to(np.arange(length.shape[1]), length.shape), ret, length), axis=1)
    return order[:, 0]


def self_replace_mask(l_new: np.ndarray, r_new: np.ndarray, l_min: np.ndarray, r_min: np.ndarray, m: int) -> np.ndarray:
    """Alg. 2 line 30: (L_new > L_min + m) or (L_min < L_new <= L_min + m and R_new > R_min)."""
    l_new, l_min = np.asarray(l_new), np.asarray(l_min)
    longer = l_new > l_min + m
    close = (l_new > l_min) & (l_new <= l_min + m) & (np.asarray(r_new) > np.asarray(r_min))
    return longer | close


def update_positions(rollout: Rollout, adaptive: bool, l_valid_2: int) -> np.ndarray:
    """Positions k of the rollout's frames in U (Alg. 2 line 23).

    U = every frame of tau when in adaptive mode and |t_end - t_start| > L_valid,2, else {t_start}.
    The last frame (L = 0) is included for completeness; no rule can store it.
    """
    if adaptive and abs(rollout.t_end - rollout.t_start) > l_valid_2:
        return np.arange(len(rollout.frames))
    return np.array([0])


def intra_slots(cfg: RecoveryConfig) -> int:
    """Number of leading self-buffer slots the intra-direction update may write (see module doc)."""
    return SLOTS if cfg.forward_only else INTER_SLOT


@dataclass(frozen=True)
class IntraStats:
    """Counts of one intra-direction update."""

    frames: int
    """|U|."""
    self_writes: int
    """Self-buffer slots replaced (Alg. 2 line 31)."""
    cross_writes: int
    """Cross-buffer slots replaced (Alg. 2 line 37)."""


def intra_update(
    bufs: DirectionBuffers,
    rollout: Rollout,
    cfg: RecoveryConfig,
    adaptive: bool,
    epoch: int,
    kin_states: np.ndarray,
) -> IntraStats:
    """Alg. 2 lines 23-39 for one finished rollout of ``bufs.direction``, in place.

    ``kin_states`` (T, D) is the kinematic input K, stored instead of simulated states when
    ``cfg.kinematic_update`` is off. Frames of one rollout are distinct, so the frames of U are
    updated together; rollouts must be applied one after another.
    """
    if rollout.direction != bufs.direction:
        raise ValueError(f"rollout of direction {rollout.direction} applied to buffers of {bufs.direction}")
    ks = update_positions(rollout, adaptive, cfg.l_valid_2)
    t = rollout.frames[ks].astype(np.int64)
    states = rollout.states[ks] if cfg.kinematic_update else kin_states[t]
    cps = rollout.cps[ks]
    l_self = remaining_lengths(t, rollout.t_end)
    r_new = discounted_returns(rollout.rewards, cfg.gamma)[ks]
    d = np.int8(bufs.direction)

    sb = bufs.self_
    open_slots = intra_slots(cfg)
    s_min = worst_slot(sb.length[t, :open_slots], sb.ret[t, :open_slots])
    write = self_replace_mask(l_self, r_new, sb.length[t, s_min], sb.ret[t, s_min], cfg.m)
    tw, sw = t[write], s_min[write]
    sb.state[tw, sw] = states[write]
    sb.cp[tw, sw] = cps[write]
    sb.length[tw, sw] = l_self[write]
    sb.ret[tw, sw] = r_new[write]
    sb.writer[tw, sw] = d
    sb.epoch[tw, sw] = epoch

    cb = bufs.cross
    l_cross = travelled_lengths(t, rollout.t_start)
    c_min = np.argmin(cb.length[t], axis=1)
    cwrite = l_cross > cb.length[t, c_min]
    tw, sw = t[cwrite], c_min[cwrite]
    cb.state[tw, sw] = states[cwrite]
    cb.cp[tw, sw] = cps[cwrite]
    cb.length[tw, sw] = l_cross[cwrite]
    cb.writer[tw, sw] = d
    cb.epoch[tw, sw] = epoch
    return IntraStats(frames=len(t), self_writes=int(write.sum()), cross_writes=int(cwrite.sum()))


def inter_cross_update(
    fwd: DirectionBuffers,
    bwd: DirectionBuffers,
    cfg: RecoveryConfig,
    epoch: int,
    kin_states: dict[int, np.ndarray],
    time_reversed: Callable[[np.ndarray], np.ndarray],
) -> dict[int, int]:
    """Alg. 3 lines 41-53 (run when epoch mod cross_period == 0), in place.

    For each frame t and direction d (forward first, as in the loop of line 43): take d's longest
    cross state {Kin_d, CP_d, L_d} and the opponent's slot 3 {L_dbar, R_dbar}; if L_d > L_dbar + m,
    write {Kin_d, CP_d, L_d, R_dbar} into slot 3 of

    - the opponent's self buffer (``cross_update_target="opponent"``, default). Why: the condition
      compares with the opponent's slot 3 and the written R is the opponent's, so the line only
      makes sense as an update of B_self^dbar; and L_d (frames d travelled to reach t) is a length
      for the opponent, whose rollouts from t go back over the frames d came through. This is how a
      state that one direction reached seeds the other direction: dual propagation.
    - d's own self buffer (``"as_printed"``), the line exactly as printed, kept for comparison.

    A state written into the opponent's buffer is passed through ``time_reversed`` (velocities
    negated): the opponent tracks the time-reversed motion, so a state d reached moving towards
    t + d continues the opponent's motion only with its velocities reversed. ``kin_states`` maps a
    direction to its K (T, D), stored instead when ``cfg.kinematic_update`` is off.

    Returns the number of slots written, keyed by the direction whose buffer was written.
    """
    by_dir = {fwd.direction: fwd, bwd.direction: bwd}
    if set(by_dir) != {1, -1}:
        raise ValueError("inter_cross_update needs one forward and one backward buffer set")
    written = {1: 0, -1: 0}
    for d in (1, -1):
        src, opp = by_dir[d], by_dir[-d]
        frames = np.arange(src.num_frames)
        s_best = np.argmax(src.cross.length, axis=1)
        l_d = src.cross.length[frames, s_best]
        l_opp = opp.self_.length[:, INTER_SLOT]
        r_opp = opp.self_.ret[:, INTER_SLOT].copy()
        write = l_d > l_opp + cfg.m
        dst = opp if cfg.cross_update_target == "opponent" else src
        tw = frames[write]
        if not cfg.kinematic_update:
            states = kin_states[dst.direction][tw]
        elif dst is opp:
            states = time_reversed(src.cross.state[tw, s_best[write]])
        else:
            states = src.cross.state[tw, s_best[write]]
        dst.self_.state[tw, INTER_SLOT] = states
        dst.self_.cp[tw, INTER_SLOT] = src.cross.cp[tw, s_best[write]]
        dst.self_.length[tw, INTER_SLOT] = l_d[write]
        dst.self_.ret[tw, INTER_SLOT] = r_opp[write]
        dst.self_.writer[tw, INTER_SLOT] = d
        dst.self_.epoch[tw, INTER_SLOT] = epoch
        written[dst.direction] += int(write.sum())
    return written


def best_state(bufs: DirectionBuffers) -> tuple[int, int]:
    """(t_best, s_best) = argmax_{t,s} B_self^d[t][s].L (Alg. 3 line 57); ties: lowest t, then s."""
    flat = int(np.argmax(bufs.self_.length))
    t, s = divmod(flat, SLOTS)
    return t, s


@dataclass(frozen=True)
class TrackStats:
    """Counts of one tracking-target update of one direction."""

    own_writes: int
    """Frames of B_track^d replaced (Alg. 3 line 66)."""
    opponent_writes: int
    """Frames of B_track^dbar replaced (Alg. 3 line 69)."""


def track_l_min(bufs: DirectionBuffers, frames: np.ndarray, own_rollouts_only: bool) -> np.ndarray:
    """(n,) L_min^self (L_min^opp-self) of Alg. 3 line 64 at ``frames``: the smallest L over the
    frame's slots, or with ``own_rollouts_only`` over the slots the direction's own rollouts wrote
    (writer == the buffer's direction; 0 where none did)
    (:attr:`~repho.recovery.config.RecoveryConfig.track_min_own_rollouts`)."""
    length = bufs.self_.length[frames]
    if not own_rollouts_only:
        return length.min(axis=1)
    own = bufs.self_.writer[frames] == bufs.direction
    masked = np.where(own, length, np.iinfo(length.dtype).max)
    return np.where(own.any(axis=1), masked.min(axis=1), 0)


def track_update(
    own: DirectionBuffers,
    opponent: DirectionBuffers | None,
    frames: np.ndarray,
    states: np.ndarray,
    cfg: RecoveryConfig,
    epoch: int,
) -> TrackStats:
    """Alg. 3 lines 61-71 for the inference rollout tau_track of ``own.direction``, in place.

    ``frames`` (n+1,) reference frames from t_best (first) to t_end (last); ``states`` (n+1, D)
    the simulated state at each. ``opponent`` None (forward-only) skips lines 68-70.
    """
    frames = np.asarray(frames, dtype=np.int64)
    t_best, t_end = int(frames[0]), int(frames[-1])
    l_self = remaining_lengths(frames, t_end)
    l_cross = travelled_lengths(frames, t_best)
    d = np.int8(own.direction)
    own_write = l_self > track_l_min(own, frames, cfg.track_min_own_rollouts) + cfg.n1
    own.track.state[frames[own_write]] = states[own_write]
    own.track.writer[frames[own_write]] = d
    own.track.epoch[frames[own_write]] = epoch
    n_opp = 0
    if opponent is not None:
        opp_write = l_cross > track_l_min(opponent, frames, cfg.track_min_own_rollouts) + cfg.n2
        opponent.track.state[frames[opp_write]] = states[opp_write]
        opponent.track.writer[frames[opp_write]] = d
        opponent.track.epoch[frames[opp_write]] = epoch
        n_opp = int(opp_write.sum())
    return TrackStats(own_writes=int(own_write.sum()), opponent_writes=n_opp)
