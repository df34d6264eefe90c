"""Fill frames without a reconstruction (``valid`` False) by interpolation between valid neighbours.

Positions are interpolated linearly, rotations by slerp between the nearest valid frames before
and after; frames before the first (after the last) valid frame copy it. The frames stay marked
invalid in the sequence (``HOISequence.valid``) so evaluation can leave them out.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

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


def fill_rotations(r: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """(T, ..., 3, 3) rotation matrices -> copy with invalid frames slerped."""
    prev, nxt, w = _neighbours(valid)
    lead = r.shape[1:-2]
    flat = r.reshape(r.shape[0], -1, 3, 3)
    out = flat.copy()
    for t in np.flatnonzero(~valid):
        for k in range(flat.shape[1]):
            pair = Rotation.from_matrix(np.stack([flat[prev[t], k], flat[nxt[t], k]]))
            out[t, k] = Slerp([0.0, 1.0], pair)([w[t]]).as_matrix()[0]
    return out.reshape((r.shape[0],) + lead + (3, 3))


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
