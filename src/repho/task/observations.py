"""Policy observations: the current physical state and future reference frames, in the root's
heading frame (pure torch functions, batched over E envs).

Notation: r = simulated root (pelvis) position, H = inverse of the root's heading (yaw about z,
:func:`repho.task.torch_rotations.heading_matrix_inv`), R_j / p_j = world rotation / position of
body j (SMPL-H order), 6D(R) = first two columns of R, hat = reference at frame t + dir * k
(clamped to the sequence; dir = -1 in backward rollouts). Everything is invariant to a rotation of
the whole scene about z and a translation in x, y (tested); heights stay absolute (the ground is
at z = 0).

| block | feature | dim | definition |
|---|---|---|---|
| current | root_height | 1 | r_z |
| current | body_pos | 51 x 3 = 153 | H (p_j - r), bodies 1..51 |
| current | body_rot | 52 x 6 = 312 | 6D(H R_j) |
| current | body_linvel | 52 x 3 = 156 | H v_j |
| current | body_angvel | 52 x 3 = 156 | H w_j |
| current | hinge_pos | 51 x 3 = 153 | hinge angles q (rad), SMPL-H joints 1..51 x (x, y, z) |
| current | hinge_vel | 51 x 3 = 153 | hinge velocities (rad/s) |
| current | object_pos | 3 | H (p_o - r) |
| current | object_rot | 6 | 6D(H R_o) |
| current | object_linvel | 3 | H v_o |
| current | object_angvel | 3 | H w_o |
| current | hand_force | 2 | log(1 + f / scale), left, right contact-force sensors (0 in an episode's first observation) |
| current | joint_object_distance | 52 | d_j = distance of joint j to the object surface (Eq. 11's d; distance field) |
| future k | body_pos_diff | 52 x 3 = 156 | H (p_hat_j - p_j) |
| future k | body_rot_diff | 52 x 6 = 312 | 6D(R_j^T R_hat_j) |
| future k | hinge_diff | 153 | q_hat - q |
| future k | object_pos_diff | 3 | H (p_hat_o - p_o) |
| future k | object_rot_diff | 6 | 6D(R_o^T R_hat_o) |
| future k | object_linvel_diff | 3 | H (v_hat_o - v_o) (v_hat negated in backward rollouts) |
| future k | distance_diff | 52 | d_hat - d |
| future k | contact_label | 2 | reference hand contact c_hat (left, right) as 0 / 1 |

Current block: 1153; each future frame: 687; with the default offsets (1, 16): 2527.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from repho.task.config import ObservationConfig
from repho.task.distance_field import DistanceField
from repho.task.torch_rotations import heading_matrix_inv, quat_to_matrix

CURRENT_FEATURES: tuple[tuple[str, int], ...] = (
    ("root_height", 1), ("body_pos", 153), ("body_rot", 312), ("body_linvel", 156), ("body_angvel", 156),
    ("hinge_pos", 153), ("hinge_vel", 153), ("object_pos", 3), ("object_rot", 6), ("object_linvel", 3),
    ("object_angvel", 3), ("hand_force", 2), ("joint_object_distance", 52),
)
"""(name, dim) of the current-state block, in order."""
FUTURE_FEATURES: tuple[tuple[str, int], ...] = (
    ("body_pos_diff", 156), ("body_rot_diff", 312), ("hinge_diff", 153), ("object_pos_diff", 3),
    ("object_rot_diff", 6), ("object_linvel_diff", 3), ("distance_diff", 52), ("contact_label", 2),
)
"""(name, dim) of one future-reference block, in order (one block per offset)."""


@dataclass(frozen=True)
class PhysState:
    """The simulated quantities the task reads each step (torch, E envs). Built from a SimFrame."""

    body_pos: torch.Tensor
    """(E, 52, 3) world body positions, SMPL-H order."""
    body_quat: torch.Tensor
    """(E, 52, 4) world body orientations, wxyz."""
    body_rot: torch.Tensor
    """(E, 52, 3, 3) the same as rotation matrices."""
    body_linvel: torch.Tensor
    """(E, 52, 3) world linear velocities."""
    body_angvel: torch.Tensor
    """(E, 52, 3) world angular velocities."""
    hinge_pos: torch.Tensor
    """(E, 51, 3) hinge angles."""
    hinge_vel: torch.Tensor
    """(E, 51, 3) hinge velocities."""
    object_pos: torch.Tensor
    """(E, 3) object position."""
    object_quat: torch.Tensor
    """(E, 4) object orientation, wxyz."""
    object_rot: torch.Tensor
    """(E, 3, 3) the same as a rotation matrix."""
    object_linvel: torch.Tensor
    """(E, 3) object linear velocity."""
    object_angvel: torch.Tensor
    """(E, 3) object angular velocity."""
    hand_force: torch.Tensor
    """(E, 2) left / right hand contact-force magnitude (N)."""
    joint_object_distance: torch.Tensor
    """(E, 52) per-joint minimum distance to the object points."""


@dataclass(frozen=True)
class RefFrames:
    """Reference quantities of one frame per env (torch, E envs), gathered from a Reference."""

    body_pos: torch.Tensor
    """(E, 52, 3)."""
    body_quat: torch.Tensor
    """(E, 52, 4) wxyz."""
    body_rot: torch.Tensor
    """(E, 52, 3, 3)."""
    hinge: torch.Tensor
    """(E, 51, 3) hinge targets."""
    object_pos: torch.Tensor
    """(E, 3)."""
    object_quat: torch.Tensor
    """(E, 4) wxyz."""
    object_rot: torch.Tensor
    """(E, 3, 3)."""
    object_linvel: torch.Tensor
    """(E, 3), already negated for backward rollouts."""
    distance: torch.Tensor
    """(E, 52) d_hat: per-joint minimum distance to the reference object points."""
    contact: torch.Tensor
    """(E, 2) bool reference hand contact labels."""


def observation_dim(cfg: ObservationConfig) -> int:
    """Length of the observation vector."""
    per_future = sum(d for _, d in FUTURE_FEATURES)
    return sum(d for _, d in CURRENT_FEATURES) + per_future * len(cfg.future_offsets)


def observation_layout(cfg: ObservationConfig) -> list[tuple[str, int, int]]:
    """(name, start, stop) of every feature in the observation vector (futures named ``k<offset>/...``)."""
    names = list(CURRENT_FEATURES) + [
        (f"k{k}/{n}", d) for k in cfg.future_offsets for n, d in FUTURE_FEATURES
    ]
    out, start = [], 0
    for name, dim in names:
        out.append((name, start, start + dim))
        start += dim
    return out


def _rotate(h: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """(E, 3, 3) heading inverse applied to (E, ..., 3) vectors."""
    flat = v.reshape(v.shape[0], -1, 3)
    return torch.matmul(flat, h.transpose(1, 2)).reshape(v.shape)


def _six_d(cols: torch.Tensor) -> torch.Tensor:
    """(..., 3, 2) first two matrix columns -> (..., 6) = 6D(R) (column 0 then column 1).

    Only those two columns are ever multiplied out: 6D(A @ R) = A @ R[:, :2]."""
    return cols.transpose(-1, -2).reshape(cols.shape[:-2] + (6,))


def _rotate_mat(h: torch.Tensor, r: torch.Tensor) -> torch.Tensor:
    """(E, 3, 3) heading inverse applied to (E, ..., 3, k) matrices (rotations or their columns)."""
    flat = r.reshape(r.shape[0], -1, 3, r.shape[-1])
    return torch.matmul(h[:, None], flat).reshape(r.shape)


def current_features(s: PhysState, cfg: ObservationConfig, h: torch.Tensor | None = None) -> torch.Tensor:
    """(E, 1153) current-state block (table in the module docstring); ``h`` = H (computed when None)."""
    e = s.body_pos.shape[0]
    root = s.body_pos[:, 0]
    h = heading_matrix_inv(s.body_rot[:, 0]) if h is None else h
    parts = [
        root[:, 2:3],
        _rotate(h, s.body_pos[:, 1:] - root[:, None]),
        _six_d(_rotate_mat(h, s.body_rot[..., :2])),
        _rotate(h, s.body_linvel),
        _rotate(h, s.body_angvel),
        s.hinge_pos,
        s.hinge_vel,
        _rotate(h, s.object_pos - root),
        _six_d(_rotate_mat(h, s.object_rot[..., :2])),
        _rotate(h, s.object_linvel),
        _rotate(h, s.object_angvel),
        torch.log1p(s.hand_force.clamp_min(0.0) / cfg.contact_force_scale),
        s.joint_object_distance,
    ]
    return torch.cat([p.reshape(e, -1) for p in parts], dim=-1)


def future_features(s: PhysState, ref: RefFrames, h: torch.Tensor | None = None) -> torch.Tensor:
    """(E, 687) one future-reference block: differences of the reference frame to the current state
    (``h`` = H, computed when None)."""
    e = s.body_pos.shape[0]
    h = heading_matrix_inv(s.body_rot[:, 0]) if h is None else h
    parts = [
        _rotate(h, ref.body_pos - s.body_pos),
        _six_d(s.body_rot.transpose(-1, -2) @ ref.body_rot[..., :2]),
        ref.hinge - s.hinge_pos,
        _rotate(h, ref.object_pos - s.object_pos),
        _six_d(s.object_rot.transpose(-1, -2) @ ref.object_rot[..., :2]),
        _rotate(h, ref.object_linvel - s.object_linvel),
        ref.distance - s.joint_object_distance,
        ref.contact.to(s.body_pos.dtype),
    ]
    return torch.cat([p.reshape(e, -1) for p in parts], dim=-1)


def observe(s: PhysState, futures: list[RefFrames], cfg: ObservationConfig) -> torch.Tensor:
    """(E, observation_dim(cfg)): current block then one block per ``cfg.future_offsets`` entry."""
    h = heading_matrix_inv(s.body_rot[:, 0])
    return torch.cat([current_features(s, cfg, h)] + [future_features(s, f, h) for f in futures], dim=-1)


def phys_state_from_frame(frame, field: DistanceField) -> PhysState:
    """PhysState from a :class:`repho.sim` SimFrame; ``field`` gives the per-joint distances d (Eq. 11)."""
    object_rot = quat_to_matrix(frame.object_quat)
    return PhysState(
        body_pos=frame.body_pos,
        body_quat=frame.body_quat,
        body_rot=quat_to_matrix(frame.body_quat),
        body_linvel=frame.body_linvel,
        body_angvel=frame.body_angvel,
        hinge_pos=frame.hinge_pos,
        hinge_vel=frame.hinge_vel,
        object_pos=frame.object_pos,
        object_quat=frame.object_quat,
        object_rot=object_rot,
        object_linvel=frame.object_linvel,
        object_angvel=frame.object_angvel,
        hand_force=frame.hand_force,
        joint_object_distance=field.world(frame.body_pos, frame.object_pos, object_rot),
    )
