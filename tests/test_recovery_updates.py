"""Alg. 2 intra-direction and Alg. 3 inter-direction / tracking-target update rules on hand-built buffers."""

from __future__ import annotations

import numpy as np
import pytest

from repho.recovery.buffers import BACKWARD, FORWARD, INTER_SLOT, init_direction
from repho.recovery.config import RecoveryConfig
from repho.recovery.rollout import Rollout, discounted_returns, remaining_lengths, travelled_lengths
from repho.recovery.updates import (
    best_state,
    inter_cross_update,
    intra_update,
    self_replace_mask,
    track_l_min,
    track_update,
    update_positions,
    worst_slot,
)

T, D, H = 12, 2, 32


def kin() -> np.ndarray:
    return np.stack([np.arange(T, dtype=float), np.zeros(T)], axis=1)


def rollout(frames, direction=FORWARD, reward=1.0, marker=100.0) -> Rollout:
    frames = np.asarray(frames)
    states = np.stack([frames + marker, np.ones(len(frames))], axis=1).astype(float)
    cps = np.full((len(frames), H), -1, dtype=np.int32)
    cps[:, 0] = frames
    return Rollout(direction, frames, states, cps, np.full(len(frames) - 1, reward))


def test_worst_slot_ties_by_return_then_index():
    length = np.array([[5, 3, 3], [3, 3, 3], [0, 0, 0]])
    ret = np.array([[0.0, 2.0, 1.0], [1.0, 1.0, 1.0], [0.0, -1.0, 0.0]])
    assert worst_slot(length, ret).tolist() == [2, 0, 1]


@pytest.mark.parametrize(
    "l_new, r_new, expected",
    [
        (16, -5.0, True),  # L_new > L_min + m: R does not matter
        (15, 2.1, True),  # boundary L_new = L_min + m: needs R_new > R_min
        (15, 2.0, False),  # boundary, equal return
        (6, 2.5, True),  # just longer, better return
        (6, 2.0, False),  # just longer, equal return
        (5, 99.0, False),  # equal length never replaces (L_min < L_new is strict)
        (4, 99.0, False),
    ],
)
def test_self_replace_rule_boundaries(l_new, r_new, expected):
    assert bool(self_replace_mask(np.array([l_new]), np.array([r_new]), np.array([5]), np.array([2.0]), m=10)[0]) is expected


def test_lengths_and_returns_hand_computed():
    assert remaining_lengths(np.array([2, 3, 8]), 8).tolist() == [6, 5, 0]
    assert remaining_lengths(np.array([8, 7, 5]), 5).tolist() == [3, 2, 0]  # backward: frames going down
    assert travelled_lengths(np.array([8, 7, 5]), 8).tolist() == [0, 1, 3]
    np.testing.assert_allclose(discounted_returns(np.array([1.0, 2.0, 4.0]), 0.5), [1 + 1 + 1, 2 + 2, 4, 0])


def test_update_set_start_only_unless_adaptive_and_long():
    ro = rollout(np.arange(0, 11))  # 10 frames travelled
    assert update_positions(ro, adaptive=False, l_valid_2=5).tolist() == [0]
    assert update_positions(ro, adaptive=True, l_valid_2=10).tolist() == [0]  # needs > L_valid,2
    assert update_positions(ro, adaptive=True, l_valid_2=9).tolist() == list(range(11))


def test_traverse_mode_writes_start_frame_only():
    cfg = RecoveryConfig(gamma=0.5, m=10)
    b = init_direction(kin(), FORWARD)
    stats = intra_update(b, rollout(np.arange(2, 9)), cfg, adaptive=False, epoch=3, kin_states=kin())
    assert (stats.frames, stats.self_writes, stats.cross_writes) == (1, 1, 0)
    # L = 6 <= 0 + m, but 0 < 6 and R = 1 + .5 + ... + .5^5 > 0: slot 0 (the first worst) replaced
    assert b.self_.length[2].tolist() == [6, 0, 0]
    assert b.self_.ret[2, 0] == pytest.approx(1.96875)
    assert b.self_.state[2, 0].tolist() == [102.0, 1.0]
    assert b.self_.cp[2, 0, 0] == 2
    assert (b.self_.writer[2, 0], b.self_.epoch[2, 0]) == (FORWARD, 3)
    assert b.self_.length.sum() == 6  # nothing else written
    assert b.cross.length.sum() == 0  # L_cross(t_start) = 0 is not > 0


def test_adaptive_long_rollout_updates_every_frame_and_cross():
    cfg = RecoveryConfig(gamma=1.0, m=2, l_valid_2=4)
    b = init_direction(kin(), FORWARD)
    intra_update(b, rollout(np.arange(1, 11)), cfg, adaptive=True, epoch=1, kin_states=kin())
    # L(t) = 10 - t > 0 + m for t < 8; for t = 8: L = 2 = L_min + m and R = 2 > 0 -> written;
    # t = 9: L = 1, R = 1 > 0 -> written; t = 10: L = 0 not > 0
    assert b.self_.length[:, 0].tolist() == [0, 9, 8, 7, 6, 5, 4, 3, 2, 1, 0, 0]
    assert b.cross.length[:, 0].tolist() == [0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 0]
    assert b.cross.state[10, 0, 0] == 110.0


