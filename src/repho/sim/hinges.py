"""Joint rotation <-> three sequential hinge angles (intrinsic XYZ), continuous over a sequence.

The humanoid has three hinges per joint about the joint's local x, y, z axes, applied in that
order, so a joint's local rotation is ``R = Rx(q_x) @ Ry(q_y) @ Rz(q_z)`` (docs/architecture.md,
assets -> Scene). SMPL-H / InterAct store each joint's local rotation as an axis-angle vector
(S.1: "the humanoid's DoF states are obtained directly from the SMPL-H body pose"), so turning a
reference into PD targets needs the decomposition of ``R`` into ``(q_x, q_y, q_z)``.

Every rotation has two decompositions, ``(a, b, c)`` and ``(a + pi, pi - b, c + pi)`` (plus 2 pi
wraps of each angle), and at ``b = +-pi/2`` (gimbal lock) only ``a + c`` (or ``c - a``) is defined.
A per-frame decomposition therefore jumps by pi or 2 pi where a joint passes near the singularity
or wraps past +-pi. :func:`continuous_hinge_angles` instead picks, per frame, the branch and the
2 pi wraps closest to the previous frame, and at an exact singularity keeps ``q_x`` of the
previous frame; the result may leave ``(-pi, pi]`` (hinges must not be limited to it).
"""

from __future__ import annotations

import numpy as np

from repho.data.rotations import axis_angle_to_matrix, matrix_to_axis_angle

SINGULAR_COS = 1e-9
"""``|cos q_y|`` below which a rotation counts as exactly singular (q_x, q_z not separable)."""

TWO_PI = 2.0 * np.pi


def hinge_matrix(angles: np.ndarray) -> np.ndarray:
    """(..., 3) hinge angles (q_x, q_y, q_z) -> (..., 3, 3) rotation ``Rx(q_x) @ Ry(q_y) @ Rz(q_z)``."""
    angles = np.asarray(angles, dtype=np.float64)
    ca, cb, cc = np.cos(angles[..., 0]), np.cos(angles[..., 1]), np.cos(angles[..., 2])
    sa, sb, sc = np.sin(angles[..., 0]), np.sin(angles[..., 1]), np.sin(angles[..., 2])
    out = np.empty(angles.shape[:-1] + (3, 3))
    out[..., 0, 0] = cb * cc
    out[..., 0, 1] = -cb * sc
    out[..., 0, 2] = sb
    out[..., 1, 0] = sa * sb * cc + ca * sc
    out[..., 1, 1] = -sa * sb * sc + ca * cc
    out[..., 1, 2] = -sa * cb
    out[..., 2, 0] = -ca * sb * cc + sa * sc
    out[..., 2, 1] = ca * sb * sc + sa * cc
    out[..., 2, 2] = ca * cb
    return out


