"""Rotation conversions in numpy, batched over leading axes.

Conventions: axis-angle = rotation vector (axis * angle, radians); quaternions are **wxyz** inside
repho (MuJoCo's order); loaders of xyzw files convert at the edge with :func:`quat_xyzw_to_wxyz`.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation


def _flat(x: np.ndarray, tail: int | tuple[int, ...]) -> tuple[np.ndarray, tuple[int, ...]]:
    tail = (tail,) if isinstance(tail, int) else tail
    lead = x.shape[: x.ndim - len(tail)]
    return np.asarray(x, dtype=np.float64).reshape((-1,) + tail), lead


def axis_angle_to_matrix(aa: np.ndarray) -> np.ndarray:
    """(..., 3) rotation vectors -> (..., 3, 3) rotation matrices."""
    flat, lead = _flat(aa, 3)
    return Rotation.from_rotvec(flat).as_matrix().reshape(lead + (3, 3))


def matrix_to_axis_angle(mat: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation matrices -> (..., 3) rotation vectors with angle in [0, pi]."""
    flat, lead = _flat(mat, (3, 3))
    return Rotation.from_matrix(flat).as_rotvec().reshape(lead + (3,))


def quat_xyzw_to_wxyz(q: np.ndarray) -> np.ndarray:
    """(..., 4) xyzw -> (..., 4) wxyz."""
    q = np.asarray(q)
    return np.concatenate([q[..., 3:4], q[..., :3]], axis=-1)


def quat_wxyz_to_xyzw(q: np.ndarray) -> np.ndarray:
    """(..., 4) wxyz -> (..., 4) xyzw."""
    q = np.asarray(q)
    return np.concatenate([q[..., 1:4], q[..., 0:1]], axis=-1)


def quat_to_matrix(q_wxyz: np.ndarray) -> np.ndarray:
    """(..., 4) unit quaternions (wxyz) -> (..., 3, 3) matrices."""
    flat, lead = _flat(q_wxyz, 4)
    return Rotation.from_quat(quat_wxyz_to_xyzw(flat)).as_matrix().reshape(lead + (3, 3))


def matrix_to_quat(mat: np.ndarray) -> np.ndarray:
    """(..., 3, 3) matrices -> (..., 4) unit quaternions (wxyz, w >= 0)."""
    flat, lead = _flat(mat, (3, 3))
    q = quat_xyzw_to_wxyz(Rotation.from_matrix(flat).as_quat())
    q = np.where(q[:, :1] < 0, -q, q)
    return q.reshape(lead + (4,))


def axis_angle_to_quat(aa: np.ndarray) -> np.ndarray:
    """(..., 3) rotation vectors -> (..., 4) wxyz quaternions."""
    flat, lead = _flat(aa, 3)
    return quat_xyzw_to_wxyz(Rotation.from_rotvec(flat).as_quat()).reshape(lead + (4,))


def quat_to_axis_angle(q_wxyz: np.ndarray) -> np.ndarray:
    """(..., 4) wxyz quaternions -> (..., 3) rotation vectors."""
    flat, lead = _flat(q_wxyz, 4)
    return Rotation.from_quat(quat_wxyz_to_xyzw(flat)).as_rotvec().reshape(lead + (3,))


def orthonormalize(mat: np.ndarray) -> np.ndarray:
    """(..., 3, 3) nearly-rotation matrices -> the nearest rotation matrices (SVD projection)."""
    u, _, vt = np.linalg.svd(np.asarray(mat, dtype=np.float64))
    r = u @ vt
    det = np.linalg.det(r)
    u = u.copy()
    u[..., :, 2] *= np.sign(det)[..., None]
    return u @ vt


def rotation_angle_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(..., 3, 3) x2 -> (...,) geodesic angle (radians) between two rotation fields."""
    rel = np.swapaxes(a, -1, -2) @ b
    cos = (np.trace(rel, axis1=-2, axis2=-1) - 1.0) / 2.0
    return np.arccos(np.clip(cos, -1.0, 1.0))
