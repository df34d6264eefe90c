"""Crossing where a direction is stuck: the opponent's states as its targets from a seam frame on.

Alg. 3 lines 68-69 hand a direction the opponent's states as tracking targets where the opponent
travelled more than n2 = 60 frames beyond what the direction's own rollouts hold there. Over 2000
epochs on clips of several hundred frames that is how a noisy stretch that stops the forward
policy gets crossed. A search recovery has one or two epochs on clips of 126-268 frames: a
forward search stuck at frame F and a backward search from the last frame T-1 that went past F
down to G < F meet, but line 68 writes there only when T-1-F > 60, so on the benchmark's
plastic box 001 (F = 99, T = 126) it never does and the backward states go unused.

With :attr:`~repho.recovery.config.SearchRecoveryConfig.cross_at_stuck` the recovery then joins
the two: over the frames both searches passed, the **seam** s is the frame where their bodies and
objects are closest (:func:`seam_frame`), and the stuck direction's targets after s (in its
direction of travel) become the opponent's states there. The direction's search is rewound to
before s and tracks the opponent's physical states from there: the same B_track write as line 69,
at the frames where the direction cannot go on, and chosen so the body it has at s is the one the
new targets start from.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Seam:
    """Where two searches' paths meet best."""

    frame: int
    """The seam frame s (a frame both paths hold)."""
    distance: float
    """Mean joint distance plus mean object-point distance between the two paths at s (m)."""
    overlap: int
    """Frames both paths hold."""


def path_distance(joints_a: np.ndarray, points_a: np.ndarray, joints_b: np.ndarray,
                  points_b: np.ndarray) -> np.ndarray:
    """(n,) per frame: the mean distance between corresponding joints plus the mean distance
    between corresponding object points (m). Inputs (n, J, 3) and (n, P, 3)."""
    joints = np.linalg.norm(np.asarray(joints_a) - np.asarray(joints_b), axis=-1).mean(axis=-1)
    points = np.linalg.norm(np.asarray(points_a) - np.asarray(points_b), axis=-1).mean(axis=-1)
    return joints + points


def seam_frame(frames_a: np.ndarray, joints_a: np.ndarray, points_a: np.ndarray,
               frames_b: np.ndarray, joints_b: np.ndarray, points_b: np.ndarray) -> Seam | None:
    """The frame both paths hold where :func:`path_distance` is smallest (ties: the frame that
    comes last in path a's direction of travel, so the stuck search keeps most of its own path);
    None when they hold no frame in common. ``frames_*`` (n,) in each path's order, the other
    arrays per frame in the same order."""
    frames_a, frames_b = np.asarray(frames_a, dtype=np.int64), np.asarray(frames_b, dtype=np.int64)
    common, ia, ib = np.intersect1d(frames_a, frames_b, return_indices=True)
    if len(common) == 0:
        return None
    dist = path_distance(joints_a[ia], points_a[ia], joints_b[ib], points_b[ib])
    # order the common frames as path a travels them, and take the last of the smallest
    along = np.argsort(ia, kind="stable")
    dist_along = dist[along]
    k = len(dist_along) - 1 - int(np.argmin(dist_along[::-1]))
    return Seam(frame=int(common[along][k]), distance=float(dist_along[k]), overlap=len(common))


def frames_after(seam: int, direction: int, num_frames: int) -> np.ndarray:
    """The frames after ``seam`` in ``direction``'s travel: seam+1..T-1 forward, 0..seam-1 backward."""
    if direction > 0:
        return np.arange(seam + 1, num_frames, dtype=np.int64)
    return np.arange(0, seam, dtype=np.int64)