def test_intra_update_never_writes_reserved_slot_3():
    cfg = RecoveryConfig(m=10)
    b = init_direction(kin(), FORWARD)
    b.self_.length[0, :2] = 100
    intra_update(b, rollout(np.arange(0, 11)), cfg.replace(l_valid_1=1), adaptive=False, epoch=1, kin_states=kin())
    assert b.self_.length[0].tolist() == [100, 100, 0]  # 10 is not better than 100; slot 3 untouched
    b.self_.length[0, :2] = 3
    intra_update(b, rollout(np.arange(0, 11)), cfg, adaptive=False, epoch=1, kin_states=kin())
    assert b.self_.length[0].tolist() == [10, 3, 0]
    fo = init_direction(kin(), FORWARD)
    fo.self_.length[0, :2] = 5
    intra_update(fo, rollout(np.arange(0, 11)), cfg.replace(forward_only=True), adaptive=False, epoch=1, kin_states=kin())
    assert fo.self_.length[0].tolist() == [5, 5, 10]  # no opponent: all 3 slots open


def test_backward_rollout_lengths_count_frames_going_down():
    cfg = RecoveryConfig(gamma=1.0, m=0, l_valid_2=2)
    b = init_direction(kin(), BACKWARD)
    intra_update(b, rollout(np.arange(9, 3, -1), direction=BACKWARD), cfg, adaptive=True, epoch=2, kin_states=kin())
    assert b.self_.length[:, 0].tolist() == [0, 0, 0, 0, 0, 1, 2, 3, 4, 5, 0, 0]
    assert b.self_.ret[9, 0] == 5.0
    assert b.cross.length[:, 0].tolist() == [0, 0, 0, 0, 5, 4, 3, 2, 1, 0, 0, 0]
    with pytest.raises(ValueError):
        intra_update(b, rollout(np.arange(2, 5)), cfg, adaptive=True, epoch=2, kin_states=kin())


def test_no_kinematic_update_stores_input_states():
    cfg = RecoveryConfig(kinematic_update=False)
    b = init_direction(kin(), FORWARD)
    intra_update(b, rollout(np.arange(2, 9)), cfg, adaptive=False, epoch=1, kin_states=kin())
    assert b.self_.length[2, 0] == 6
    assert b.self_.state[2, 0].tolist() == kin()[2].tolist()


def test_cross_update_replaces_shortest_when_strictly_longer():
    cfg = RecoveryConfig(gamma=1.0, m=0, l_valid_2=1)
    b = init_direction(kin(), FORWARD)
    b.cross.length[5] = [4, 2, 3]
    intra_update(b, rollout(np.arange(3, 8)), cfg, adaptive=True, epoch=1, kin_states=kin())
    assert b.cross.length[5].tolist() == [4, 2, 3]  # L_cross = 2 is not > 2
    intra_update(b, rollout(np.arange(2, 8)), cfg, adaptive=True, epoch=1, kin_states=kin())
    assert b.cross.length[5].tolist() == [4, 3, 3]


def setup_cross():
    f, bw = init_direction(kin(), FORWARD), init_direction(kin(), BACKWARD)
    f.cross.length[4] = [20, 5, 0]
    f.cross.state[4, 0] = [44.0, 4.0]
    f.cross.cp[4, 0, 3] = 7
    bw.self_.length[4, INTER_SLOT] = 5
    bw.self_.ret[4, INTER_SLOT] = 0.7
    bw.cross.length[6] = [0, 15, 0]  # 15 = 0 + m + 5 -> written into forward slot 3
    return f, bw


def reverse(states: np.ndarray) -> np.ndarray:
    out = states.copy()
    out[:, 1] *= -1.0  # column 1 plays the velocity
    return out


def test_inter_cross_update_seeds_opponent_slot_3():
    cfg = RecoveryConfig(m=10)
    f, bw = setup_cross()
    written = inter_cross_update(f, bw, cfg, epoch=10, kin_states={1: kin(), -1: kin()}, time_reversed=reverse)
    assert written == {FORWARD: 1, BACKWARD: 1}
    assert bw.self_.length[4].tolist() == [0, 0, 20]
    assert bw.self_.ret[4, INTER_SLOT] == 0.7  # keeps the opponent's R
    assert bw.self_.state[4, INTER_SLOT].tolist() == [44.0, -4.0]  # velocities time-reversed
    assert bw.self_.cp[4, INTER_SLOT, 3] == 7
    assert (bw.self_.writer[4, INTER_SLOT], bw.self_.epoch[4, INTER_SLOT]) == (FORWARD, 10)
    assert f.self_.length[6].tolist() == [0, 0, 15]
    assert f.self_.writer[6, INTER_SLOT] == BACKWARD
    assert f.self_.length.sum() == 15 and bw.self_.length.sum() == 20  # nothing else written


