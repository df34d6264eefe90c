"""The sampling tracker's per-step cost, as pure torch functions batched over E candidates.

The cost is a weighted sum of squared tracking errors (:class:`repho.control.config.CostConfig`):
the task's own reward errors where they exist (Eq. 2, 5, 6, 9, 10, 11, 12 from
:mod:`repho.task.rewards`) plus what tracking needs on top of them: the pose in the root's own
frame, root position / orientation / velocity, hands and feet, the horizontal centre of mass, and
balance (the extrapolated centre of mass over the feet's support, :mod:`repho.control.balance`).
Every term is zero when the simulated state equals the reference (tested), so a candidate's cost
measures only how far it is from the reference; the exception is Eq. 10's contact-point term, which
measures the hands against the object points of earlier physical contacts (the recovery's contact
table, docs/recovery.md) and is zero where the table has none (always, in ``repho track``). The
S.6 margins (:func:`margin_cost`) are zero until a candidate is well on its way to a rule.
"""

from __future__ import annotations

import torch

from repho.control.balance import balance_excess, centre_of_mass
from repho.control.config import CostConfig
from repho.data.skeleton import JOINT_NAMES
from repho.task import rewards as R
from repho.task.config import TerminationConfig
from repho.task.observations import PhysState, RefFrames
from repho.task.reference import HAND_JOINTS
from repho.task.torch_rotations import quat_angle

BODY_JOINTS = 22
"""SMPL-H joints 0-21: the body without the fingers (the pose term and MPJPE use these)."""
HAND_JOINT_IDS = (JOINT_NAMES.index("L_Wrist"), JOINT_NAMES.index("R_Wrist"))
"""Joints of the hands term."""
FOOT_JOINT_IDS = tuple(JOINT_NAMES.index(n) for n in ("L_Ankle", "R_Ankle", "L_Toe", "R_Toe"))
"""Joints of the feet term."""

TERMS = ("pose", "body_rotation", "root_position", "root_rotation", "root_velocity", "hands", "feet", "com",
         "object_position", "object_rotation", "contact", "contact_point", "hand_object_distance", "acceleration",
         "balance")
"""Names of the state terms of :func:`state_terms` (each a :class:`CostConfig` weight)."""


def root_frame_positions(body_pos: torch.Tensor, body_rot: torch.Tensor, joints: int = BODY_JOINTS) -> torch.Tensor:
    """(E, 52, 3) world positions and (E, 52, 3, 3) rotations -> (E, joints, 3) positions of the
    first ``joints`` joints relative to the root, in the root's own frame."""
    rel = body_pos[:, :joints] - body_pos[:, :1]
    return torch.einsum("eji,ekj->eki", body_rot[:, 0], rel)


