"""Hinge decomposition (intrinsic XYZ) <-> axis-angle, including the gimbal singularity."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from repho.data.rotations import axis_angle_to_matrix
from repho.sim.hinges import (
    axis_angle_from_hinge_angles,
    continuous_hinge_angles,
    hinge_angles_from_axis_angle,
    hinge_matrix,
    nearest_hinge_angles,
    principal_hinge_angles,
    smallest_hinge_angles,
)

SHARED = Path(__file__).resolve().parents[2] / "shared" / "data"


def test_hinge_matrix_hand_computed():
    # Rx(pi/2) @ Ry(0) @ Rz(0) maps y -> z, z -> -y.
    np.testing.assert_allclose(hinge_matrix(np.array([np.pi / 2, 0, 0])), [[1, 0, 0], [0, 0, -1], [0, 1, 0]], atol=1e-15)
    # Rz(pi/2): x -> y.
    np.testing.assert_allclose(hinge_matrix(np.array([0, 0, np.pi / 2])), [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-15)
    # The intrinsic order: Rx(a) Ry(b) Rz(c) equals scipy's intrinsic "XYZ".
    q = np.array([0.3, -0.7, 1.1])
    np.testing.assert_allclose(hinge_matrix(q), Rotation.from_euler("XYZ", q).as_matrix(), atol=1e-14)


def test_principal_round_trip_random():
    rng = np.random.default_rng(0)
    mats = Rotation.random(500, random_state=rng).as_matrix()
    q = principal_hinge_angles(mats)
    assert np.all(np.abs(q[:, 1]) <= np.pi / 2 + 1e-12)
    np.testing.assert_allclose(hinge_matrix(q), mats, atol=1e-12)


def test_axis_angle_round_trip():
    rng = np.random.default_rng(1)
    aa = Rotation.random(200, random_state=rng).as_rotvec()
    q = hinge_angles_from_axis_angle(aa[:, None])[:, 0]
    np.testing.assert_allclose(axis_angle_to_matrix(axis_angle_from_hinge_angles(q)), axis_angle_to_matrix(aa), atol=1e-12)


def test_both_branches_give_the_same_rotation_and_nearest_picks_the_close_one():
    q = np.array([0.4, 1.2, -0.5])
    alt = np.array([0.4 + np.pi, np.pi - 1.2, -0.5 + np.pi])
    np.testing.assert_allclose(hinge_matrix(alt), hinge_matrix(q), atol=1e-14)
    got = nearest_hinge_angles(hinge_matrix(q), alt + 0.01)
    np.testing.assert_allclose(got, alt, atol=1e-12)
    np.testing.assert_allclose(smallest_hinge_angles(hinge_matrix(alt)), q, atol=1e-12)


def test_exact_singularity_keeps_previous_x():
    prev = np.array([0.3, np.pi / 2 - 0.01, 0.2])
    mat = hinge_matrix(np.array([0.25, np.pi / 2, 0.35]))  # only a + c = 0.6 is defined
    got = nearest_hinge_angles(mat, prev)
    assert got[0] == pytest.approx(0.3)
    assert got[1] == pytest.approx(np.pi / 2)
    assert got[0] + got[2] == pytest.approx(0.6)
    np.testing.assert_allclose(hinge_matrix(got), mat, atol=1e-12)


@pytest.mark.parametrize("exact", [True, False])
def test_path_through_the_singularity_has_no_jumps(exact):
    # q_y sweeps through +90 deg (exactly at one sample when exact), q_x and q_z move smoothly.
    t = np.linspace(0.0, 1.0, 201) if exact else np.linspace(0.0, 1.0, 200)
    true = np.stack([0.5 * np.sin(3 * t), 1.0 + 1.2 * t, -0.4 + 0.8 * t], axis=-1)
    if exact:
        true[:, 1] = np.pi / 2 + 0.6 * (t - 0.5)
    mats = hinge_matrix(true)
    principal = principal_hinge_angles(mats)
    assert np.abs(np.diff(principal, axis=0)).max() > 3.0  # per-frame decomposition flips by pi
    q = continuous_hinge_angles(mats, first=true[0])
    np.testing.assert_allclose(hinge_matrix(q), mats, atol=1e-10)
    step = np.abs(np.diff(q, axis=0)).max()
    true_step = np.abs(np.diff(true, axis=0)).max()
    assert step < 3 * true_step
    np.testing.assert_allclose(q, true, atol=0.05)


def test_wraps_past_pi_continuously():
    t = np.linspace(0, 1, 50)
    true = np.stack([2.5 + 1.5 * t, 0.2 * t, -2.8 - t], axis=-1)  # x and z leave (-pi, pi]
    q = continuous_hinge_angles(hinge_matrix(true), first=true[0])
    np.testing.assert_allclose(q, true, atol=1e-10)


@pytest.mark.shared_data
def test_omomo_retarget_wrists_are_continuous():
    clip = SHARED / "interact" / "OMOMO_retarget" / "sub8_largebox_000.pt"
    if not SHARED.exists() or not clip.exists():
        pytest.skip(f"shared data not available ({clip.name})")
    import torch

    x = torch.load(clip).detach().numpy().astype(np.float64)[1:]  # frame 0 of retarget clips is zeros
    aa = x[:, 9:162].reshape(-1, 51, 3)
    mats = axis_angle_to_matrix(aa)
    principal = principal_hinge_angles(mats)
    q = continuous_hinge_angles(mats)
    np.testing.assert_allclose(hinge_matrix(q), mats, atol=1e-12)
    wrists = [16, 35]  # L_Wrist, R_Wrist in the file's omomo.xml body order (bodies 1..51)
    assert np.abs(np.diff(principal[:, wrists], axis=0)).max() > 6.0  # per-frame: 2 pi wrap jumps
    # The wrists pass within ~10 deg of q_y = +-90 deg, where x and z must swing fast: bounded, no flip.
    assert np.abs(np.diff(q[:, wrists], axis=0)).max() < 1.6
    others = [j for j in range(51) if j not in wrists]
    assert np.abs(np.diff(q[:, others], axis=0)).max() < 0.5
