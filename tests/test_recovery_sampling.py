"""Alg. 2 start-frame choice: traverse RSI, the switch to adaptive mode, P(t, s) ∝ L."""

from __future__ import annotations

import numpy as np

from repho.recovery.buffers import BACKWARD, FORWARD, init_direction
from repho.recovery.config import RecoveryConfig
from repho.recovery.sampling import (
    adaptive_probabilities,
    adaptive_sample,
    maybe_switch,
    new_sampler,
    sample_starts,
    should_switch,
    start_frames,
    traverse_rsi,
)

T = 20


def kin() -> np.ndarray:
    return np.stack([np.arange(T, dtype=float), np.zeros(T)], axis=1)


def test_start_frames_exclude_the_direction_end():
    assert start_frames(5, FORWARD).tolist() == [0, 1, 2, 3]
    assert start_frames(5, BACKWARD).tolist() == [1, 2, 3, 4]


def test_traverse_rsi_is_without_replacement():
    rng = np.random.default_rng(0)
    cand = np.arange(10)
    queue = np.zeros(0, dtype=np.int64)
    drawn = []
    for n in (3, 4, 5, 8):  # 20 draws = two full permutations
        frames, queue = traverse_rsi(queue, cand, n, rng)
        drawn.extend(frames.tolist())
    assert sorted(drawn[:10]) == list(range(10))
    assert sorted(drawn[10:]) == list(range(10))
    assert len(queue) == 0


def test_switch_needs_epoch_and_more_than_3_valid_slots():
    cfg = RecoveryConfig(traverse_rsi_epochs=30, l_valid_1=25)
    length = np.zeros((T, 3), dtype=np.int64)
    length[[1, 2, 3], 0] = 26
    length[4, 1] = 25  # not > L_valid,1
    assert not should_switch(length, 100, cfg)  # 3 valid slots: not > 3
    length[5, 2] = 26
    assert not should_switch(length, 30, cfg)  # epoch must be > Traverse_RSI_Epochs
    assert should_switch(length, 31, cfg)
    assert not should_switch(length, 31, cfg.replace(adaptive_sampling=False))


def test_switch_changes_start_states_from_input_to_buffer():
    cfg = RecoveryConfig(traverse_rsi_epochs=1, l_valid_1=2)
    b = init_direction(kin(), FORWARD)
    sampler = new_sampler(FORWARD)
    rng = np.random.default_rng(1)
    s = sample_starts(sampler, b, kin(), 6, rng)
    assert (s.slots == -1).all()
    assert np.array_equal(s.states, kin()[s.frames])
    b.self_.length[[3, 7], :2] = 10
    b.self_.state[3, 0] = [-3.0, 1.0]
    b.self_.state[3, 1] = [-3.5, 1.0]
    b.self_.state[7, :2] = [-7.0, 1.0]
    assert not maybe_switch(sampler, b, epoch=1, cfg=cfg)
    assert maybe_switch(sampler, b, epoch=2, cfg=cfg)
    assert sampler.adaptive and not maybe_switch(sampler, b, epoch=3, cfg=cfg)  # stays on
    s = sample_starts(sampler, b, kin(), 50, rng)
    assert set(s.frames.tolist()) <= {3, 7}
    assert set(s.slots.tolist()) <= {0, 1}
    assert np.array_equal(s.states, b.self_.state[s.frames, s.slots])


def test_adaptive_probabilities_proportional_to_length():
    length = np.zeros((T, 3), dtype=np.int64)
    length[0] = [10, 0, 0]
    length[5] = [10, 20, 30]
    length[19] = [100, 0, 0]  # last frame: never a forward start
    p = adaptive_probabilities(length, FORWARD)
    assert p[19].sum() == 0
    np.testing.assert_allclose(p[5], [10 / 70, 20 / 70, 30 / 70])
    pb = adaptive_probabilities(length, BACKWARD)
    assert pb[0].sum() == 0 and pb[19, 0] == 100 / 160


def test_adaptive_sampling_frequencies_match_lengths():
    rng = np.random.default_rng(1234)
    length = np.zeros((T, 3), dtype=np.int64)
    length[2] = [30, 10, 0]
    length[9] = [5, 5, 50]
    length[14] = [0, 0, 100]
    n = 40000
    frames, slots = adaptive_sample(length, FORWARD, n, rng)
    p = length / length.sum()
    counts = np.zeros((T, 3))
    np.add.at(counts, (frames, slots), 1)
    # P(t) ∝ sum_s L and P(s | t) ∝ L: every (t, s) frequency within 4 sigma of L / sum L
    sigma = np.sqrt(p * (1 - p) / n)
    assert np.all(np.abs(counts / n - p) <= 4 * sigma + 1e-12)
    assert counts[length == 0].sum() == 0
    ft = counts.sum(axis=1) / n
    assert abs(ft[14] - 100 / 200) < 0.01 and abs(ft[2] - 40 / 200) < 0.01
