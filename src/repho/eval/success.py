"""Success of a tracked sequence (S.6): per-frame success mask, segments, SR-F and SR-B.

The failure rules are the task's (:func:`repho.task.terminations.first_failure`), measured against
the kinematic input (never the ground truth). A sequence may be made of several simulated pieces
(the recovery's output, with kinematic fallback between them): each maximal run of simulated frames
is one rollout, successful up to its first failure; fallback frames are failures.
"""

from __future__ import annotations

import numpy as np

from repho.task.config import TerminationConfig
from repho.task.terminations import earliest_failure, first_failure


def runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Maximal runs of True in a (T,) bool mask as ``[start, stop)`` pairs."""
    padded = np.concatenate([[False], np.asarray(mask, dtype=bool), [False]])
    edges = np.flatnonzero(padded[1:] != padded[:-1])
    return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2])]


def segments(mask: np.ndarray) -> list[tuple[int, int]]:
    """Successful segments as (start frame, end frame) with the end inclusive, as in Table S.5."""
    return [(a, b - 1) for a, b in runs(mask)]


def success_mask(
    sim_joints: np.ndarray,
    ref_joints: np.ndarray,
    sim_object_points: np.ndarray,
    ref_object_points: np.ndarray,
    hand_contact: np.ndarray,
    ref_hand_contact: np.ndarray,
    root_height: np.ndarray,
    simulated: np.ndarray | None,
    cfg: TerminationConfig,
) -> tuple[np.ndarray, list[dict[str, int | None]]]:
    """(T,) bool per-frame success and, per rollout piece, the first frame each S.6 rule fired.

    Shapes as in :func:`repho.task.terminations.first_failure`; ``simulated`` (T,) bool marks the
    frames produced by simulation (None: all of them). The rule frames returned are absolute frame
    indices. A frame succeeds when it is simulated and comes before its piece's first failure.
    """
    t = root_height.shape[0]
    sim = np.ones(t, dtype=bool) if simulated is None else np.asarray(simulated, dtype=bool)
    mask = np.zeros(t, dtype=bool)
    reports = []
    for a, b in runs(sim):
        fired = first_failure(
            sim_joints[a:b], ref_joints[a:b], sim_object_points[a:b], ref_object_points[a:b],
            hand_contact[a:b], ref_hand_contact[a:b], root_height[a:b], cfg,
        )
        stop = earliest_failure(fired)
        mask[a: b if stop is None else a + stop] = True
        reports.append({rule: (None if f is None else a + f) for rule, f in fired.items()})
    return mask, reports


def sr_f(masks: list[np.ndarray]) -> float:
    """SR-F (%): successful frames over all frames of all sequences."""
    total = sum(m.size for m in masks)
    return 100.0 * sum(int(m.sum()) for m in masks) / total if total else 0.0


def sr_b(masks: list[np.ndarray]) -> float:
    """SR-B (%): sequences tracked successfully end to end."""
    return 100.0 * sum(bool(m.all()) for m in masks) / len(masks) if masks else 0.0
