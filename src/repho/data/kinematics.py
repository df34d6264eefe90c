"""Forward kinematics of the SMPL-H skeleton stored in a HOISequence (numpy, batched over frames).

The rest pose has every joint frame aligned with the world (z-up), with each joint at
``skeleton_offsets[j]`` from its parent; joint ``j`` rotates its subtree by ``exp(joint_rot[j])``
in its parent's frame. This is the convention of the InterAct / PHC humanoids and of the MJCF
repho builds, so a state converted to hinge angles reproduces these positions.
"""

from __future__ import annotations

import numpy as np

from repho.data.rotations import axis_angle_to_matrix
from repho.data.skeleton import NUM_JOINTS, PARENTS


def forward_kinematics(
    root_pos: np.ndarray, joint_rot: np.ndarray, skeleton_offsets: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """World joint positions and rotations.

    Args:
        root_pos: (T, 3) pelvis position in world.
        joint_rot: (T, 52, 3) local axis-angle (index 0 = root orientation in world).
        skeleton_offsets: (52, 3) rest offset of each joint from its parent (row 0 unused).

    Returns:
        positions (T, 52, 3) and rotations (T, 52, 3, 3), world frame.
    """
    local = axis_angle_to_matrix(joint_rot)
    t = root_pos.shape[0]
    pos = np.zeros((t, NUM_JOINTS, 3))
    rot = np.zeros((t, NUM_JOINTS, 3, 3))
    pos[:, 0] = root_pos
    rot[:, 0] = local[:, 0]
    for j in range(1, NUM_JOINTS):
        p = PARENTS[j]
        pos[:, j] = pos[:, p] + np.einsum("tij,j->ti", rot[:, p], skeleton_offsets[j])
        rot[:, j] = rot[:, p] @ local[:, j]
    return pos, rot
