"""3D accuracy against the ground truth (VisTracker protocol, FORMATS.md), as pure numpy functions.

Chamfer distances in cm on surface samples after one similarity per window (``eval/alignment.py``);
MPJPE, object position / rotation error and acceleration error on the same aligned frames.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from repho.eval.alignment import Similarity

CM = 100.0
"""Metres -> centimetres."""


def chamfer(a: np.ndarray, b: np.ndarray) -> float:
    """Chamfer distance between point sets a (N, 3) and b (M, 3): mean of the two directed means.

    ``0.5 * (mean_a min_b |a - b| + mean_b min_a |a - b|)`` (L2 distances, not squared; same units).
    """
    d_ab, _ = cKDTree(b).query(a)
    d_ba, _ = cKDTree(a).query(b)
    return float(0.5 * (d_ab.mean() + d_ba.mean()))


def aligned_chamfer(pred: np.ndarray, gt: np.ndarray, sims: list[Similarity]) -> np.ndarray:
    """(F,) Chamfer per frame of pred (F, N, 3) mapped by its frame's similarity vs gt (F, M, 3)."""
    return np.array([chamfer(s.apply(p), g) for p, g, s in zip(pred, gt, sims)])


def apply_per_frame(points: np.ndarray, sims: list[Similarity]) -> np.ndarray:
    """(F, N, 3) points with each frame mapped by its own similarity."""
    return np.stack([s.apply(p) for p, s in zip(points, sims)])


def mpjpe(pred_joints: np.ndarray, gt_joints: np.ndarray) -> np.ndarray:
    """(F,) mean per-joint position error of (F, J, 3) joint sets (same units as input)."""
    return np.linalg.norm(pred_joints - gt_joints, axis=-1).mean(axis=-1)


def object_position_error(pred_pos: np.ndarray, gt_pos: np.ndarray) -> np.ndarray:
    """(F,) distance between object positions (F, 3)."""
    return np.linalg.norm(pred_pos - gt_pos, axis=-1)


def object_rotation_error(pred_rot: np.ndarray, gt_rot: np.ndarray, sims: list[Similarity] | None = None) -> np.ndarray:
    """(F,) geodesic angle (radians) between object rotations (F, 3, 3), pred first rotated by its similarity.

    The angle of ``pred^T gt`` from its rotation vector (accurate near 0, unlike arccos of the trace).
    """
    if sims is not None:
        pred_rot = np.stack([s.rotation @ r for r, s in zip(pred_rot, sims)])
    rel = np.swapaxes(pred_rot, -1, -2) @ gt_rot
    return Rotation.from_matrix(rel.reshape(-1, 3, 3)).magnitude().reshape(rel.shape[:-2])


def acceleration(points: np.ndarray, fps: float) -> np.ndarray:
    """(T-2, ...) second finite difference of (T, ..., 3) positions, times fps^2 (units / s^2)."""
    return (points[2:] - 2 * points[1:-1] + points[:-2]) * fps**2


def acceleration_error(pred: np.ndarray, gt: np.ndarray, fps: float, frames: np.ndarray) -> np.ndarray:
    """(K,) mean per-point acceleration error norm at the frames t where t-1, t, t+1 are in ``frames``.

    ``pred`` and ``gt`` are (T, J, 3); the result is in units / s^2 (e.g. m/s^2 for metres).
    """
    frames = np.asarray(frames, dtype=np.int64)
    mask = np.zeros(pred.shape[0], dtype=bool)
    mask[frames] = True
    centre = np.flatnonzero(mask[1:-1] & mask[:-2] & mask[2:])
    if centre.size == 0:
        return np.zeros(0)
    diff = acceleration(pred, fps) - acceleration(gt, fps)
    return np.linalg.norm(diff[centre], axis=-1).mean(axis=-1)
