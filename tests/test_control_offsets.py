"""PD-target offsets: interpolation over the horizon, per-group sigmas, warm start."""

from __future__ import annotations

import numpy as np

from repho.control.config import OffsetSigmas
from repho.control.offsets import hinge_sigmas, interpolation_matrix, offsets_over_horizon, sample_knots, shifted_mean


def test_interpolation_rows_sum_to_one_and_hit_the_knots():
    w = interpolation_matrix(3, 9)
    assert w.shape == (9, 3)
    np.testing.assert_allclose(w.sum(axis=1), 1.0)
    np.testing.assert_allclose(w[0], [1, 0, 0])
    np.testing.assert_allclose(w[4], [0, 1, 0])
    np.testing.assert_allclose(w[8], [0, 0, 1])
    np.testing.assert_allclose(interpolation_matrix(1, 5), np.ones((5, 1)))
    np.testing.assert_allclose(interpolation_matrix(2, 1), [[1, 0]])


def test_offsets_are_linear_between_knots():
    knots = np.zeros((1, 2, 153))
    knots[0, 1] = 0.8
    per_step = offsets_over_horizon(knots, interpolation_matrix(2, 5))
    np.testing.assert_allclose(per_step[0, :, 7], [0.0, 0.2, 0.4, 0.6, 0.8])


def test_hinge_sigmas_follow_the_joint_groups():
    s = hinge_sigmas(OffsetSigmas(legs=0.3, fingers=0.0, arms=0.1))
    assert s.shape == (153,)
    np.testing.assert_allclose(s[0:3], 0.3)        # L_Hip (joint 1)
    np.testing.assert_allclose(s[63:], 0.0)        # joints 22..51: fingers
    np.testing.assert_allclose(s[3 * 15 : 3 * 16], 0.1)  # L_Shoulder (joint 16)


def test_zero_sigma_keeps_the_mean():
    rng = np.random.default_rng(0)
    mean = np.full((4, 2, 153), 0.5)
    sigma = hinge_sigmas(OffsetSigmas())
    k = sample_knots(rng, mean, sigma)
    np.testing.assert_array_equal(k[..., 63:], 0.5)
    assert np.abs(k[..., :63] - 0.5).max() > 0


def test_warm_start_continues_a_linear_plan():
    w = interpolation_matrix(2, 9)
    knots = np.zeros((1, 2, 153))
    knots[0, 1] = 0.8  # 0.1 per step
    nxt = shifted_mean(knots, w, 3, w)
    # the next plan starts where the old one was 3 steps later and holds its last value beyond
    np.testing.assert_allclose(nxt[0, :, 0], [0.3, 0.8])
