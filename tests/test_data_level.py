"""Levelling on the standing feet (repho.data.level): stance weights, the tilt of a sole, the
correction of a tilted body."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from repho.data.config import InputConfig
from repho.data.example import generate_example
from repho.data.kinematics import forward_kinematics
from repho.data.level import (ANKLES, bounded, flatten_feet, foot_heights, ground_tilt, level_sequence,
                              stance_weights, tilt_to_vertical)
from repho.data.rotations import axis_angle_to_matrix, matrix_to_axis_angle
from repho.errors import RephoError

CFG = InputConfig(level_fraction=1.0, level_smoothing_frames=0.0, max_level_deg=30.0)


def test_stance_weights_band_and_jump():
    heights = np.array([[0.08, 0.08], [0.08, 0.13], [0.08, 0.18], [0.08, 0.105], [0.5, 0.6]])
    w = stance_weights(heights, (0.03, 0.08), 0.2)
    np.testing.assert_allclose(w, [[1, 1], [1, 0.6], [1, 0], [1, 1], [0, 0]])


def test_tilt_to_vertical_turns_the_normal_onto_z():
    normals = Rotation.from_rotvec([[0.1, -0.2, 0.3], [0.0, 0.0, 1.0], [0.4, 0.0, 0.0]]).apply([0.0, 0.0, 1.0])
    tilt = tilt_to_vertical(normals)
    np.testing.assert_allclose(Rotation.from_rotvec(tilt).apply(normals), np.tile([0.0, 0.0, 1.0], (3, 1)), atol=1e-12)
    assert np.all(np.abs(tilt[:, 2]) < 1e-12)
    np.testing.assert_allclose(np.linalg.norm(tilt_to_vertical(np.array([0.0, 0.0, 1.0]))), 0.0)
    np.testing.assert_allclose(np.linalg.norm(tilt[2]), 0.4)


def test_bounded_clips_the_angle_only():
    v = np.array([[0.3, 0.0, 0.4], [0.01, 0.0, 0.0]])
    np.testing.assert_allclose(bounded(v, 0.1), [[0.06, 0.0, 0.08], [0.01, 0.0, 0.0]])


def standing_still(frames=20):
    seq = generate_example().slice(0, frames)
    return seq.replace(**{k: np.repeat(getattr(seq, k)[:1], frames, axis=0) for k in
                          ("root_pos", "joint_rot", "object_pos", "object_rot")}, contact=np.zeros((frames, 2), bool))


def tilted(seq, rotvec, pivot):
    rot = axis_angle_to_matrix(np.asarray(rotvec, float))
    jr = seq.joint_rot.copy()
    jr[:, 0] = matrix_to_axis_angle(rot @ axis_angle_to_matrix(jr[:, 0]))
    return seq.replace(joint_rot=jr, root_pos=pivot + (seq.root_pos - pivot) @ rot.T)


def test_a_tilted_standing_body_is_turned_back_about_its_feet():
    seq = standing_still()
    pos, rot = forward_kinematics(seq.root_pos, seq.joint_rot, seq.skeleton_offsets)
    assert np.all(stance_weights(foot_heights(pos), CFG.stance_band, CFG.max_stance_height) == 1)
    assert np.abs(ground_tilt(seq, CFG)[0]).max() < 0.02  # the example stands on level soles
    pivot = pos[0, list(ANKLES)].mean(axis=0)
    leaning = tilted(seq, [0.08, -0.05, 0.0], pivot)
    fixed, angle = level_sequence(leaning, CFG)
    np.testing.assert_allclose(angle, np.degrees(np.hypot(0.08, 0.05)), atol=1.5)
    error = lambda s: np.abs(forward_kinematics(s.root_pos, s.joint_rot, s.skeleton_offsets)[0] - pos).max()
    assert error(fixed) < 0.25 * error(leaning)
    np.testing.assert_array_equal(fixed.object_pos, seq.object_pos)  # not held: the object stays


def test_fraction_and_bound_scale_the_correction():
    leaning = tilted(standing_still(), [0.1, 0.0, 0.0], np.zeros(3))
    full = ground_tilt(leaning, CFG)[0]
    half = ground_tilt(leaning, InputConfig(level_fraction=0.5, level_smoothing_frames=0.0, max_level_deg=30.0))[0]
    np.testing.assert_allclose(half, 0.5 * full, atol=1e-12)
    capped = ground_tilt(leaning, InputConfig(level_fraction=1.0, level_smoothing_frames=0.0, max_level_deg=2.0))[0]
    np.testing.assert_allclose(np.linalg.norm(capped, axis=1), np.radians(2.0), atol=1e-9)


def test_a_held_object_turns_with_the_body():
    seq = standing_still()
    leaning = tilted(seq, [0.1, 0.0, 0.0], np.zeros(3)).replace(contact=np.ones((20, 2), bool))
    fixed, _ = level_sequence(leaning, CFG)
    tilt, pivot = ground_tilt(leaning, CFG)
    expected = pivot + np.einsum("tij,tj->ti", axis_angle_to_matrix(tilt), leaning.object_pos - pivot)
    np.testing.assert_allclose(fixed.object_pos, expected, atol=1e-6)
    np.testing.assert_allclose(fixed.object_rot, axis_angle_to_matrix(tilt) @ leaning.object_rot, atol=1e-6)


def test_flatten_feet_levels_the_standing_soles_only_below_the_ankle():
    seq = standing_still()
    jr = seq.joint_rot.copy()
    jr[:, ANKLES[0]] = [0.1, 0.05, 0.0]
    bent = seq.replace(joint_rot=jr)
    flat = flatten_feet(bent, CFG)
    _, rot = forward_kinematics(flat.root_pos, flat.joint_rot, flat.skeleton_offsets)
    np.testing.assert_allclose(rot[:, ANKLES[0], :, 2], np.tile([0.0, 0.0, 1.0], (20, 1)), atol=1e-6)
    untouched = [j for j in range(52) if j not in ANKLES]
    np.testing.assert_array_equal(flat.joint_rot[:, untouched], bent.joint_rot[:, untouched])


def test_config_refuses_bad_values():
    with pytest.raises(RephoError, match="level_fraction"):
        InputConfig(level_fraction=1.5)
    with pytest.raises(RephoError, match="stance_band"):
        InputConfig(stance_band=(0.1, 0.05))
