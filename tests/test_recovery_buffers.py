"""Buffer initialisation (Alg. 2 lines 3-5), array round trip and the contact points of S.2."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from repho.errors import RephoError
from repho.recovery.buffers import BACKWARD, FORWARD, NUM_HAND_JOINTS, from_arrays, init_direction, to_arrays
from repho.recovery.contact_points import contact_points, contact_table


def test_init_holds_input_none_zero_zero():
    kin = np.random.default_rng(0).normal(size=(7, 5))
    b = init_direction(kin, BACKWARD)
    assert b.self_.state.shape == (7, 3, 5) and np.array_equal(b.self_.state[:, 2], kin)
    assert b.self_.cp.shape == (7, 3, NUM_HAND_JOINTS) and (b.self_.cp == -1).all()
    assert not b.self_.length.any() and not b.self_.ret.any() and not b.self_.writer.any()
    assert b.cross.state.shape == (7, 3, 5) and not b.cross.length.any()
    assert np.array_equal(b.track.state, kin) and b.track.state is not kin


def test_arrays_round_trip_and_missing_key():
    kin = np.arange(12.0).reshape(4, 3)
    b = init_direction(kin, FORWARD)
    b.self_.length[1, 2] = 7
    arrays = to_arrays(b)
    back = from_arrays(arrays, FORWARD)
    assert back.self_.length[1, 2] == 7 and np.array_equal(back.track.state, kin)
    assert "forward/self/state" not in to_arrays(b, with_states=False)
    del arrays["forward/cross/length"]
    with pytest.raises(RephoError, match="forward/cross/length: missing"):
        from_arrays(arrays, FORWARD, "ckpt.npz")


def test_contact_points_nearest_point_for_hands_in_contact():
    # 2 joints per hand; object points on the x axis at 0, 1, 2
    hands = torch.tensor([[[0.01, 0, 0], [1.9, 0, 0.05], [1.0, 0.0, 0.015], [5.0, 0, 0]]])
    pts = torch.tensor([[[0.0, 0, 0], [1.0, 0, 0], [2.0, 0, 0]]])
    both = torch.tensor([[True, True]])
    cp = contact_points(hands, pts, both, both, radius=0.02)
    assert cp.tolist() == [[0, -1, 1, -1]]  # joint 1 is 0.112 m away, joint 3 far away
    cp = contact_points(hands, pts, torch.tensor([[True, False]]), both, radius=0.2)
    assert cp.tolist() == [[0, 2, -1, -1]]  # right hand's sensor is off
    cp = contact_points(hands, pts, both, torch.tensor([[False, True]]), radius=0.2)
    assert cp.tolist() == [[-1, -1, 1, -1]]  # left reference label is off


def test_contact_table_takes_longest_slot_with_points():
    cp = np.full((3, 3, 2), -1)
    cp[0, 1] = [4, -1]
    cp[0, 2] = [5, 6]
    cp[1, 0] = [9, 9]
    length = np.array([[50, 10, 20], [0, 0, 0], [9, 9, 9]])
    assert contact_table(cp, length).tolist() == [[5, 6], [9, 9], [-1, -1]]
