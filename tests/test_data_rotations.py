"""Rotation conversions and forward kinematics of the SMPL-H skeleton."""

import numpy as np

from repho.data import rotations as R
from repho.data.kinematics import forward_kinematics
from repho.data.skeleton import JOINT_NAMES, NUM_JOINTS, PARENTS, depth_first_order, index_by_name


def test_round_trips():
    rng = np.random.default_rng(0)
    aa = rng.normal(size=(7, 4, 3))
    mat = R.axis_angle_to_matrix(aa)
    assert mat.shape == (7, 4, 3, 3)
    assert np.allclose(R.axis_angle_to_matrix(R.matrix_to_axis_angle(mat)), mat, atol=1e-10)
    q = R.matrix_to_quat(mat)
    assert np.all(q[..., 0] >= 0)
    assert np.allclose(R.quat_to_matrix(q), mat, atol=1e-10)
    assert np.allclose(R.quat_wxyz_to_xyzw(R.quat_xyzw_to_wxyz(q)), q)
    assert np.allclose(R.quat_to_matrix(R.axis_angle_to_quat(aa)), mat, atol=1e-10)


def test_known_values():
    # 90 degrees about z maps x to y; wxyz quaternion (cos 45, 0, 0, sin 45).
    m = R.axis_angle_to_matrix(np.array([0, 0, np.pi / 2]))
    assert np.allclose(m @ [1, 0, 0], [0, 1, 0])
    assert np.allclose(R.matrix_to_quat(m), [np.sqrt(0.5), 0, 0, np.sqrt(0.5)])
    a = R.axis_angle_to_matrix(np.array([0.3, 0, 0]))
    b = R.axis_angle_to_matrix(np.array([0.8, 0, 0]))
    assert np.isclose(R.rotation_angle_between(a, b), 0.5)


def test_orthonormalize_projects_to_rotation():
    rng = np.random.default_rng(1)
    m = R.axis_angle_to_matrix(rng.normal(size=(5, 3))) + 1e-3 * rng.normal(size=(5, 3, 3))
    r = R.orthonormalize(m)
    assert np.allclose(np.swapaxes(r, -1, -2) @ r, np.eye(3), atol=1e-12)
    assert np.allclose(np.linalg.det(r), 1.0)
    assert np.abs(r - m).max() < 1e-2


def test_forward_kinematics_chain():
    offsets = np.zeros((NUM_JOINTS, 3))
    offsets[1:] = [0.0, 0.0, -0.1]
    root = np.array([[1.0, 2.0, 3.0]])
    rot = np.zeros((1, NUM_JOINTS, 3))
    pos, _ = forward_kinematics(root, rot, offsets)
    assert np.allclose(pos[0, 4], root[0] + [0, 0, -0.2])  # L_Knee: pelvis -> hip -> knee
    # Rotating the hip 90 degrees about x swings the knee from -z to +y.
    rot[0, 1] = [np.pi / 2, 0, 0]
    pos, glob = forward_kinematics(root, rot, offsets)
    assert np.allclose(pos[0, 4], root[0] + [0, 0, -0.1] + [0, 0.1, 0], atol=1e-12)
    assert np.allclose(glob[0, 7], glob[0, 1])  # ankle inherits the hip rotation


def test_skeleton_tables():
    assert len(JOINT_NAMES) == len(PARENTS) == NUM_JOINTS == 52
    order = depth_first_order()
    assert sorted(order) == list(range(52))
    seen = set()
    for j in order:  # parents come before children
        assert PARENTS[j] < 0 or PARENTS[j] in seen
        seen.add(j)
    assert np.array_equal(index_by_name(list(JOINT_NAMES)), np.arange(52))
