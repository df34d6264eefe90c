"""Early termination (training) = failure detection (evaluation), S.6, as pure torch functions.

S.6, following InterMimic: a rollout fails when (i) the object points deviate from their reference
by more than 0.5 m on average, (ii) a required hand-object contact is lost for more than 10
consecutive frames (hands only, S.6 note), (iii) the root is below 0.15 m, (iv) the joints are on
average more than 0.5 m from their reference. The reference is the kinematic reconstruction (or the
tracking target buffer in the recovery). Besides these, the env ends an episode at the end of the
sequence and on non-finite / exploding physics (:func:`physics_failed`; counted, never given to PPO).

The per-step functions take a batch axis first; :func:`first_failure` applies the very same
functions to a whole rollout (T frames as the batch axis), for ``repho replay`` and the evaluator.
"""

from __future__ import annotations

import numpy as np
import torch

from repho.task.config import TerminationConfig

RULES = ("object", "contact", "root_height", "joints")
"""Names of the S.6 rules (i)-(iv), in the paper's order; keys of every per-rule result."""


def mean_distance(sim: torch.Tensor, ref: torch.Tensor) -> torch.Tensor:
    """(B, N, 3) simulated and reference points -> (B,) their mean distance (what S.6 (i) and (iv)
    compare with a threshold)."""
    return torch.linalg.vector_norm(sim - ref, dim=-1).mean(dim=-1)


def object_points_failed(sim_points: torch.Tensor, ref_points: torch.Tensor, threshold: float) -> torch.Tensor:
    """S.6 (i). (B, P, 3) simulated and reference object points -> (B,) bool, mean distance > threshold."""
    return mean_distance(sim_points, ref_points) > threshold


def contact_loss_update(
    counter: torch.Tensor, required: torch.Tensor, in_contact: torch.Tensor
) -> torch.Tensor:
    """S.6 (ii) bookkeeping. Per hand: frames in a row a required contact has been missing.

    Args:
        counter: (B, 2) int, counts after the previous frame (0 after a reset).
        required: (B, 2) bool, reference hand contact labels (left, right) of this frame.
        in_contact: (B, 2) bool, simulated hand contact of this frame.

    Returns:
        (B, 2) int: counter + 1 where required and missing, else 0.
    """
    missing = required & ~in_contact
    return torch.where(missing, counter + 1, torch.zeros_like(counter))


def contact_lost(counter: torch.Tensor, max_frames: int) -> torch.Tensor:
    """S.6 (ii). (B, 2) counters -> (B,) bool, a hand missed its required contact > max_frames frames."""
    return (counter > max_frames).any(dim=-1)


def root_too_low(root_height: torch.Tensor, threshold: float) -> torch.Tensor:
    """S.6 (iii). (B,) root (pelvis) height -> (B,) bool, below threshold."""
    return root_height < threshold


def joints_failed(sim_joints: torch.Tensor, ref_joints: torch.Tensor, threshold: float) -> torch.Tensor:
    """S.6 (iv). (B, 52, 3) simulated and reference joints -> (B,) bool, mean distance > threshold."""
    return mean_distance(sim_joints, ref_joints) > threshold


def physics_failed(
    finite: torch.Tensor, body_linvel: torch.Tensor, body_angvel: torch.Tensor, max_speed: float
) -> torch.Tensor:
    """Non-finite guard (ours). (B,) sim finite flag, (B, 52, 3) x2 velocities -> (B,) bool.

    True where the simulator flagged the env, a velocity is NaN/Inf, or a body moves faster than
    ``max_speed`` (m/s or rad/s).
    """
    speed = torch.maximum(
        torch.linalg.vector_norm(body_linvel, dim=-1).amax(dim=-1),
        torch.linalg.vector_norm(body_angvel, dim=-1).amax(dim=-1),
    )
    return ~finite | ~torch.isfinite(speed) | (speed > max_speed)


def step_failures(
    sim_joints: torch.Tensor,
    ref_joints: torch.Tensor,
    sim_object_points: torch.Tensor,
    ref_object_points: torch.Tensor,
    contact_counter: torch.Tensor,
    root_height: torch.Tensor,
    cfg: TerminationConfig,
) -> dict[str, torch.Tensor]:
    """All four S.6 rules for one step. Returns rule name -> (B,) bool (all False when disabled)."""
    if not cfg.enabled:
        return _no_failures(root_height)
    return failures_from_distances(mean_distance(sim_joints, ref_joints),
                                   mean_distance(sim_object_points, ref_object_points),
                                   contact_counter, root_height, cfg)


