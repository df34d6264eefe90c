"""Rotations corrected to stored positions (PhysHOI): exact when consistent, minimal otherwise."""

import numpy as np

from _data_fakes import fake_motion
from repho.data.default_skeleton import DEFAULT_SKELETON_OFFSETS as OFFSETS
from repho.data.kinematics import forward_kinematics
from repho.data.position_fit import align_vectors_batch, fit_rotations_to_positions, kabsch_batch
from repho.data.rotations import axis_angle_to_matrix, rotation_angle_between


def test_align_vectors_hand_computed():
    r = align_vectors_batch(np.array([[1.0, 0, 0], [0, 0, 2.0], [1.0, 0, 0]]), np.array([[0, 3.0, 0], [0, 0, 1.0], [-1.0, 0, 0]]))
    np.testing.assert_allclose(r[0], [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-12)  # +90 deg about z
    np.testing.assert_allclose(r[1], np.eye(3), atol=1e-12)
    np.testing.assert_allclose(r[2] @ [1.0, 0, 0], [-1, 0, 0], atol=1e-12)


def test_kabsch_recovers_rotation():
    rz = np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]])
    src = np.array([[[1.0, 0, 0], [0, 1, 0], [0, 0, 1]]])
    np.testing.assert_allclose(kabsch_batch(src, src @ rz.T)[0], rz, atol=1e-12)


def test_consistent_input_unchanged_and_noisy_input_fixed():
    m = fake_motion(10)
    root, rot = fit_rotations_to_positions(m["joint_rot"], m["body_pos"], OFFSETS)
    np.testing.assert_allclose(root, m["root_pos"], atol=1e-12)
    assert rotation_angle_between(axis_angle_to_matrix(rot), axis_angle_to_matrix(m["joint_rot"])).max() < 1e-6
    noisy = m["joint_rot"] + np.random.default_rng(1).normal(0, 0.05, m["joint_rot"].shape)
    shifted = m["body_pos"].copy()
    shifted[:, 0] += [0.0, 0.05, 0.0]  # a stored pelvis that disagrees with its children
    root, rot = fit_rotations_to_positions(noisy, shifted, OFFSETS)
    np.testing.assert_allclose(root, m["root_pos"], atol=1e-9)
    np.testing.assert_allclose(forward_kinematics(root, rot, OFFSETS)[0][:, 1:], m["body_pos"][:, 1:], atol=1e-9)
    # leaves (no child) keep the given local rotation
    np.testing.assert_allclose(axis_angle_to_matrix(rot[:, 15]), axis_angle_to_matrix(noisy[:, 15]), atol=1e-9)
