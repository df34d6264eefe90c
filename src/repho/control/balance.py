"""Balance: how far the extrapolated centre of mass lies outside the support of the feet.

The sampling tracker's balance term (:attr:`repho.control.config.CostConfig.balance`; issue 14:
"keep the balance (centre of mass over the support polygon) in the cost"). Pure torch functions,
batched over E states, used on the simulated and on the reference side alike:

- the centre of mass is the mass-weighted mean of the body frame origins (:func:`centre_of_mass`,
  which the cost's ``com`` term uses too, the same on both sides);
- the extrapolated centre of mass (XCoM, Hof et al., "The condition for dynamic stability", J.
  Biomech. 2005) adds v / omega_0 to its horizontal position, v the root's horizontal velocity and
  omega_0 = sqrt(g / h) with h the centre of mass's height: a body whose XCoM lies over its
  support can stop over it, one whose XCoM is outside falls unless it steps;
- the support is the convex hull of the ankle and toe joints of the feet that are down (a foot is
  down when its ankle or its toe is below its height threshold); with no foot down there is no
  support and the distance is 0 (a jump, a body lying on the object).
"""

from __future__ import annotations

import itertools

import torch

GRAVITY = 9.81
"""m/s^2."""

_PAIRS = tuple(itertools.combinations_with_replacement(range(4), 2))
"""Index pairs of the hull's candidate edges (i == j: a single point)."""
_TRIANGLES = tuple(itertools.combinations(range(4), 3))
"""Index triples of the hull's candidate triangles."""


def centre_of_mass(body_pos: torch.Tensor, masses: torch.Tensor) -> torch.Tensor:
    """(E, B, 3) body positions, (B,) masses -> (E, 3) mass-weighted mean position (body frame
    origins, the same on the simulated and the reference side; also the cost's ``com`` term)."""
    w = masses / masses.sum()
    return torch.einsum("j,ejk->ek", w, body_pos)


def extrapolated_com(com: torch.Tensor, velocity: torch.Tensor, min_height: float = 0.1) -> torch.Tensor:
    """(E, 3) centre of mass and (E, 3) velocity -> (E, 2) horizontal XCoM = com + v / omega_0,
    omega_0 = sqrt(g / h), h the centre of mass's height (at least ``min_height``)."""
    omega = torch.sqrt(GRAVITY / torch.clamp(com[:, 2], min=min_height))
    return com[:, :2] + velocity[:, :2] / omega[:, None]


def segment_distance(p: torch.Tensor, a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """(E, 2) points, (E, 2) segment ends -> (E,) distance from each point to its segment (a point
    when a == b)."""
    ab = b - a
    length2 = (ab ** 2).sum(dim=-1)
    s = torch.where(length2 > 0, ((p - a) * ab).sum(dim=-1) / torch.clamp(length2, min=1e-12),
                    torch.zeros_like(length2))
    closest = a + torch.clamp(s, 0.0, 1.0)[:, None] * ab
    return torch.linalg.norm(p - closest, dim=-1)


def _cross(o: torch.Tensor, a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """z of (a - o) x (b - o), batched over (E, 2)."""
    return (a[:, 0] - o[:, 0]) * (b[:, 1] - o[:, 1]) - (a[:, 1] - o[:, 1]) * (b[:, 0] - o[:, 0])


def hull_distance(p: torch.Tensor, points: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """(E, 2) points, (E, 4, 2) support points, (E, 4) bool which of them count -> (E,) distance
    from each point to the convex hull of its counted support points: 0 inside, the distance to
    the nearest edge (or point) outside, 0 where no support point counts."""
    e = p.shape[0]
    far = torch.full((e,), float("inf"), dtype=p.dtype)
    outside = far
    for i, j in _PAIRS:
        d = segment_distance(p, points[:, i], points[:, j])
        outside = torch.minimum(outside, torch.where(mask[:, i] & mask[:, j], d, far))
    inside = torch.zeros(e, dtype=torch.bool)
    for i, j, k in _TRIANGLES:
        a, b, c = points[:, i], points[:, j], points[:, k]
        area = _cross(a, b, c)
        c1, c2, c3 = _cross(a, b, p), _cross(b, c, p), _cross(c, a, p)
        same = ((c1 >= 0) & (c2 >= 0) & (c3 >= 0)) | ((c1 <= 0) & (c2 <= 0) & (c3 <= 0))
        inside |= same & (area.abs() > 1e-10) & mask[:, i] & mask[:, j] & mask[:, k]
    out = torch.where(inside, torch.zeros_like(outside), outside)
    return torch.where(torch.isinf(out), torch.zeros_like(out), out)


def feet_down(ankle_toe_z: torch.Tensor, ankle_height: float, toe_height: float) -> torch.Tensor:
    """(E, 2, 2) heights of [left, right] x [ankle, toe] -> (E, 2) bool: that foot is down."""
    return (ankle_toe_z[..., 0] < ankle_height) | (ankle_toe_z[..., 1] < toe_height)


def support_distance(body_pos: torch.Tensor, root_velocity: torch.Tensor, masses: torch.Tensor,
                     foot_ids: tuple[int, int, int, int], ankle_height: float, toe_height: float) -> torch.Tensor:
    """(E, B, 3) body positions, (E, 3) root velocity, (B,) masses -> (E,) horizontal distance (m)
    of the XCoM outside the support of the feet that are down.

    ``foot_ids``: the left ankle, right ankle, left toe and right toe joint indices (the order of
    :data:`repho.control.cost.FOOT_JOINT_IDS`).
    """
    la, ra, lt, rt = foot_ids
    feet = body_pos[:, [la, lt, ra, rt]]                       # (E, 4, 3): L ankle, L toe, R ankle, R toe
    down = feet_down(feet[..., 2].reshape(-1, 2, 2), ankle_height, toe_height)
    mask = down.repeat_interleave(2, dim=1)
    xcom = extrapolated_com(centre_of_mass(body_pos, masses), root_velocity)
    return hull_distance(xcom, feet[..., :2], mask)


def balance_excess(sim_pos: torch.Tensor, ref_pos: torch.Tensor, sim_velocity: torch.Tensor,
                   ref_velocity: torch.Tensor, masses: torch.Tensor, foot_ids: tuple[int, int, int, int],
                   margin: float, ankle_height: float, toe_height: float) -> torch.Tensor:
    """(E,) squared excess (m^2) of the simulated XCoM's distance outside its support over the
    reference's own distance (or ``margin``, whichever is larger): 0 on the reference's own state,
    0 while the simulated body is no further out of balance than the reference or within
    ``margin`` of its support, growing as it leans or moves off its feet further than the
    reference does. Arguments as in :func:`support_distance`, for each side."""
    d_sim = support_distance(sim_pos, sim_velocity, masses, foot_ids, ankle_height, toe_height)
    d_ref = support_distance(ref_pos, ref_velocity, masses, foot_ids, ankle_height, toe_height)
    return torch.clamp(d_sim - torch.clamp(d_ref, min=margin), min=0.0) ** 2