def test_inter_cross_update_boundary_needs_more_than_m():
    cfg = RecoveryConfig(m=10)
    f, bw = setup_cross()
    f.cross.length[4] = [15, 0, 0]  # 15 = 5 + m: not written
    inter_cross_update(f, bw, cfg, epoch=10, kin_states={1: kin(), -1: kin()}, time_reversed=reverse)
    assert bw.self_.length[4, INTER_SLOT] == 5


def test_inter_cross_update_as_printed_writes_own_slot_3():
    cfg = RecoveryConfig(m=10, cross_update_target="as_printed")
    f, bw = setup_cross()
    inter_cross_update(f, bw, cfg, epoch=10, kin_states={1: kin(), -1: kin()}, time_reversed=reverse)
    assert f.self_.length[4].tolist() == [0, 0, 20]
    assert f.self_.ret[4, INTER_SLOT] == 0.7  # R_dbar, the opponent's
    assert f.self_.state[4, INTER_SLOT].tolist() == [44.0, 4.0]  # own state: not reversed
    assert bw.self_.length[4, INTER_SLOT] == 5


def test_best_state_argmax_lowest_on_ties():
    b = init_direction(kin(), FORWARD)
    b.self_.length[3, 1] = 9
    b.self_.length[7, 0] = 9
    assert best_state(b) == (3, 1)


def test_track_update_n1_n2_thresholds():
    cfg = RecoveryConfig(n1=3, n2=6)
    own, opp = init_direction(kin(), FORWARD), init_direction(kin(), BACKWARD)
    frames = np.arange(0, 11)  # inference rollout from t_best = 0 to t_end = 10
    states = np.stack([frames + 50.0, np.zeros(11)], axis=1)
    own.self_.length[:, :] = 2
    own.self_.length[1, 1] = 0  # min over slots is used: frame 1 has L_min 0
    stats = track_update(own, opp, frames, states, cfg, epoch=100)
    # own: 10 - t > L_min + 3 -> t < 5 (L_min = 2); frame 1 also (9 > 3)
    assert own.track.writer.tolist() == [1] * 5 + [0] * 7
    assert own.track.state[:5, 0].tolist() == [50.0, 51.0, 52.0, 53.0, 54.0]
    assert own.track.state[5, 0] == 5.0  # still K[5]
    # opponent: t - 0 > 0 + 6 -> t in 7..10
    assert opp.track.writer.tolist() == [0] * 7 + [1] * 4 + [0]
    assert opp.track.epoch[8] == 100
    assert (stats.own_writes, stats.opponent_writes) == (5, 4)
    stats = track_update(own, None, frames, states, cfg, epoch=200)
    assert stats.opponent_writes == 0


def test_track_l_min_over_the_own_rollouts_slots():
    bufs = init_direction(kin(), BACKWARD)
    sb = bufs.self_
    sb.length[2] = [7, 0, 9]
    sb.writer[2] = [-1, 0, 1]  # slot 1 a backward rollout, slot 2 empty, slot 3 seeded by the forward
    sb.length[3] = [0, 0, 8]
    sb.writer[3] = [0, 0, 1]  # only the forward's seed
    sb.length[4] = [5, 3, 0]
    sb.writer[4] = [-1, -1, 0]
    frames = np.array([2, 3, 4, 5])
    assert track_l_min(bufs, frames, own_rollouts_only=False).tolist() == [0, 0, 0, 0]
    assert track_l_min(bufs, frames, own_rollouts_only=True).tolist() == [7, 0, 3, 0]


def test_track_update_over_the_own_rollouts_leaves_what_a_stored_search_tracked():
    """A forward search stored 0-10 in one slot (the others empty); the backward tau_track
    travelled to each frame from 11: over all slots (L_min 0) it replaces the forward targets
    wherever it travelled more than n2, over the own rollouts' slots only where it travelled n2
    more than the forward search has left from there."""
    frames = np.arange(11, -1, -1)  # backward from t_best = 11 to 0
    states = np.stack([frames + 50.0, np.zeros(12)], axis=1)
    for own_only, written in ((False, list(range(0, 6))), (True, [])):
        cfg = RecoveryConfig(n1=3, n2=5, track_min_own_rollouts=own_only)
        bwd, fwd = init_direction(kin(), BACKWARD), init_direction(kin(), FORWARD)
        fwd.self_.length[:11, 0] = 10 - np.arange(11)
        fwd.self_.writer[:11, 0] = FORWARD
        track_update(bwd, fwd, frames, states, cfg, epoch=1)
        assert np.flatnonzero(fwd.track.writer == BACKWARD).tolist() == written
    # where the forward search did not go (frames 6-11 here) the backward states still replace
    cfg = RecoveryConfig(n1=3, n2=5, track_min_own_rollouts=True)
    bwd, fwd = init_direction(kin(), BACKWARD), init_direction(kin(), FORWARD)
    fwd.self_.length[:3, 0] = 2 - np.arange(3)
    fwd.self_.writer[:3, 0] = FORWARD
    track_update(bwd, fwd, frames, states, cfg, epoch=1)
    # travelled 11 - t > L_min + 5: t <= 2 has L_min 2 - t (11 - t > 7 - t), t in 3..5 has L_min 0
    assert np.flatnonzero(fwd.track.writer == BACKWARD).tolist() == [0, 1, 2, 3, 4, 5]
