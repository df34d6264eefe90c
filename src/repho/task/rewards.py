"""The reward of S.2 (Eq. 1-15) as pure torch functions, batched over E envs.

Measurement choices (the paper writes ||x - x_hat||^2 without saying how rotations are measured):
- theta (Eq. 2, 5) is the **world orientation** of each of the 52 bodies (object: its orientation);
  the error of one body is the squared geodesic angle (radians^2) of the relative rotation
  R_hat^T R. World orientations, as InterMimic's body-rotation reward, so a root error counts once.
- Per-joint errors (Eq. 2, 3, 11) are reduced over the 52 joints by ``RewardConfig.joint_reduction``:
  ``mean`` (default, InterMimic's convention for which the Table S.2 weights were tuned) or ``sum``.
  A position error of one joint is its squared Euclidean distance (sum over x, y, z).
- c_t (Eq. 9) is binary: a hand's contact-force sensor above ``TaskConfig.contact_force_threshold``.
- Eq. 10 averages the squared distance over the defined contact-point pairs of the hands whose
  reference label is 1; without any such pair E^cp = 0 (the term is "considered only when the
  contact points have been updated").
- Eq. 12-14: a_h = finite-difference hinge accelerations (153 dofs) summed in absolute value;
  a_o = the object's linear acceleration (its norm); f = the largest contact force on a human body.
"""

from __future__ import annotations

import torch

from repho.task.config import ErrorReduction, RewardConfig
from repho.task.torch_rotations import quat_angle

TERMS = ("h", "o", "c", "d", "e")
"""Names of the five reward terms r^h, r^o, r^c, r^d, r^e, in the order of ``sum_weights``."""


def _reduce(per_joint: torch.Tensor, reduction: ErrorReduction) -> torch.Tensor:
    return per_joint.mean(dim=-1) if reduction == "mean" else per_joint.sum(dim=-1)


def body_rotation_error(body_quat: torch.Tensor, ref_body_quat: torch.Tensor, reduction: ErrorReduction) -> torch.Tensor:
    """Eq. 2. (E, 52, 4) x2 wxyz -> (E,) reduced squared geodesic angle per body."""
    return _reduce(quat_angle(body_quat, ref_body_quat) ** 2, reduction)


def body_position_error(body_pos: torch.Tensor, ref_body_pos: torch.Tensor, reduction: ErrorReduction) -> torch.Tensor:
    """Eq. 3. (E, 52, 3) x2 -> (E,) reduced squared distance per body."""
    return _reduce(((body_pos - ref_body_pos) ** 2).sum(dim=-1), reduction)


def human_reward(e_theta: torch.Tensor, e_p: torch.Tensor, cfg: RewardConfig) -> torch.Tensor:
    """Eq. 1. r^h = exp(-lambda_theta^h E_theta^h - lambda_p^h E_p^h)."""
    return torch.exp(-cfg.w_theta_h * e_theta - cfg.w_p_h * e_p)


