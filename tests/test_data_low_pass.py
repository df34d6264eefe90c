"""The temporal low-pass (repho.data.low_pass): a Gaussian over frames, rotations as quaternions."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from repho.data.example import generate_example
from repho.data.low_pass import continuous_quaternions, low_pass_positions, low_pass_quaternions, low_pass_sequence
from repho.data.rotations import axis_angle_to_quat
from repho.errors import RephoError


def test_positions_keep_a_straight_line_and_damp_jitter():
    t = np.arange(40, dtype=float)
    line = np.stack([t, 2 * t, np.zeros_like(t)], axis=1)
    np.testing.assert_allclose(low_pass_positions(line, 2.0)[8:-8], line[8:-8], atol=1e-9)
    jitter = np.random.default_rng(0).standard_normal((400, 3))
    assert low_pass_positions(jitter, 2.0).std() < 0.4 * jitter.std()
    np.testing.assert_array_equal(low_pass_positions(jitter, 0.0), jitter)


def test_quaternion_signs_made_continuous():
    q = axis_angle_to_quat(np.array([[0.0, 0.0, 0.1 * k] for k in range(5)]))
    flipped = q.copy()
    flipped[2] *= -1
    np.testing.assert_allclose(continuous_quaternions(flipped), q)


def test_constant_rotation_survives_sign_flips_and_an_angle_near_pi():
    rot = Rotation.from_rotvec([0.0, 0.0, np.pi - 1e-3])
    q = np.tile(np.roll(rot.as_quat(), 1), (20, 1))
    q[::3] *= -1
    out = low_pass_quaternions(q, 2.0)
    angle = (Rotation.from_quat(np.roll(out, -1, axis=1)) * rot.inv()).magnitude()
    assert angle.max() < 1e-9


def test_rotation_about_one_axis_is_smoothed_like_its_angle():
    rng = np.random.default_rng(1)
    angle = np.linspace(0.0, 1.0, 60) + 0.02 * rng.standard_normal(60)
    q = axis_angle_to_quat(np.stack([np.zeros(60), np.zeros(60), angle], axis=1))
    got = 2 * np.arctan2(low_pass_quaternions(q, 2.0)[:, 3], low_pass_quaternions(q, 2.0)[:, 0])
    expected = low_pass_positions(angle, 2.0)
    np.testing.assert_allclose(got[5:-5], expected[5:-5], atol=1e-4)


def test_sequence_low_pass_touches_only_what_it_is_asked():
    seq = generate_example().slice(0, 40)
    human = low_pass_sequence(seq, 2.0, 0.0)
    assert not np.allclose(human.joint_rot, seq.joint_rot)
    np.testing.assert_array_equal(human.object_pos, seq.object_pos)
    np.testing.assert_array_equal(human.object_rot, seq.object_rot)
    both = low_pass_sequence(seq, 0.0, 2.0)
    np.testing.assert_array_equal(both.joint_rot, seq.joint_rot)
    np.testing.assert_allclose(np.einsum("tji,tjk->tik", both.object_rot, both.object_rot), np.tile(np.eye(3), (40, 1, 1)), atol=1e-6)
    assert low_pass_sequence(seq, 0.0, 0.0) is seq
    with pytest.raises(RephoError, match="sigma"):
        low_pass_sequence(seq, -1.0, 0.0)
