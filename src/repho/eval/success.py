"""Success of a tracked sequence (S.6): per-frame success mask, segments, SR-F, SR-B and coverage.

The failure rules are the task's (:func:`repho.task.terminations.first_failure`), measured against
the kinematic input (never the ground truth). A sequence may be made of several simulated pieces
(the recovery's output, with kinematic fallback between them): each maximal run of simulated frames
is one rollout, successful up to its first failure; fallback frames are failures.

Which frames SR-F counts. S.6: "We report the successful frames on BEHAVE and InterCap dataset in
Table S.5 for the comparison of our method with VisTracker"; Table S.5: "Successful frames of our
method on BEHAVE and InterCap dataset. These frames are used for the evaluation reported in Table 1
of the main manuscript." Table S.5 gives each sequence exactly one (Start Frame, End Frame) pair,
and four of them start after frame 0 (BEHAVE suitcase 2-179, trashbin 10-169; InterCap 10 obj06
Seg_0 50-290, Seg_1 60-309), so the paper scores one successful segment per sequence, not
necessarily from frame 0. We take that segment to be the longest run of successful frames (the
earliest one on a tie): :func:`counted_segment`. SR-F is its length over all frames
(:func:`sr_f`); SR-B counts the sequences it covers entirely (:func:`sr_b`). Successful frames
outside it (other pieces of a multi-piece result) are reported separately as :func:`coverage`.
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


def counted_segment(mask: np.ndarray) -> tuple[int, int] | None:
    """The one successful segment a sequence is scored by (SR-F, Table S.5), as ``[start, stop)``.

    It is the longest maximal run of True in the (T,) bool success ``mask``, the earliest of the
    longest on a tie; None when no frame succeeded.
    """
    best = None
    for a, b in runs(mask):
        if best is None or b - a > best[1] - best[0]:
            best = (a, b)
    return best


def segment_mask(mask: np.ndarray) -> np.ndarray:
    """(T,) bool: True on the frames of :func:`counted_segment` of the (T,) bool ``mask`` only."""
    mask = np.asarray(mask, dtype=bool)
    out = np.zeros(mask.shape, dtype=bool)
    seg = counted_segment(mask)
    if seg is not None:
        out[seg[0]:seg[1]] = True
    return out


def intersection(mask_a: np.ndarray, mask_b: np.ndarray) -> np.ndarray:
    """(T,) bool frames inside the counted segments of both success masks (Table S.6: the frames
    where our method and InterMimic both succeed, scored in Table 2). Empty or one run."""
    return segment_mask(mask_a) & segment_mask(mask_b)


def sr_f(masks: list[np.ndarray]) -> float:
    """SR-F (%) as the paper reports it: frames of each sequence's counted segment
    (:func:`counted_segment`) over all frames of all sequences."""
    total = sum(np.size(m) for m in masks)
    return 100.0 * sum(int(segment_mask(m).sum()) for m in masks) / total if total else 0.0


def coverage(masks: list[np.ndarray]) -> float:
    """Coverage (%): successful frames in any simulated piece over all frames of all sequences
    (several pieces with kinematic fallback between them all count; not a paper metric)."""
    total = sum(np.size(m) for m in masks)
    return 100.0 * sum(int(np.sum(m)) for m in masks) / total if total else 0.0


def sr_b(masks: list[np.ndarray]) -> float:
    """SR-B (%): sequences whose counted segment covers every frame (tracked end to end)."""
    return 100.0 * sum(bool(np.all(m)) for m in masks) / len(masks) if masks else 0.0