def object_errors(
    obj_quat: torch.Tensor, ref_obj_quat: torch.Tensor, obj_pos: torch.Tensor, ref_obj_pos: torch.Tensor,
    obj_linvel: torch.Tensor, ref_obj_linvel: torch.Tensor,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Eq. 5-7. (E,4), (E,3), (E,3) pairs -> E_theta^o, E_p^o, E_pdot^o, each (E,)."""
    e_theta = quat_angle(obj_quat, ref_obj_quat) ** 2
    e_p = ((obj_pos - ref_obj_pos) ** 2).sum(dim=-1)
    e_pdot = ((obj_linvel - ref_obj_linvel) ** 2).sum(dim=-1)
    return e_theta, e_p, e_pdot


def object_reward(e_theta: torch.Tensor, e_p: torch.Tensor, e_pdot: torch.Tensor, cfg: RewardConfig) -> torch.Tensor:
    """Eq. 4. r^o = exp(-lambda_theta^o E_theta^o - lambda_p^o E_p^o - lambda_pdot^o E_pdot^o)."""
    return torch.exp(-cfg.w_theta_o * e_theta - cfg.w_p_o * e_p - cfg.w_pdot_o * e_pdot)


def hand_contact_error(in_contact: torch.Tensor, ref_contact: torch.Tensor) -> torch.Tensor:
    """Eq. 9. (E, 2) bool simulated and reference (left, right) -> (E,) sum_h |c_h - c_hat_h| c_hat_h.

    Only hands whose reference label is 1 count: a missing required contact costs 1 per hand; an
    extra contact where the label is 0 costs nothing (the label masks the error, Eq. 9).
    """
    c, c_hat = in_contact.float(), ref_contact.float()
    return ((c - c_hat).abs() * c_hat).sum(dim=-1)


def contact_point_error(
    hand_joints: torch.Tensor, paired_points: torch.Tensor, contact_points: torch.Tensor, ref_contact: torch.Tensor
) -> torch.Tensor:
    """Eq. 10. E^cp = mean over defined pairs of ||p^ch - p^co||^2, masked by the hand labels.

    Args:
        hand_joints: (E, 32, 3) simulated left-hand (16) then right-hand (16) joint positions
            (:data:`repho.data.skeleton.LEFT_HAND` then ``RIGHT_HAND``).
        paired_points: (E, 32, 3) simulated world position of the object point paired with each
            hand joint (any value where there is no pair).
        contact_points: (E, 32) int, index of that object point, -1 for no pair.
        ref_contact: (E, 2) bool reference hand labels; pairs of a hand labelled 0 are ignored.

    Returns:
        (E,) error; 0 where no pair is defined (so the factor of Eq. 8 is 1).
    """
    per_joint = ((hand_joints - paired_points) ** 2).sum(dim=-1)
    hand_on = ref_contact.repeat_interleave(hand_joints.shape[1] // 2, dim=1)
    valid = ((contact_points >= 0) & hand_on).float()
    count = valid.sum(dim=-1)
    return (per_joint * valid).sum(dim=-1) / count.clamp_min(1.0)


def contact_reward(e_c: torch.Tensor, e_cp: torch.Tensor, cfg: RewardConfig) -> torch.Tensor:
    """Eq. 8. r^c = exp(-lambda_c E_c) exp(-lambda^cp E^cp)."""
    return torch.exp(-cfg.w_c * e_c) * torch.exp(-cfg.w_cp * e_cp)


def joint_object_distance(joints: torch.Tensor, object_points: torch.Tensor) -> torch.Tensor:
    """d_t of Eq. 11. (E, J, 3) joints and (E, P, 3) object points -> (E, J) minimum distance.

    Computed as min_p |x - y_p|^2 = |x|^2 + min_p (|y_p|^2 - 2 x.y_p), the bracket as one batched
    matmul of augmented vectors [-2x, 1] . [y_p, |y_p|^2], and a square root of the (E, J) minima
    only (3x faster than ``cdist`` then ``amin``). Coordinates are taken relative to the points'
    centroid, so float32 cancellation stays far below a millimetre for joints near the object.
    """
    center = object_points.mean(dim=1, keepdim=True)
    x, y = joints - center, object_points - center
    xa = torch.cat([-2.0 * x, torch.ones_like(x[..., :1])], dim=-1)
    ya = torch.cat([y, (y * y).sum(dim=-1, keepdim=True)], dim=-1)
    sq = torch.bmm(xa, ya.transpose(1, 2)).amin(dim=-1)
    return (sq + (x * x).sum(dim=-1)).clamp_min(0.0).sqrt()


def proximity_error(d: torch.Tensor, ref_d: torch.Tensor, reduction: ErrorReduction) -> torch.Tensor:
    """Eq. 11. (E, 52) x2 -> (E,) E_d = reduced (d - d_hat)^2 over the joints."""
    return _reduce((d - ref_d) ** 2, reduction)


def proximity_reward(e_d: torch.Tensor, cfg: RewardConfig) -> torch.Tensor:
    """Eq. 11. r^d = exp(-lambda_d E_d)."""
    return torch.exp(-cfg.w_d * e_d)


def energy_errors(
    hinge_acc: torch.Tensor, object_acc: torch.Tensor, max_contact_force: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Eq. 12-14. (E, 153) hinge accelerations, (E, 3) object acceleration, (E,) largest contact force
    -> E_h^e = sum |a_h|, E_o^e = ||a_o||, E_c^e = max ||f||, each (E,)."""
    return hinge_acc.abs().sum(dim=-1), torch.linalg.vector_norm(object_acc, dim=-1), max_contact_force


def energy_reward(e_h: torch.Tensor, e_o: torch.Tensor, e_c: torch.Tensor, cfg: RewardConfig) -> torch.Tensor:
    """Eq. 15. r^e = exp(-lambda_h^e E_h^e - lambda_o^e E_o^e - lambda_c^e E_c^e)."""
    return torch.exp(-cfg.w_e_h * e_h - cfg.w_e_o * e_o - cfg.w_e_c * e_c)


def total_reward(terms: dict[str, torch.Tensor], cfg: RewardConfig) -> torch.Tensor:
    """Combine r^h, r^o, r^c, r^d, r^e ((E,) each, keys :data:`TERMS`) by ``cfg.combination``."""
    if cfg.combination == "product":
        out = terms[TERMS[0]]
        for name in TERMS[1:]:
            out = out * terms[name]
        return out
    return sum(w * terms[name] for w, name in zip(cfg.sum_weights, TERMS))
