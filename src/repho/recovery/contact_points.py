"""Contact points (S.2): which object point each hand joint touches in a successful contact.

The contact points start undefined and are learnt from rollouts: at a frame where a hand's
simulated contact (force sensor) and its reference label are both on, every joint of that hand
(:data:`~repho.recovery.buffers.HAND_JOINTS`) lying within ``radius`` of the object gets the index
of its nearest object point. They are stored with the state in the buffers; from then on the E^cp
term (Eq. 10) of the reward at frame t uses the contact points of :func:`contact_table`.
"""

from __future__ import annotations

import numpy as np
import torch

from repho.recovery.buffers import NO_CONTACT


def contact_points(
    hand_joints: torch.Tensor,
    object_points: torch.Tensor,
    sim_contact: torch.Tensor,
    ref_contact: torch.Tensor,
    radius: float,
) -> np.ndarray:
    """(E, H) int32 nearest object point per hand joint in contact, -1 elsewhere.

    Args:
        hand_joints: (E, H, 3) world positions, left-hand joints first then right (H even).
        object_points: (E, P, 3) world positions of the object's surface points.
        sim_contact: (E, 2) bool simulated hand contact (left, right).
        ref_contact: (E, 2) bool reference hand labels.
        radius: metres; farther joints get no contact point.
    """
    half = hand_joints.shape[1] // 2
    hand_ok = (sim_contact.bool() & ref_contact.bool()).repeat_interleave(half, dim=1)
    out = torch.full(hand_joints.shape[:2], NO_CONTACT, dtype=torch.long, device=hand_joints.device)
    rows = torch.nonzero(hand_ok.any(dim=1)).flatten()
    if rows.numel():  # distances only where some hand is in contact (most steps have none)
        dist = torch.cdist(hand_joints[rows].float(), object_points[rows].float())
        nearest_d, nearest = dist.min(dim=2)
        keep = hand_ok[rows] & (nearest_d <= radius)
        out[rows] = torch.where(keep, nearest, torch.full_like(nearest, NO_CONTACT))
    return out.cpu().numpy().astype(np.int32)


def contact_table(cp: np.ndarray, length: np.ndarray) -> np.ndarray:
    """(T, H) contact points to use at each frame: those of the slot with the largest L among the
    slots that hold any (lowest slot on ties); all -1 where no slot has contact points.

    ``cp`` (T, S, H) int, ``length`` (T, S).
    """
    has = (cp != NO_CONTACT).any(axis=2)
    score = np.where(has, length.astype(np.float64), -np.inf)
    best = np.argmax(score, axis=1)
    table = cp[np.arange(cp.shape[0]), best].copy()
    table[~has.any(axis=1)] = NO_CONTACT
    return table
