"""The rest pose of ``repho.hoi/1``: every joint frame aligned with the z-up world, standing upright.

:func:`rotate_rest_frame` moves a skeleton written in another body frame (e.g. PhysHOI's SMPL-X
humanoid, y up) into repho's rest frame without moving any joint in the world;
:func:`upright_problem` says why a skeleton's rest pose is not upright (head below the pelvis,
legs not pointing down), which would give a humanoid lying on its side or with mis-sized geoms.
"""

from __future__ import annotations

import numpy as np

from repho.data.default_skeleton import rest_joint_positions
from repho.data.rotations import axis_angle_to_matrix, matrix_to_axis_angle
from repho.data.skeleton import JOINT_NAMES

UPRIGHT_DEGREES = 45.0
"""Largest angle from +z of pelvis -> head, and from -z of each hip -> ankle, in the rest pose
(the default skeleton and SMPL-H rest poses: under 6 degrees)."""

_CHAINS = (("Pelvis", "Head", 1.0), ("L_Hip", "L_Ankle", -1.0), ("R_Hip", "R_Ankle", -1.0))
"""(from joint, to joint, wanted sign of z) of the rest-pose directions :func:`upright_problem` checks."""


def rotate_rest_frame(offsets: np.ndarray, joint_rot: np.ndarray, change: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Re-express a skeleton and its poses in a rest frame turned by ``change``; world joints unchanged.

    Args:
        offsets: (52, 3) rest offsets in the old body frame (row 0 = 0).
        joint_rot: (T, 52, 3) local axis-angles, row 0 = root orientation in world (old rest frame).
        change: (3, 3) rotation taking old body axes to new ones (``C``).

    Returns:
        offsets ``C o_j`` (52, 3) and joint_rot (T, 52, 3): locals conjugated ``C R_j C^T`` (axis-angles
        rotated by ``C``), root ``R_0 C^T``, so every joint's world position and every body's
        world orientation (up to the fixed ``C^T``) stay the same.
    """
    c = np.asarray(change, dtype=np.float64)
    new_offsets = np.asarray(offsets, dtype=np.float64) @ c.T
    new_rot = np.asarray(joint_rot, dtype=np.float64) @ c.T
    new_rot[:, 0] = matrix_to_axis_angle(axis_angle_to_matrix(joint_rot[:, 0]) @ c.T)
    return new_offsets, new_rot


def upright_problem(offsets: np.ndarray) -> str | None:
    """Why the rest pose of ``offsets`` (52, 3) is not upright in the z-up world, or None if it is."""
    pos = rest_joint_positions(np.asarray(offsets, dtype=np.float64))
    limit = np.cos(np.radians(UPRIGHT_DEGREES))
    for start, end, sign in _CHAINS:
        d = pos[JOINT_NAMES.index(end)] - pos[JOINT_NAMES.index(start)]
        length = float(np.linalg.norm(d))
        if length == 0.0:
            return f"rest pose is not upright: {end} sits on {start} (zero-length chain)"
        if sign * d[2] / length < limit:
            angle = float(np.degrees(np.arccos(np.clip(sign * d[2] / length, -1.0, 1.0))))
            where = "above" if sign > 0 else "below"
            return (f"rest pose is not upright: {end} is {angle:.0f} deg from straight {where} {start} "
                    f"(rest offsets {start}->{end} sum to {np.round(d, 3).tolist()}); repho.hoi/1 needs "
                    f"the rest pose standing along +z with every joint frame aligned with the world")
    return None
