"""The SMPL-H joint layout shared by every stage: 52 joint names, parents, hand groups.

Names follow the PHC / InterMimic MJCF convention (``Pelvis``, ``L_Hip``, ``Torso`` = spine1, ...)
so that humanoid files of that lineage map onto SMPL-H order by name. Index order is SMPL-H's
(``../shared/FORMATS.md``): 0 pelvis, 1 L_hip, 2 R_hip, 3 spine1, ..., 20 L_wrist, 21 R_wrist,
22-36 left hand, 37-51 right hand (index, middle, pinky, ring, thumb; 3 joints each).
"""

from __future__ import annotations

import numpy as np

NUM_JOINTS = 52
"""Joints of SMPL-H (22 body + 2 x 15 finger joints)."""

_FINGERS = ("Index", "Middle", "Pinky", "Ring", "Thumb")

JOINT_NAMES: tuple[str, ...] = (
    "Pelvis", "L_Hip", "R_Hip", "Torso", "L_Knee", "R_Knee", "Spine", "L_Ankle", "R_Ankle",
    "Chest", "L_Toe", "R_Toe", "Neck", "L_Thorax", "R_Thorax", "Head", "L_Shoulder",
    "R_Shoulder", "L_Elbow", "R_Elbow", "L_Wrist", "R_Wrist",
) + tuple(f"{side}_{f}{k}" for side in ("L", "R") for f in _FINGERS for k in (1, 2, 3))
"""(52,) joint names in SMPL-H index order."""

PARENTS: tuple[int, ...] = (
    -1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19,
    20, 22, 23, 20, 25, 26, 20, 28, 29, 20, 31, 32, 20, 34, 35,
    21, 37, 38, 21, 40, 41, 21, 43, 44, 21, 46, 47, 21, 49, 50,
)
"""(52,) parent index of each joint in SMPL-H order (-1 for the root)."""

L_WRIST, R_WRIST = 20, 21
LEFT_HAND = (20,) + tuple(range(22, 37))
"""Joints whose skinning region forms the left hand (wrist + 15 finger joints, S.2 / FORMATS.md)."""
RIGHT_HAND = (21,) + tuple(range(37, 52))
"""Joints whose skinning region forms the right hand."""
FEET = (7, 8, 10, 11)
"""Ankles and toes: the joints that touch the ground when standing."""


def depth_first_order() -> list[int]:
    """SMPL-H indices in depth-first (MJCF nesting) order, children visited in index order.

    MuJoCo numbers bodies in XML nesting order, so a humanoid built by nesting children gets its
    bodies 1..52 in this order (body 0 is the world).
    """
    children: dict[int, list[int]] = {j: [] for j in range(NUM_JOINTS)}
    for j, p in enumerate(PARENTS):
        if p >= 0:
            children[p].append(j)
    order: list[int] = []
    stack = [0]
    while stack:
        j = stack.pop()
        order.append(j)
        stack.extend(reversed(children[j]))
    return order


def index_by_name(names: list[str] | tuple[str, ...]) -> np.ndarray:
    """For each SMPL-H joint, its position in ``names`` (raises KeyError naming a missing joint)."""
    lookup = {n: i for i, n in enumerate(names)}
    missing = [n for n in JOINT_NAMES if n not in lookup]
    if missing:
        raise KeyError(f"joints missing: {', '.join(missing)}")
    return np.array([lookup[n] for n in JOINT_NAMES], dtype=np.int64)
