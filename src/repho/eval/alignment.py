"""Similarity alignment (Umeyama 1991) and VisTracker's per-window alignment protocol."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Similarity:
    """``x -> scale * rotation @ x + translation``."""

    scale: float
    """Isotropic scale (1 for a rigid transform)."""
    rotation: np.ndarray
    """(3, 3) rotation matrix (det +1)."""
    translation: np.ndarray
    """(3,) translation."""

    def apply(self, points: np.ndarray) -> np.ndarray:
        """(..., 3) points -> (..., 3) transformed points."""
        return self.scale * points @ self.rotation.T + self.translation


def umeyama(src: np.ndarray, dst: np.ndarray, with_scale: bool = True) -> Similarity:
    """Least-squares similarity mapping ``src`` (N, 3) onto corresponding ``dst`` (N, 3).

    Umeyama, "Least-squares estimation of transformation parameters between two point patterns",
    PAMI 1991, Eq. 40-42: with centred point sets, SVD of the cross-covariance ``U D V^T``,
    ``R = U S V^T`` (S fixes a reflection), ``c = tr(D S) / var(src)``, ``t = mu_dst - c R mu_src``.
    """
    src = np.asarray(src, dtype=np.float64)
    dst = np.asarray(dst, dtype=np.float64)
    mu_s, mu_d = src.mean(axis=0), dst.mean(axis=0)
    xs, xd = src - mu_s, dst - mu_d
    cov = xd.T @ xs / src.shape[0]
    u, d, vt = np.linalg.svd(cov)
    s = np.ones(3)
    if np.linalg.det(u) * np.linalg.det(vt) < 0:
        s[2] = -1.0
    rot = u @ np.diag(s) @ vt
    var_s = np.mean(np.sum(xs**2, axis=1))
    scale = float(np.sum(d * s) / var_s) if with_scale and var_s > 0 else 1.0
    return Similarity(scale=scale, rotation=rot, translation=mu_d - scale * rot @ mu_s)


def windows(num_frames: int, window: int) -> list[tuple[int, int]]:
    """``[start, stop)`` windows of ``window`` frames covering ``num_frames`` (last one may be shorter)."""
    return [(s, min(num_frames, s + window)) for s in range(0, num_frames, window)]


def align_windows(
    pred_points: list[np.ndarray], gt_points: list[np.ndarray], frames: np.ndarray, window: int
) -> list[Similarity]:
    """One similarity per ``window``-frame window, fitted on all corresponding points of its frames.

    VisTracker protocol (FORMATS.md): human and object vertices of every frame in the window are
    stacked and one Umeyama similarity maps the prediction onto the ground truth. ``pred_points`` /
    ``gt_points`` are per-part arrays (T, N_k, 3) with corresponding points; ``frames`` (F,) are the
    frame indices to use (e.g. the successful frames). Returns one Similarity per frame in ``frames``
    (frames of the same window share one).
    """
    frames = np.asarray(frames, dtype=np.int64)
    out: list[Similarity] = []
    if frames.size == 0:
        return out
    window_of = frames // window
    for w in np.unique(window_of):
        sel = frames[window_of == w]
        src = np.concatenate([p[sel].reshape(-1, 3) for p in pred_points])
        dst = np.concatenate([g[sel].reshape(-1, 3) for g in gt_points])
        sim = umeyama(src, dst)
        out.extend([sim] * sel.size)
    return out