def _no_failures(like: torch.Tensor) -> dict[str, torch.Tensor]:
    off = torch.zeros(like.shape[0], dtype=torch.bool, device=like.device)
    return {rule: off for rule in RULES}


def failures_from_distances(
    joints_distance: torch.Tensor,
    object_distance: torch.Tensor,
    contact_counter: torch.Tensor,
    root_height: torch.Tensor,
    cfg: TerminationConfig,
) -> dict[str, torch.Tensor]:
    """:func:`step_failures` from the (B,) mean distances (:func:`mean_distance`) of the joints
    (iv) and the object points (i), for a caller that needs those distances too."""
    if not cfg.enabled:
        return _no_failures(root_height)
    return {
        "object": object_distance > cfg.object_points_threshold,
        "contact": contact_lost(contact_counter, cfg.contact_loss_frames),
        "root_height": root_too_low(root_height, cfg.root_height_threshold),
        "joints": joints_distance > cfg.joints_threshold,
    }


def _as_tensor(x: np.ndarray | torch.Tensor) -> torch.Tensor:
    return x.detach().cpu() if isinstance(x, torch.Tensor) else torch.as_tensor(np.asarray(x))


def _first(flags: torch.Tensor) -> int | None:
    hits = torch.nonzero(flags).flatten()
    return int(hits[0]) if hits.numel() else None


def first_failure(
    sim_joints: np.ndarray | torch.Tensor,
    ref_joints: np.ndarray | torch.Tensor,
    sim_object_points: np.ndarray | torch.Tensor,
    ref_object_points: np.ndarray | torch.Tensor,
    hand_contact: np.ndarray | torch.Tensor,
    ref_hand_contact: np.ndarray | torch.Tensor,
    root_height: np.ndarray | torch.Tensor,
    cfg: TerminationConfig,
) -> dict[str, int | None]:
    """First frame at which each S.6 rule fires over a whole rollout (None: never).

    All inputs are indexed by rollout step 0..T-1 (the caller orders a backward rollout by step):

    Args:
        sim_joints, ref_joints: (T, 52, 3) simulated and reference joint positions.
        sim_object_points, ref_object_points: (T, P, 3) object points (same P points of the object).
        hand_contact: (T, 2) bool simulated hand contact (left, right).
        ref_hand_contact: (T, 2) bool reference hand contact labels.
        root_height: (T,) simulated root (pelvis) height.
        cfg: the thresholds (``cfg.enabled`` is ignored: evaluation always applies the rules).

    Returns:
        {"object", "contact", "root_height", "joints"} -> step index or None. The earliest non-None
        value is the failure frame of the rollout (:func:`earliest_failure`).
    """
    sj, rj = _as_tensor(sim_joints).double(), _as_tensor(ref_joints).double()
    so, ro = _as_tensor(sim_object_points).double(), _as_tensor(ref_object_points).double()
    hc, rc = _as_tensor(hand_contact).bool(), _as_tensor(ref_hand_contact).bool()
    rh = _as_tensor(root_height).double()
    counters = torch.zeros((1, 2), dtype=torch.int64)
    lost = torch.zeros(rh.shape[0], dtype=torch.bool)
    for t in range(rh.shape[0]):
        counters = contact_loss_update(counters, rc[t : t + 1], hc[t : t + 1])
        lost[t] = contact_lost(counters, cfg.contact_loss_frames)[0]
    return {
        "object": _first(object_points_failed(so, ro, cfg.object_points_threshold)),
        "contact": _first(lost),
        "root_height": _first(root_too_low(rh, cfg.root_height_threshold)),
        "joints": _first(joints_failed(sj, rj, cfg.joints_threshold)),
    }


def earliest_failure(failures: dict[str, int | None]) -> int | None:
    """The first step any rule fired, from :func:`first_failure`'s result (None: the rollout succeeded)."""
    hits = [t for t in failures.values() if t is not None]
    return min(hits) if hits else None
