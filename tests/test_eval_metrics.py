"""Metric formulas on hand-computed numbers and their invariances (alignment, accuracy, plausibility)."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from repho.eval import accuracy, plausibility
from repho.eval.alignment import Similarity, align_windows, umeyama, windows
from repho.eval.surface import sample_mesh


def _random_rotation(seed: int) -> np.ndarray:
    return Rotation.random(random_state=seed).as_matrix()


def test_umeyama_recovers_a_known_similarity():
    rng = np.random.default_rng(0)
    src = rng.standard_normal((50, 3))
    true = Similarity(scale=1.3, rotation=_random_rotation(1), translation=np.array([0.5, -2.0, 1.0]))
    est = umeyama(src, true.apply(src))
    assert est.scale == pytest.approx(1.3, abs=1e-9)
    assert np.allclose(est.rotation, true.rotation, atol=1e-9)
    assert np.allclose(est.translation, true.translation, atol=1e-9)


def test_umeyama_without_scale_and_no_reflection():
    rng = np.random.default_rng(1)
    src = rng.standard_normal((20, 3))
    dst = src * np.array([1.0, 1.0, -1.0])  # a mirror: best proper rotation must keep det +1
    est = umeyama(src, dst, with_scale=False)
    assert est.scale == 1.0
    assert np.linalg.det(est.rotation) == pytest.approx(1.0)


def test_windows_cover_the_sequence():
    assert windows(650, 300) == [(0, 300), (300, 600), (600, 650)]


def test_chamfer_hand_computed():
    a = np.array([[0.0, 0, 0], [1.0, 0, 0]])
    b = np.array([[0.0, 0, 0]])
    assert accuracy.chamfer(a, b) == pytest.approx(0.25)  # 0.5 * ((0 + 1) / 2 + 0)
    assert accuracy.chamfer(a, a) == 0.0
    assert accuracy.chamfer(b, b + [0.03, 0, 0]) == pytest.approx(0.03)


def test_aligned_chamfer_is_invariant_to_a_rigid_transform_of_both():
    rng = np.random.default_rng(2)
    gt = rng.standard_normal((6, 40, 3))
    pred = gt + 0.05 * rng.standard_normal(gt.shape)
    frames = np.arange(6)

    def score(p, g):
        sims = align_windows([p], [g], frames, 4)
        return accuracy.aligned_chamfer(p, g, sims)

    base = score(pred, gt)
    move = Similarity(1.0, _random_rotation(3), np.array([3.0, 1.0, -2.0]))
    assert np.allclose(score(move.apply(pred), move.apply(gt)), base, atol=1e-9)
    assert np.all(base > 0)
    # a similarity of the prediction alone is removed by the alignment
    assert np.allclose(score(Similarity(1.2, _random_rotation(4), np.ones(3)).apply(gt), gt), 0.0, atol=1e-9)


def test_one_similarity_per_window():
    rng = np.random.default_rng(5)
    gt = rng.standard_normal((5, 10, 3))
    sims = align_windows([gt], [gt], np.array([0, 1, 3, 4]), 3)
    assert len(sims) == 4 and sims[0] is sims[1] and sims[2] is sims[3] and sims[1] is not sims[2]


def test_pose_errors_hand_computed():
    pred = np.zeros((2, 2, 3))
    gt = np.zeros((2, 2, 3))
    gt[0, 0, 0] = 0.02  # one joint of four 2 cm off
    assert np.allclose(accuracy.mpjpe(pred, gt), [0.01, 0.0])
    assert np.allclose(accuracy.object_position_error(np.zeros((1, 3)), np.array([[0.03, 0.04, 0]])), [0.05])
    rz = Rotation.from_euler("z", 10, degrees=True).as_matrix()[None]
    assert np.degrees(accuracy.object_rotation_error(rz, np.eye(3)[None]))[0] == pytest.approx(10.0)


def test_acceleration_of_constant_acceleration_motion():
    fps = 30.0
    t = np.arange(10) / fps
    x = np.zeros((10, 1, 3))
    x[:, 0, 2] = 0.5 * -9.81 * t**2
    assert np.allclose(accuracy.acceleration(x, fps)[..., 2], -9.81)
    # error vs a static truth on frames 0..9 minus frame 5: centres 1..3 and 7..8
    err = accuracy.acceleration_error(x, np.zeros_like(x), fps, np.array([0, 1, 2, 3, 4, 6, 7, 8, 9]))
    assert err.shape == (5,) and np.allclose(err, 9.81)
    assert plausibility.jitter(x, fps) == pytest.approx(9.81)


def _box_samples(size: float = 0.4):
    box = trimesh.creation.box(extents=(size,) * 3)
    return sample_mesh(np.asarray(box.vertices), np.asarray(box.faces), 20000, 0)


def test_known_penetration_gives_the_known_depth():
    samples = _box_samples()
    pts = np.array([[[0.0, 0.05, 0.18], [0.0, 0.0, 0.25], [0.21, 0.0, 0.0]]])  # 2 cm in, 5 cm out, 1 cm out
    d = plausibility.signed_distance(pts, samples)
    assert np.allclose(d, [[-0.02, 0.05, 0.01]], atol=1e-3)
    assert plausibility.penetration_depth(d)[0] == pytest.approx(0.02, abs=1e-3)


def test_signed_distance_follows_the_object_pose():
    samples = _box_samples()
    world = np.array([[[1.0, 0.0, 0.0]]])
    pos = np.array([[1.0, 0.0, 0.19]])  # box centre 19 cm above the point: point 1 cm inside the bottom face
    rot = Rotation.from_euler("z", 30, degrees=True).as_matrix()[None]
    d = plausibility.signed_distance(plausibility.to_object_frame(world, pos, rot), samples)
    assert d[0, 0] == pytest.approx(-0.01, abs=1e-3)


def test_ground_penetration_and_foot_skating():
    pts = np.array([[[0, 0, 0.1], [0, 0, -0.03]], [[0, 0, 0.2], [0, 0, 0.01]]])
    assert np.allclose(plausibility.ground_penetration(pts), [0.03, 0.0])
    feet = np.zeros((3, 2, 3))
    feet[:, 0, 0] = [0.0, 0.01, 0.03]  # foot 0 on the ground, slides 1 cm then 2 cm
    feet[:, 1, 0] = [0.0, 0.5, 1.0]  # foot 1 in the air: ignored
    height = np.array([[0.0, 0.2], [0.01, 0.2], [0.0, 0.2]])
    assert np.allclose(plausibility.foot_skating(feet, height, 0.02), [0.01, 0.02])


def test_object_floating_and_contact_scores():
    floating = plausibility.object_floating(np.array([0.0, 0.1, 0.1]), np.array([0.5, 0.5, 0.0]), 0.02, 0.02)
    assert floating.tolist() == [False, True, False]
    pred = np.array([[True, False], [True, True], [False, False]])
    ref = np.array([[True, True], [False, True], [False, False]])
    p, r = plausibility.precision_recall(pred, ref)
    assert p == pytest.approx(2 / 3) and r == pytest.approx(2 / 3)
    assert plausibility.precision_recall(np.zeros(3, bool), np.zeros(3, bool)) == (None, None)
    hands = [np.array([[0.005, 0.3], [0.2, 0.3]]), np.array([[-0.01, 0.3], [0.02, 0.3]])]
    assert plausibility.hand_contact_from_distance(hands, 0.01).tolist() == [[True, True], [False, False]]


def test_far_points_skip_the_search_and_count_as_outside():
    samples = _box_samples()
    pts = np.array([[[0.0, 0.0, 0.18], [0.0, 0.0, 0.23], [3.0, 0.0, 0.0]]])
    d = plausibility.signed_distance(pts, samples, far=0.05)
    assert d[0, 0] == pytest.approx(-0.02, abs=1e-3) and d[0, 1] == pytest.approx(0.03, abs=1e-3)
    assert d[0, 2] == np.inf
