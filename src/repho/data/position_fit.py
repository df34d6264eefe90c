"""Make joint rotations agree with stored joint positions (used for PhysHOI clips).

Given rotations that roughly pose a skeleton and positions that the skeleton's bones fit exactly
(same bone lengths), find the rotations closest to the given ones whose forward kinematics lands on
the positions: top-down over the tree, the root takes the rigid transform (rotation and position,
Kabsch with translation) that best places its child joints, so a stored root position that
disagrees with its children is corrected too; a joint with one child is turned by the smallest rotation
that points the child bone at the stored child position (its twist about the bone is kept from the
given rotation, since positions say nothing about it); a joint with several children (pelvis, chest,
wrists) takes the best-fitting rotation of all its child bones (Kabsch); a leaf keeps its given
local rotation.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from repho.data.rotations import axis_angle_to_matrix, matrix_to_axis_angle
from repho.data.skeleton import NUM_JOINTS, PARENTS

_CHILDREN = {j: [c for c, p in enumerate(PARENTS) if p == j] for j in range(NUM_JOINTS)}


def align_vectors_batch(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(T, 3) x2 -> (T, 3, 3) smallest rotation R with R a parallel to b (identity where a || b)."""
    a = a / np.linalg.norm(a, axis=1, keepdims=True)
    b = b / np.linalg.norm(b, axis=1, keepdims=True)
    axis = np.cross(a, b)
    sin = np.linalg.norm(axis, axis=1)
    cos = np.einsum("ij,ij->i", a, b)
    angle = np.arctan2(sin, cos)
    unit = np.divide(axis, sin[:, None], out=np.zeros_like(axis), where=sin[:, None] > 1e-12)
    flipped = (sin <= 1e-12) & (cos < 0)
    if flipped.any():  # antiparallel: half turn about any axis perpendicular to a
        perp = np.cross(a[flipped], np.array([1.0, 0.0, 0.0]))
        small = np.linalg.norm(perp, axis=1) < 1e-6
        perp[small] = np.cross(a[flipped][small], np.array([0.0, 1.0, 0.0]))
        unit[flipped] = perp / np.linalg.norm(perp, axis=1, keepdims=True)
    return Rotation.from_rotvec(unit * angle[:, None]).as_matrix()


def kabsch_batch(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """(T, K, 3) x2 -> (T, 3, 3) rotation R minimising sum_k |R src_k - dst_k|^2."""
    h = np.einsum("tki,tkj->tij", src, dst)
    u, _, vt = np.linalg.svd(h)
    d = np.sign(np.linalg.det(np.swapaxes(vt, 1, 2) @ np.swapaxes(u, 1, 2)))
    fix = np.ones((src.shape[0], 3))
    fix[:, 2] = d
    return np.swapaxes(vt, 1, 2) @ (fix[:, :, None] * np.swapaxes(u, 1, 2))


def fit_rotations_to_positions(
    joint_rot: np.ndarray, positions: np.ndarray, skeleton_offsets: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Corrected rotations whose forward kinematics reproduces ``positions``.

    Args:
        joint_rot: (T, 52, 3) given local axis-angle (index 0 = root in world).
        positions: (T, 52, 3) stored world joint positions.
        skeleton_offsets: (52, 3) rest offsets (bone lengths must match the positions').

    Returns:
        root_pos (T, 3) fitted to the root's children (``positions[:, 0]`` when consistent), and
        joint_rot (T, 52, 3) corrected.
    """
    local = axis_angle_to_matrix(joint_rot)
    world = np.zeros_like(local)
    t = positions.shape[0]
    root_kids = _CHILDREN[0]
    src = skeleton_offsets[root_kids] - skeleton_offsets[root_kids].mean(axis=0)
    dst = positions[:, root_kids] - positions[:, root_kids].mean(axis=1, keepdims=True)
    world[:, 0] = kabsch_batch(np.broadcast_to(src, (t,) + src.shape), dst)
    root_pos = positions[:, root_kids].mean(axis=1) - world[:, 0] @ skeleton_offsets[root_kids].mean(axis=0)
    joint_pos = positions.copy()
    joint_pos[:, 0] = root_pos
    for j in range(1, NUM_JOINTS):
        guess = world[:, PARENTS[j]] @ local[:, j]
        kids = _CHILDREN[j]
        if not kids:
            world[:, j] = guess
        elif len(kids) == 1:
            c = kids[0]
            have = np.einsum("tij,j->ti", guess, skeleton_offsets[c])
            world[:, j] = align_vectors_batch(have, joint_pos[:, c] - joint_pos[:, j]) @ guess
        else:
            src = np.broadcast_to(skeleton_offsets[kids], (t, len(kids), 3))
            world[:, j] = kabsch_batch(src, joint_pos[:, kids] - joint_pos[:, j, None])
    new_local = world.copy()
    for j in range(1, NUM_JOINTS):
        new_local[:, j] = np.swapaxes(world[:, PARENTS[j]], 1, 2) @ world[:, j]
    return root_pos, matrix_to_axis_angle(new_local)
