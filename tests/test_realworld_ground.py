"""Ground plane estimation and the camera -> z-up world transform; gap filling."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from repho.data.config import GroundConfig
from repho.data.fill_gaps import fill_axis_angles, fill_positions
from repho.data.ground import (
    estimate_ground,
    fit_plane,
    foot_support_points,
    parse_up_axis,
    world_from_ground,
)
from repho.errors import RephoError

CFG = GroundConfig()


def _floor_points(n, tilt_deg, height, rng):
    """Points on a floor 2 m x 2 m seen from a camera pitched by tilt_deg (y down)."""
    cam = Rotation.from_euler("x", tilt_deg, degrees=True)
    world = np.stack([rng.uniform(-1, 1, n), np.full(n, height), rng.uniform(2, 4, n)], 1)
    return cam.apply(world), cam.apply([0.0, -1.0, 0.0])


def test_plane_fit_recovers_tilt_and_height_despite_lifted_outliers():
    rng = np.random.default_rng(0)
    pts, up = _floor_points(200, 25.0, 1.2, rng)
    lifted = pts[:40] - 0.4 * up  # an object carried 40 cm above the floor
    n, d, inl, degenerate = fit_plane(np.concatenate([pts, lifted]), np.array([0.0, -1.0, 0.0]), CFG)
    assert not degenerate
    assert np.degrees(np.arccos(n @ up)) < 0.5
    assert abs(d + 1.2) < 1e-3  # n . p = -1.2 for floor points (camera y down)
    assert inl[:200].all() and not inl[200:].any()


def test_world_transform_puts_the_plane_at_z0_with_normal_up():
    n = np.array([0.0, -np.cos(0.3), np.sin(0.3)])
    rot, t = world_from_ground(n, 0.7)
    assert np.allclose(rot @ rot.T, np.eye(3)) and np.isclose(np.linalg.det(rot), 1.0)
    assert np.allclose(rot @ n, [0, 0, 1])
    p = 0.7 * n + np.array([1.0, 0, 0])  # a point on the plane
    assert np.isclose((rot @ p + t)[2], 0.0)
    rot0, _ = world_from_ground(np.array([0.0, -1.0, 0.0]), 0.0)
    assert np.allclose(rot0, [[1, 0, 0], [0, 0, 1], [0, -1, 0]])  # x = cam x, y = cam z (forward), z = -cam y


def test_degenerate_support_keeps_the_fallback_up():
    pts = np.array([[0.0, 1.0, 3.0], [0.1, 1.0, 3.0], [0.0, 1.0, 3.05]] * 10)
    fallback = np.array([0.0, -np.cos(0.2), np.sin(0.2)])
    n, d, inl, degenerate = fit_plane(pts, np.array([0.0, -1.0, 0.0]), CFG, fallback)
    assert degenerate and np.allclose(n, fallback)


def test_support_points_along_a_line_keep_that_line_in_the_plane():
    """Walking straight: the slope along the walk is observed, only the roll about it comes from the body."""
    s = np.linspace(0, 2, 40)
    line = np.stack([s, 1.0 + 0.1 * s, np.full_like(s, 3.0)], 1)  # floor rises 0.1 per metre along x
    pts = np.concatenate([line, line + [0, 0, 0.15]])
    n, _, _, degenerate = fit_plane(pts, np.array([0.0, -1.0, 0.0]), CFG, np.array([0.0, -1.0, 0.0]))
    assert degenerate and abs(n @ (line[-1] - line[0])) < 1e-6


def test_foot_support_points_take_the_lower_of_ankle_and_toe():
    j = np.zeros((1, 52, 3))
    j[0, 7] = [0, 0, 0.10]
    j[0, 10] = [0.1, 0, 0.02]  # left toe lower
    j[0, 8] = [0, 0, 0.05]
    j[0, 11] = [0.1, 0, 0.30]  # right ankle lower
    pts = foot_support_points(j, np.array([0.0, 0.0, 1.0]))
    assert np.allclose(pts, [[0.1, 0, 0.02], [0, 0, 0.05]])


def test_overrides_fix_normal_and_height():
    j = np.zeros((4, 52, 3))
    j[:, :, 1] = 1.0  # all feet at camera y = 1
    fit = estimate_ground(j, None, CFG, up_axis="-y")
    assert np.allclose(fit.normal, [0, -1, 0]) and np.isclose(fit.height, -1.0)
    fit2 = estimate_ground(j, None, CFG, up_axis="-y", ground_height=-0.5)
    assert np.isclose(fit2.height, -0.5) and "--ground-height" in fit2.source
    assert "residual" in fit.summary()


def test_parse_up_axis():
    assert np.allclose(parse_up_axis("-y"), [0, -1, 0])
    assert np.allclose(parse_up_axis("+z"), [0, 0, 1])
    assert np.allclose(parse_up_axis("0,0,2"), [0, 0, 1])
    with pytest.raises(RephoError, match="--up-axis"):
        parse_up_axis("up")


def test_fill_positions_is_linear_between_valid_neighbours_and_copies_at_the_ends():
    x = np.array([[0.0], [9.0], [9.0], [3.0], [9.0]])
    valid = np.array([True, False, False, True, False])
    assert np.allclose(fill_positions(x, valid)[:, 0], [0.0, 1.0, 2.0, 3.0, 3.0])


def test_fill_rotations_slerps_halfway():
    aa = np.zeros((3, 1, 3))
    aa[2, 0] = [0, 0, 1.0]
    out = fill_axis_angles(aa, np.array([True, False, True]))
    assert np.allclose(out[1, 0], [0, 0, 0.5])


def test_sitting_person_ground_comes_from_the_static_chair_legs():
    """Feet dangling at random heights above the floor; the chair's four leg tips fix the plane."""
    rng = np.random.default_rng(3)
    cam = Rotation.from_euler("x", 30.0, degrees=True)
    t = 20
    legs = np.array([[0.0, 1.2, 3.0], [0.4, 1.2, 3.0], [0.0, 1.2, 3.4], [0.4, 1.2, 3.4]])
    seat = legs - np.array([0.0, 0.45, 0.0])
    chair = cam.apply(np.concatenate([legs, seat]))
    joints = np.zeros((t, 52, 3))
    joints[:] = cam.apply([0.2, 0.2, 3.2])
    for j in (7, 8, 10, 11):
        joints[:, j] = cam.apply(np.stack([np.full(t, 0.2), rng.uniform(0.7, 1.0, t), np.full(t, 3.0)], 1))
    joints[:, 15] = cam.apply([0.2, -0.6, 3.2])
    fit = estimate_ground(joints, np.tile(chair, (t, 1, 1)), CFG)
    up = cam.apply([0.0, -1.0, 0.0])
    assert np.degrees(np.arccos(fit.normal @ up)) < 0.5 and not fit.degenerate
    assert np.allclose(fit.apply_points(chair[:4])[:, 2], 0.0, atol=1e-6)


