"""Hand contact labels (S.2: < 1 cm to the object surface) and exact point-to-surface distance."""

import time

import numpy as np
import trimesh
from scipy.spatial.transform import Rotation

from repho.data.contact import hand_contact_from_joints, hand_contact_labels, to_object_frame
from repho.data.surface import build_surface_index, point_triangle_distance


def _box(size: float = 1.0):
    m = trimesh.creation.box(extents=(size, size, size))
    return np.asarray(m.vertices), np.asarray(m.faces)


def test_point_triangle_distance_hand_computed():
    a, b, c = np.array([[0, 0, 0.0]]), np.array([[1, 0, 0.0]]), np.array([[0, 1, 0.0]])
    cases = [((0.2, 0.2, 0.5), 0.5), ((-1, -1, 0), np.sqrt(2)), ((2, 0, 0), 1.0), ((0.5, -1, 0), 1.0),
             ((1, 1, 0), np.sqrt(0.5)), ((-1, 0.5, 1), np.sqrt(2)), ((0, 2, 0), 1.0)]
    for p, want in cases:
        np.testing.assert_allclose(point_triangle_distance(np.array([p], float), a, b, c), [want])


def test_surface_distance_matches_box_geometry():
    v, f = _box()
    index = build_surface_index(v, f, max_edge=0.1)
    pts = np.array([[0.7, 0, 0], [0.6, 0.6, 0], [0.1, 0.2, 0.45], [0.9, 0.9, 0.9]])
    want = [0.2, np.sqrt(0.02), 0.05, np.sqrt(3 * 0.16)]
    np.testing.assert_allclose(index.distance(pts), want, atol=1e-12)


def test_labels_threshold_pose_and_inside():
    v, f = _box()
    t = 4
    rot = Rotation.from_euler("z", np.array([[0], [30], [60], [90]]), degrees=True).as_matrix()
    pos = np.array([[1.0, 2.0, 0.5]] * t)
    local_left = np.array([[0.505, 0, 0], [0.515, 0, 0], [0.47, 0.1, 0.0], [3.0, 0, 0]])  # 5 mm, 15 mm, 3 cm inside, far
    local_right = np.array([[0, 0.509, 0.2], [0, 0.52, 0.2], [0, 0.52, 0.2], [0, 0.5, 0.5]])
    world = lambda loc: (np.einsum("tij,tj->ti", rot, loc) + pos)[:, None, :]
    lab = hand_contact_labels(world(local_left), world(local_right), rot, pos, v, f)
    np.testing.assert_array_equal(lab, [[True, True], [False, False], [True, False], [False, True]])
    np.testing.assert_allclose(to_object_frame(world(local_left), rot, pos)[:, 0], local_left, atol=1e-12)


def test_labels_from_joints_use_radius_and_warn():
    v, f = _box(1.0)
    joints = np.zeros((2, 52, 3)) + np.array([5.0, 5.0, 5.0])
    joints[0, 25] = [0.515, 0, 0]  # a left finger joint 1.5 cm away: within 1 cm + 1 cm radius
    joints[1, 21] = [0.525, 0, 0]  # the right wrist 2.5 cm away: not
    lab, warning = hand_contact_from_joints(joints, np.tile(np.eye(3), (2, 1, 1)), np.zeros((2, 3)), v, f)
    np.testing.assert_array_equal(lab, [[True, False], [False, False]])
    assert "hand joints" in warning and "2.0 cm" in warning


def test_labels_fast_for_300_frames():
    v, f = _box(0.4)
    rng = np.random.default_rng(0)
    hand = rng.normal(0, 0.01, (300, 800, 3)) + rng.uniform(-0.25, 0.25, (300, 1, 3))
    rot, pos = np.tile(np.eye(3), (300, 1, 1)), np.zeros((300, 3))
    start = time.perf_counter()
    lab = hand_contact_labels(hand, hand[::-1], rot, pos, v, f)
    assert time.perf_counter() - start < 10.0
    index = build_surface_index(v, f)
    for k in range(0, 300, 50):
        d = index.distance(hand[k])
        inside = np.all(np.abs(hand[k]) < 0.2, axis=1) & (d < 0.05)
        assert lab[k, 0] == bool((d < 0.01).any() or inside.any())
