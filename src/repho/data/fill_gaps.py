"""Fill frames without a reconstruction (``valid`` False) by interpolation between valid neighbours.

Positions are interpolated linearly, rotations by slerp between the nearest valid frames before
and after; frames before the first (after the last) valid frame copy it. The frames stay marked
invalid in the sequence (``HOISequence.valid``) so evaluation can leave them out.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from repho.errors import RephoError


def _neighbours(valid: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For every frame: previous valid index, next valid index, blend weight of the next one."""
    idx = np.flatnonzero(valid)
    t = np.arange(valid.size)
    pos = np.searchsorted(idx, t, side="right") - 1
    prev = idx[np.clip(pos, 0, idx.size - 1)]
    nxt = idx[np.clip(pos + 1, 0, idx.size - 1)]
    prev = np.where(t < idx[0], idx[0], prev)
    nxt = np.where(valid, t, np.where(t > idx[-1], idx[-1], nxt))
    prev = np.where(valid, t, prev)
    span = np.maximum(nxt - prev, 1)
    w = np.where(nxt == prev, 0.0, (t - prev) / span)
    return prev, nxt, w


def fill_positions(x: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """(T, ...) values -> copy with invalid frames linearly interpolated."""
    prev, nxt, w = _neighbours(valid)
    shape = (-1,) + (1,) * (x.ndim - 1)
    return x[prev] * (1 - w.reshape(shape)) + x[nxt] * w.reshape(shape)


def slerp_matrices(r0: np.ndarray, r1: np.ndarray, w: np.ndarray) -> np.ndarray:
    """(N, 3, 3) x2, (N,) weights -> (N, 3, 3) spherical interpolation (shortest arc)."""
    q0 = Rotation.from_matrix(r0).as_quat()
    q1 = Rotation.from_matrix(r1).as_quat()
    dot = np.sum(q0 * q1, axis=1)
    q1 = np.where(dot[:, None] < 0, -q1, q1)
    dot = np.clip(np.abs(dot), -1.0, 1.0)
    theta = np.arccos(dot)
    small = theta < 1e-6
    sin = np.where(small, 1.0, np.sin(theta))
    a = np.where(small, 1.0 - w, np.sin((1.0 - w) * theta) / sin)
    b = np.where(small, w, np.sin(w * theta) / sin)
    q = a[:, None] * q0 + b[:, None] * q1
    return Rotation.from_quat(q / np.linalg.norm(q, axis=1, keepdims=True)).as_matrix()


def fill_rotations(r: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """(T, ..., 3, 3) rotation matrices -> copy with invalid frames slerped."""
    prev, nxt, w = _neighbours(valid)
    flat = r.reshape(r.shape[0], -1, 3, 3)
    out = flat.copy()
    bad = np.flatnonzero(~valid)
    if bad.size:
        k = flat.shape[1]
        r0 = flat[prev[bad]].reshape(-1, 3, 3)
        r1 = flat[nxt[bad]].reshape(-1, 3, 3)
        out[bad] = slerp_matrices(r0, r1, np.repeat(w[bad], k)).reshape(bad.size, k, 3, 3)
    return out.reshape(r.shape)


def fill_axis_angles(aa: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """(T, ..., 3) axis-angle -> copy with invalid frames slerped."""
    from repho.data.rotations import axis_angle_to_matrix, matrix_to_axis_angle

    return matrix_to_axis_angle(fill_rotations(axis_angle_to_matrix(aa), valid))


def check_valid_mask(valid: np.ndarray, where: str) -> np.ndarray:
    """(T,) bool; RephoError if no frame at all is valid."""
    valid = np.asarray(valid, dtype=bool).reshape(-1)
    if not valid.any():
        raise RephoError(f"{where}: recon_exist: no frame has a reconstruction")
    return valid