def test_object_on_a_table_does_not_lift_the_ground_above_the_feet():
    rng = np.random.default_rng(4)
    t = 30
    joints = np.zeros((t, 52, 3))
    for j in (7, 8, 10, 11):
        joints[:, j] = np.stack([rng.uniform(-1, 1, t), np.full(t, 1.0), rng.uniform(2, 4, t)], 1)
    joints[:, 15] = [0.0, -0.6, 3.0]
    box = np.array([[x, y, z] for x in (0, 0.3) for y in (0.2, 0.3) for z in (3.0, 3.3)])  # on a table
    fit = estimate_ground(joints, np.tile(box, (t, 1, 1)), CFG)
    assert np.isclose(fit.height, -1.0, atol=1e-6)


def test_lying_person_on_a_mat_keeps_the_floor():
    """Lying on a yoga mat: feet, pelvis and head all ~0.1 m above the floor; the mat is on it."""
    rng = np.random.default_rng(6)
    t = 25
    joints = np.zeros((t, 52, 3))
    joints[:, 0] = [0.0, 0.9, 3.0]
    joints[:, 15] = [0.0, 0.92, 2.3]  # head 8 cm above the floor at y = 1.0
    for j in (7, 8, 10, 11):
        joints[:, j] = np.stack([rng.uniform(-0.1, 0.1, t), np.full(t, 0.93), np.full(t, 3.9)], 1)
    mat = np.array([[x, 1.0, z] for x in (-0.3, 0.3) for z in (2.1, 4.0)] +
                   [[x, 0.99, z] for x in (-0.3, 0.3) for z in (2.1, 4.0)])
    fit = estimate_ground(joints, np.tile(mat, (t, 1, 1)), CFG)
    assert np.isclose(fit.height, -1.0, atol=1e-6) and np.allclose(fit.normal, [0, -1, 0], atol=1e-6)
