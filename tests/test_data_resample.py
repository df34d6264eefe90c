"""Resampling to the control rate keeps the motion and its time span."""

import numpy as np

from repho.data.example import generate_example
from repho.data.resample import resample


def test_resample_25_to_30_and_back():
    seq = generate_example()
    assert resample(seq, 30.0) is seq
    slow = resample(seq, 25.0)
    assert slow.fps == 25.0
    assert abs(slow.duration - seq.duration) < 1 / 25
    # Frames that fall on original frames (every 0.2 s) are copied exactly.
    assert np.allclose(slow.root_pos[::5], seq.root_pos[::6][: len(slow.root_pos[::5])])
    back = resample(slow, 30.0)
    pos_a = seq.joint_positions()[: back.num_frames]
    pos_b = back.joint_positions()
    assert np.abs(pos_a - pos_b).max() < 0.03  # interpolation error of a smooth motion, metres
    assert back.contact.dtype == bool and back.contact.shape == (back.num_frames, 2)


def test_rotation_interpolation_is_geodesic():
    seq = generate_example().slice(0, 2)
    rv = np.zeros_like(seq.joint_rot)
    rv[1, 5] = [0.0, 0.0, 1.0]
    seq = seq.replace(joint_rot=rv, fps=1.0)
    mid = resample(seq, 2.0)
    assert mid.num_frames == 3
    assert np.allclose(mid.joint_rot[1, 5], [0.0, 0.0, 0.5])


def test_resample_carries_the_simulated_flags():
    seq = generate_example().slice(0, 7).replace(fps=3.0)  # frames at 0, 1/3, ..., 2 s
    simulated = np.array([True, True, True, False, False, True, True])
    hand = np.zeros((7, 2), bool)
    hand[3:, 1] = True
    half = resample(seq.replace(simulated=simulated, simulated_contact=hand), 1.5)
    # new frames at 0, 2/3, 4/3, 2 s = old frames 0, 2, 4, 6
    assert half.simulated.tolist() == [True, True, False, True]
    assert half.simulated_contact[:, 1].tolist() == [False, False, True, True]
