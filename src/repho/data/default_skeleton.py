"""A built-in adult skeleton in SMPL-H layout, for sequences that carry no skeleton of their own.

Source of the numbers: the body offsets (``<body pos=...>``) of the InterMimic humanoid
``isaacgym/src/intermimic/data/assets/smplx/omomo_isaaclab.xml`` in github.com/Sirui-Xu/InterMimic
(MIT licence, commit 56790b1e1491ac2a1cb1a8b5188c3aa49466d1f7), which are the same numbers as the
InterAct ``omomo.xml`` the OMOMO clips in ``../shared/data/interact`` were made for. That humanoid is
an SMPL-X-like fixed shape of the PHC / InterMimic lineage: rest pose = T-pose with every body frame
aligned with the world (z up, x forward, y left), which is repho's rest convention
(:mod:`repho.data.kinematics`), so the offsets are used unchanged, reordered from MJCF nesting order
to SMPL-H index order (:data:`repho.data.skeleton.JOINT_NAMES`; the names are the same).

Resulting figure (forward kinematics of the rest pose, pelvis at the origin): toes at z = -0.937
(left) / -0.933 (right), head joint at z = +0.648, wrists 0.67 m to each side; with the head
(~0.1 m radius) on top this is a ~1.69 m adult. Finger joints in the source file are slightly
curled downward (distal phalanges point partly along -z); this is kept as is.
"""

from __future__ import annotations

import numpy as np

from repho.data.kinematics import forward_kinematics
from repho.data.skeleton import NUM_JOINTS

DEFAULT_SKELETON_OFFSETS: np.ndarray = np.array(
    [
        [0.0000, 0.0000, 0.0000],  #  0 Pelvis
        [-0.0111, 0.0758, -0.0952],  #  1 L_Hip
        [-0.0128, -0.0753, -0.1017],  #  2 R_Hip
        [-0.0311, -0.0057, 0.1110],  #  3 Torso
        [-0.0244, 0.0218, -0.3890],  #  4 L_Knee
        [-0.0175, -0.0254, -0.3849],  #  5 R_Knee
        [-0.0120, 0.0122, 0.1267],  #  6 Spine
        [-0.0209, -0.0089, -0.4057],  #  7 L_Ankle
        [-0.0174, 0.0032, -0.3968],  #  8 R_Ankle
        [0.0397, -0.0073, 0.0460],  #  9 Chest
        [0.1133, 0.0231, -0.0468],  # 10 L_Toe
        [0.1071, -0.0181, -0.0500],  # 11 R_Toe
        [-0.0552, -0.0060, 0.2172],  # 12 Neck
        [-0.0266, 0.0574, 0.1273],  # 13 L_Thorax
        [-0.0337, -0.0595, 0.1228],  # 14 R_Thorax
        [0.0165, 0.0095, 0.1475],  # 15 Head
        [-0.0313, 0.0928, 0.0525],  # 16 L_Shoulder
        [-0.0240, -0.1005, 0.0549],  # 17 R_Shoulder
        [-0.0285, 0.2802, -0.0560],  # 18 L_Elbow
        [-0.0208, -0.2705, -0.0503],  # 19 R_Elbow
        [0.0059, 0.2367, 0.0094],  # 20 L_Wrist
        [-0.0038, -0.2372, 0.0050],  # 21 R_Wrist
        [0.0212, 0.1070, -0.0141],  # 22 L_Index1
        [0.0007, 0.0307, -0.0103],  # 23 L_Index2
        [-0.0021, 0.0074, -0.0213],  # 24 L_Index3
        [-0.0028, 0.1143, -0.0116],  # 25 L_Middle1
        [-0.0048, 0.0268, -0.0145],  # 26 L_Middle2
        [-0.0021, 0.0063, -0.0230],  # 27 L_Middle3
        [-0.0428, 0.0880, -0.0204],  # 28 L_Pinky1
        [-0.0058, 0.0122, -0.0138],  # 29 L_Pinky2
        [-0.0006, 0.0042, -0.0186],  # 30 L_Pinky3
        [-0.0267, 0.1018, -0.0147],  # 31 L_Ring1
        [-0.0023, 0.0239, -0.0158],  # 32 L_Ring2
        [0.0004, 0.0045, -0.0234],  # 33 L_Ring3
        [0.0287, 0.0444, -0.0230],  # 34 L_Thumb1
        [0.0112, 0.0220, -0.0174],  # 35 L_Thumb2
        [0.0055, 0.0239, -0.0088],  # 36 L_Thumb3
        [0.0229, -0.1057, -0.0132],  # 37 R_Index1
        [0.0007, -0.0307, -0.0103],  # 38 R_Index2
        [-0.0021, -0.0074, -0.0213],  # 39 R_Index3
        [-0.0011, -0.1130, -0.0107],  # 40 R_Middle1
        [-0.0048, -0.0268, -0.0145],  # 41 R_Middle2
        [-0.0021, -0.0063, -0.0230],  # 42 R_Middle3
        [-0.0411, -0.0867, -0.0196],  # 43 R_Pinky1
        [-0.0058, -0.0122, -0.0138],  # 44 R_Pinky2
        [-0.0006, -0.0042, -0.0186],  # 45 R_Pinky3
        [-0.0250, -0.1005, -0.0139],  # 46 R_Ring1
        [-0.0023, -0.0238, -0.0158],  # 47 R_Ring2
        [0.0004, -0.0045, -0.0234],  # 48 R_Ring3
        [0.0304, -0.0430, -0.0222],  # 49 R_Thumb1
        [0.0112, -0.0220, -0.0174],  # 50 R_Thumb2
        [0.0055, -0.0239, -0.0088],  # 51 R_Thumb3
    ],
    dtype=np.float64,
)
"""(52, 3) rest offset of each joint from its parent in SMPL-H order, metres, world axes (row 0 = 0)."""
DEFAULT_SKELETON_OFFSETS.setflags(write=False)

TOES = (10, 11)
"""SMPL-H indices of the left and right toe joints (the lowest joints of the rest pose)."""


def rest_joint_positions(skeleton_offsets: np.ndarray) -> np.ndarray:
    """(52, 3) joint positions of the rest pose with the pelvis at the origin."""
    pos, _ = forward_kinematics(np.zeros((1, 3)), np.zeros((1, NUM_JOINTS, 3)), skeleton_offsets)
    return pos[0]


def standing_pelvis_height(skeleton_offsets: np.ndarray) -> float:
    """Pelvis z that puts the lower toe joint of the rest pose on the ground (z = 0).

    repho's humanoid (:mod:`repho.assets.humanoid`) puts the sole of each foot at the height of its
    toe joint, so at this pelvis height the lower foot stands exactly on the ground.
    """
    return float(-rest_joint_positions(skeleton_offsets)[list(TOES), 2].min())


DEFAULT_PELVIS_HEIGHT: float = standing_pelvis_height(DEFAULT_SKELETON_OFFSETS)
"""Pelvis z when the default skeleton stands in its rest pose on the ground (0.9367 m)."""
