"""Balance: the extrapolated centre of mass against the support of the feet (control/balance.py)."""

from __future__ import annotations

import math

import torch

from repho.control import balance as B
from repho.control.cost import FOOT_JOINT_IDS

SQUARE = torch.tensor([[[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]]])
"""Four support points, the unit square (in an order that is not the hull's)."""


def _hull(p, mask=(True, True, True, True), points=SQUARE):
    return B.hull_distance(torch.tensor([p]), points, torch.tensor([mask])).item()


def test_hull_distance_is_zero_inside_and_the_edge_distance_outside():
    assert _hull([0.5, 0.5]) == 0.0
    assert _hull([0.9, 0.2]) == 0.0
    assert math.isclose(_hull([1.5, 0.5]), 0.5, abs_tol=1e-6)
    assert math.isclose(_hull([-0.3, -0.4]), 0.5, abs_tol=1e-6)   # nearest is the corner (0, 0)


def test_hull_of_one_foot_is_its_segment_and_of_none_is_no_cost():
    one = (True, True, False, False)                               # (0, 0) - (1, 0)
    assert math.isclose(_hull([0.5, 0.3], one), 0.3, abs_tol=1e-6)
    assert math.isclose(_hull([0.5, 0.0], one), 0.0, abs_tol=1e-6)
    assert math.isclose(_hull([1.0, 0.0], (False, True, False, False)), 0.0, abs_tol=1e-6)
    assert math.isclose(_hull([4.0, 0.0], (False, True, False, False)), 3.0, abs_tol=1e-6)
    assert _hull([5.0, 5.0], (False, False, False, False)) == 0.0


def test_collinear_support_is_a_segment_not_an_area():
    line = torch.tensor([[[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [3.0, 0.0]]])
    assert math.isclose(_hull([5.0, 0.0], points=line), 2.0, abs_tol=1e-6)
    assert math.isclose(_hull([1.5, 0.2], points=line), 0.2, abs_tol=1e-6)


def test_extrapolated_com_leads_by_velocity_over_omega():
    com = torch.tensor([[0.0, 0.0, 0.981]])
    xcom = B.extrapolated_com(com, torch.tensor([[1.0, -2.0, 5.0]]))
    omega = math.sqrt(9.81 / 0.981)
    assert torch.allclose(xcom, torch.tensor([[1.0 / omega, -2.0 / omega]]), atol=1e-6)


def test_feet_down_by_ankle_or_toe():
    z = torch.tensor([[[0.05, 0.20], [0.30, 0.01]], [[0.30, 0.30], [0.30, 0.30]]])
    assert B.feet_down(z, 0.10, 0.05).tolist() == [[True, True], [False, False]]


def _standing(lean: float = 0.0, e: int = 1) -> torch.Tensor:
    """(e, 52, 3) bodies: feet at the ground around x, y in [0, 0.2] x [0, 0.3], everything else
    at (0.1 + lean, 0.15, 1)."""
    pos = torch.zeros(e, 52, 3)
    pos[..., 0], pos[..., 1], pos[..., 2] = 0.1 + lean, 0.15, 1.0
    la, ra, lt, rt = FOOT_JOINT_IDS
    for j, (x, y, z) in {la: (0.0, 0.3, 0.05), lt: (0.2, 0.3, 0.0), ra: (0.0, 0.0, 0.05), rt: (0.2, 0.0, 0.0)}.items():
        pos[:, j] = torch.tensor([x, y, z])
    return pos


def test_support_distance_of_a_standing_and_a_leaning_body():
    masses = torch.ones(52)
    still = torch.zeros(1, 3)
    assert B.support_distance(_standing(), still, masses, FOOT_JOINT_IDS, 0.10, 0.05).item() == 0.0
    d = B.support_distance(_standing(lean=0.5), still, masses, FOOT_JOINT_IDS, 0.10, 0.05).item()
    com_x = (48 * 0.6 + 0.0 + 0.2 + 0.0 + 0.2) / 52      # the feet pull the mean back a little
    assert math.isclose(d, com_x - 0.2, abs_tol=1e-5)
    moving = B.support_distance(_standing(), torch.tensor([[3.0, 0.0, 0.0]]), masses, FOOT_JOINT_IDS, 0.10, 0.05)
    assert moving.item() > 0.1                          # the same pose falling forward


def test_balance_excess_is_zero_on_the_reference_and_within_the_margin():
    masses, still = torch.ones(52), torch.zeros(1, 3)
    args = (masses, FOOT_JOINT_IDS, 0.05, 0.10, 0.05)
    ref = _standing()
    assert B.balance_excess(ref, ref, still, still, *args).item() == 0.0
    assert B.balance_excess(_standing(lean=0.1), ref, still, still, *args).item() == 0.0   # inside
    far = B.balance_excess(_standing(lean=0.8), ref, still, still, *args).item()
    d = (48 * 0.9 + 0.4) / 52 - 0.2
    assert math.isclose(far, (d - 0.05) ** 2, abs_tol=1e-5)
    leaning_ref = _standing(lean=0.8)                   # as far out as the reference: no cost
    assert B.balance_excess(leaning_ref, leaning_ref, still, still, *args).item() == 0.0
