"""The built-in SMPL-H skeleton: shape, layout, adult proportions, standing height."""

from __future__ import annotations

import numpy as np

from repho.data.default_skeleton import (
    DEFAULT_PELVIS_HEIGHT,
    DEFAULT_SKELETON_OFFSETS,
    rest_joint_positions,
    standing_pelvis_height,
)
from repho.data.skeleton import FEET, JOINT_NAMES, LEFT_HAND, RIGHT_HAND


def test_shape_and_root_row():
    assert DEFAULT_SKELETON_OFFSETS.shape == (52, 3)
    assert np.all(DEFAULT_SKELETON_OFFSETS[0] == 0)
    assert not DEFAULT_SKELETON_OFFSETS.flags.writeable


def test_adult_proportions_and_feet_on_ground():
    pos = rest_joint_positions(DEFAULT_SKELETON_OFFSETS) + [0, 0, DEFAULT_PELVIS_HEIGHT]
    feet_z = pos[list(FEET), 2]
    assert feet_z.min() == 0.0 or abs(feet_z.min()) < 1e-9
    assert feet_z.max() < 0.06  # ankles a few cm above the ground
    head = pos[JOINT_NAMES.index("Head"), 2]
    assert 1.5 < head + 0.1 < 1.85  # head joint + head radius: an adult
    assert 0.85 < DEFAULT_PELVIS_HEIGHT < 1.0
    # left side at +y, right side at -y (x forward, y left)
    assert np.all(pos[list(LEFT_HAND), 1] > 0.5) and np.all(pos[list(RIGHT_HAND), 1] < -0.5)


def test_standing_height_hand_computed():
    off = np.zeros((52, 3))
    off[1:, 2] = -0.1  # every joint 10 cm below its parent: toes (depth 4) at -0.4
    assert standing_pelvis_height(off) == 0.4 or abs(standing_pelvis_height(off) - 0.4) < 1e-12