def mean_squared_distance(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """(E, J, 3) x2 -> (E,) mean over J of the squared distance."""
    return ((a - b) ** 2).sum(dim=-1).mean(dim=-1)


def state_terms(
    sim: PhysState, ref: RefFrames, sim_root_vel: torch.Tensor, ref_root_vel: torch.Tensor,
    hand_contact: torch.Tensor, hinge_acc: torch.Tensor, masses: torch.Tensor, paired_points: torch.Tensor,
    contact_points: torch.Tensor, cfg: CostConfig,
) -> dict[str, torch.Tensor]:
    """Unweighted squared errors of one step, each (E,), keys :data:`TERMS`.

    Args:
        sim: simulated state after the step.
        ref: reference at the frame the step reached.
        sim_root_vel, ref_root_vel: (E, 3) root linear velocities.
        hand_contact: (E, 2) bool, a hand's sensor reads object contact.
        hinge_acc: (E, 153) finite-difference hinge accelerations of the step.
        masses: (52,) body masses (kg) for the centre of mass.
        paired_points: (E, 32, 3) world positions, on the simulated object, of the object point
            paired with each hand joint (Eq. 10; any value where there is no pair).
        contact_points: (E, 32) int index of that point, -1 for none (the reference's contact table).
        cfg: the cost's weights; its support thresholds shape the balance term (computed only
            when its weight is above 0, else zeros).
    """
    e_theta_o, e_p_o, _ = R.object_errors(sim.object_quat, ref.object_quat, sim.object_pos, ref.object_pos,
                                          sim.object_linvel, ref.object_linvel)
    hands = list(HAND_JOINTS)
    return {
        "pose": mean_squared_distance(root_frame_positions(sim.body_pos, sim.body_rot),
                                      root_frame_positions(ref.body_pos, ref.body_rot)),
        "body_rotation": R.body_rotation_error(sim.body_quat, ref.body_quat, "mean"),
        "root_position": ((sim.body_pos[:, 0] - ref.body_pos[:, 0]) ** 2).sum(dim=-1),
        "root_rotation": quat_angle(sim.body_quat[:, 0], ref.body_quat[:, 0]) ** 2,
        "root_velocity": ((sim_root_vel - ref_root_vel) ** 2).sum(dim=-1),
        "hands": mean_squared_distance(sim.body_pos[:, list(HAND_JOINT_IDS)], ref.body_pos[:, list(HAND_JOINT_IDS)]),
        "feet": mean_squared_distance(sim.body_pos[:, list(FOOT_JOINT_IDS)], ref.body_pos[:, list(FOOT_JOINT_IDS)]),
        "com": ((centre_of_mass(sim.body_pos, masses)[:, :2] - centre_of_mass(ref.body_pos, masses)[:, :2]) ** 2
                ).sum(dim=-1),
        "object_position": e_p_o,
        "object_rotation": e_theta_o,
        "contact": R.hand_contact_error(hand_contact, ref.contact),
        "contact_point": R.contact_point_error(sim.body_pos[:, hands], paired_points, contact_points, ref.contact),
        "hand_object_distance": R.proximity_error(sim.joint_object_distance[:, hands], ref.distance[:, hands], "mean"),
        "acceleration": hinge_acc.abs().sum(dim=-1),  # Eq. 12
        "balance": (balance_excess(sim.body_pos, ref.body_pos, sim_root_vel, ref_root_vel, masses, FOOT_JOINT_IDS,
                                   cfg.balance_margin, cfg.support_ankle_height, cfg.support_toe_height)
                    if cfg.balance > 0 else torch.zeros(sim.body_pos.shape[0])),  # off: not computed
    }


def pseudo_huber(squared: torch.Tensor, scale: float) -> torch.Tensor:
    """(E,) squared distances e (m^2) -> 2 s^2 (sqrt(1 + e / s^2) - 1): e near 0, 2 s sqrt(e) far
    beyond s (a distance cost, not a squared one). Computed as 2 e / (sqrt(1 + e / s^2) + 1), the
    same value without float32's cancellation near 0."""
    return 2.0 * squared / (torch.sqrt(1.0 + squared / (scale * scale)) + 1.0)


def weighted_sum(terms: dict[str, torch.Tensor], cfg: CostConfig) -> torch.Tensor:
    """(E,) sum over :data:`TERMS` of weight x term, the terms of ``cfg.robust_terms`` through
    :func:`pseudo_huber`."""
    return sum(getattr(cfg, name) * (pseudo_huber(terms[name], cfg.robust_scale) if name in cfg.robust_terms
                                     else terms[name]) for name in TERMS)


def rule_margin(distance: torch.Tensor, threshold: float, onset: float) -> torch.Tensor:
    """(E,) mean distance that an S.6 rule compares with ``threshold`` (:func:`repho.task.terminations.mean_distance`)
    -> (E,) squared excess over ``onset`` x ``threshold``: 0 up to there, growing towards the rule."""
    return torch.clamp(distance - onset * threshold, min=0.0) ** 2


def margin_cost(joints_distance: torch.Tensor, object_distance: torch.Tensor, termination: TerminationConfig,
                cfg: CostConfig) -> torch.Tensor:
    """(E,) x2 mean distances of S.6 (iv) (joints) and (i) (object points) -> (E,) weighted margins:
    the candidates nearer a rule cost more before the rule drops them (``CostConfig.joints_margin``)."""
    return (cfg.joints_margin * rule_margin(joints_distance, termination.joints_threshold, cfg.margin_onset)
            + cfg.object_margin * rule_margin(object_distance, termination.object_points_threshold, cfg.margin_onset))


def offset_cost(offsets: torch.Tensor, cfg: CostConfig) -> torch.Tensor:
    """(E, 153) PD-target offsets of one step -> (E,) weighted mean squared offset."""
    return cfg.offset * (offsets ** 2).mean(dim=-1)