def principal_hinge_angles(mat: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotations -> (..., 3) the decomposition with ``q_y`` in [-pi/2, pi/2].

    At an exact singularity ``q_x`` is set to 0 and ``q_z`` carries the whole free angle.
    """
    mat = np.asarray(mat, dtype=np.float64)
    cb = np.hypot(mat[..., 0, 0], mat[..., 0, 1])
    b = np.arctan2(mat[..., 0, 2], cb)
    singular = cb < SINGULAR_COS
    a = np.where(singular, 0.0, np.arctan2(-mat[..., 1, 2], mat[..., 2, 2]))
    c = np.where(singular, np.arctan2(mat[..., 1, 0], mat[..., 1, 1]), np.arctan2(-mat[..., 0, 1], mat[..., 0, 0]))
    return np.stack([a, b, c], axis=-1)


def _wrap_near(x: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """``x + 2 pi k`` closest to ``ref`` (elementwise)."""
    return x - TWO_PI * np.round((x - ref) / TWO_PI)


def _wrap_pi(x: np.ndarray) -> np.ndarray:
    """Wrap into (-pi, pi]."""
    return -_wrap_near(-x, 0.0)


def _singular_solution(mat: np.ndarray, prev: np.ndarray) -> np.ndarray:
    """At ``q_y = +-pi/2`` keep ``q_x`` of ``prev`` and solve ``q_z`` (both branches coincide).

    With ``sin q_y = +1``: ``R[1,0] = sin(a + c)``, ``R[1,1] = cos(a + c)``;
    with ``sin q_y = -1``: ``R[1,0] = sin(c - a)``, ``R[1,1] = cos(c - a)``.
    """
    s = np.sign(mat[..., 0, 2])
    a = prev[..., 0]
    b = _wrap_near(s * np.pi / 2, prev[..., 1])
    free = np.arctan2(mat[..., 1, 0], mat[..., 1, 1])
    c = _wrap_near(free - s * a, prev[..., 2])
    return np.stack([a, b, c], axis=-1)


def nearest_hinge_angles(mat: np.ndarray, prev: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotations -> (..., 3) the decomposition closest to ``prev`` (..., 3).

    Both branches are wrapped (2 pi per angle) towards ``prev``; the one with the smaller squared
    distance wins. Exact singularities keep ``prev``'s ``q_x``.
    """
    mat = np.asarray(mat, dtype=np.float64)
    p = principal_hinge_angles(mat)
    alt = p + np.array([np.pi, 0.0, np.pi])
    alt[..., 1] = np.pi - p[..., 1]
    p = _wrap_near(p, prev)
    alt = _wrap_near(alt, prev)
    d_p = np.sum((p - prev) ** 2, axis=-1)
    d_alt = np.sum((alt - prev) ** 2, axis=-1)
    out = np.where((d_alt < d_p)[..., None], alt, p)
    cb = np.hypot(mat[..., 0, 0], mat[..., 0, 1])
    singular = cb < SINGULAR_COS
    if np.any(singular):
        out = np.where(singular[..., None], _singular_solution(mat, prev), out)
    return out


def smallest_hinge_angles(mat: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotations -> (..., 3) the branch with the smaller norm, each angle in (-pi, pi]."""
    p = principal_hinge_angles(mat)
    alt = _wrap_pi(p + np.array([np.pi, 0.0, np.pi]))
    alt[..., 1] = _wrap_pi(np.pi - p[..., 1])
    use_alt = np.sum(alt**2, axis=-1) < np.sum(p**2, axis=-1)
    return np.where(use_alt[..., None], alt, p)


def continuous_hinge_angles(mat: np.ndarray, first: np.ndarray | None = None) -> np.ndarray:
    """(T, ..., 3, 3) rotations over time -> (T, ..., 3) hinge angles without jumps.

    Frame 0 takes the decomposition nearest ``first`` (..., 3) when given (e.g. the current
    simulator hinges), else the smaller-norm branch; every later frame takes the decomposition
    nearest the previous frame's (:func:`nearest_hinge_angles`).
    """
    mat = np.asarray(mat, dtype=np.float64)
    out = np.empty(mat.shape[:-2] + (3,))
    out[0] = smallest_hinge_angles(mat[0]) if first is None else nearest_hinge_angles(mat[0], first)
    for t in range(1, mat.shape[0]):
        out[t] = nearest_hinge_angles(mat[t], out[t - 1])
    return out


def hinge_angles_from_axis_angle(aa: np.ndarray, first: np.ndarray | None = None) -> np.ndarray:
    """(T, J, 3) local axis-angle per joint over time -> (T, J, 3) continuous hinge angles."""
    return continuous_hinge_angles(axis_angle_to_matrix(aa), first)


def axis_angle_from_hinge_angles(angles: np.ndarray) -> np.ndarray:
    """(..., 3) hinge angles -> (..., 3) axis-angle of ``Rx @ Ry @ Rz`` (angle in [0, pi])."""
    return matrix_to_axis_angle(hinge_matrix(angles))
