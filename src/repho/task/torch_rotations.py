"""Batched rotation helpers in torch (wxyz quaternions, as everywhere in repho), for task computations.

Kept in torch so the env runs on whatever device the simulator's tensors live on.
"""

from __future__ import annotations

import torch


def quat_to_matrix(q: torch.Tensor) -> torch.Tensor:
    """(..., 4) wxyz quaternions (normalised here) -> (..., 3, 3) rotation matrices."""
    q = q / torch.linalg.vector_norm(q, dim=-1, keepdim=True).clamp_min(1e-12)
    w, x, y, z = q.unbind(-1)
    rows = (
        1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
        2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
        2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y),
    )
    return torch.stack(rows, dim=-1).reshape(q.shape[:-1] + (3, 3))


def quat_angle(q_a: torch.Tensor, q_b: torch.Tensor) -> torch.Tensor:
    """(..., 4) x2 wxyz -> (...,) geodesic angle in [0, pi] between the two rotations.

    Uses 2 atan2(|v|, |w|) of the relative quaternion: accurate near 0 (unlike arccos of a trace).
    """
    q_a = q_a / torch.linalg.vector_norm(q_a, dim=-1, keepdim=True).clamp_min(1e-12)
    q_b = q_b / torch.linalg.vector_norm(q_b, dim=-1, keepdim=True).clamp_min(1e-12)
    w = (q_a * q_b).sum(dim=-1)
    # vector part of conj(q_a) * q_b = a_w b_v - b_w a_v - a_v x b_v
    aw, ax, ay, az = q_a.unbind(-1)
    bw, bx, by, bz = q_b.unbind(-1)
    vx = aw * bx - ax * bw - (ay * bz - az * by)
    vy = aw * by - ay * bw - (az * bx - ax * bz)
    vz = aw * bz - az * bw - (ax * by - ay * bx)
    v = torch.sqrt(vx * vx + vy * vy + vz * vz)
    return 2.0 * torch.atan2(v, w.abs())


def heading_matrix_inv(root_rot: torch.Tensor) -> torch.Tensor:
    """(..., 3, 3) root rotation -> (..., 3, 3) inverse of its heading (yaw about world z).

    The heading is the yaw of the root's x axis (forward in the rest pose) projected on the ground
    plane; multiplying world vectors by the result expresses them in the heading-aligned frame.
    """
    yaw = torch.atan2(root_rot[..., 1, 0], root_rot[..., 0, 0])
    c, s = torch.cos(yaw), torch.sin(yaw)
    zero, one = torch.zeros_like(c), torch.ones_like(c)
    rows = (c, s, zero, -s, c, zero, zero, zero, one)
    return torch.stack(rows, dim=-1).reshape(yaw.shape + (3, 3))
