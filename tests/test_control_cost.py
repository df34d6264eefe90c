"""The tracking cost: zero on the reference's own state, each term reacting to its own error."""

from __future__ import annotations

import math

import torch

from repho.control import cost as C
from repho.control.config import CostConfig
from repho.task.observations import PhysState, RefFrames
from repho.task.torch_rotations import quat_to_matrix


def _ref(e: int = 3, seed: int = 0) -> RefFrames:
    g = torch.Generator().manual_seed(seed)
    quat = torch.nn.functional.normalize(torch.randn(e, 52, 4, generator=g), dim=-1)
    oq = torch.nn.functional.normalize(torch.randn(e, 4, generator=g), dim=-1)
    return RefFrames(
        body_pos=torch.randn(e, 52, 3, generator=g), body_quat=quat, body_rot=quat_to_matrix(quat),
        hinge=torch.randn(e, 51, 3, generator=g), object_pos=torch.randn(e, 3, generator=g), object_quat=oq,
        object_rot=quat_to_matrix(oq), object_linvel=torch.randn(e, 3, generator=g),
        distance=torch.rand(e, 52, generator=g), contact=torch.tensor([[True, False]] * e),
    )


def _sim_like(ref: RefFrames, **changes) -> PhysState:
    e = ref.body_pos.shape[0]
    fields = dict(
        body_pos=ref.body_pos.clone(), body_quat=ref.body_quat.clone(), body_rot=ref.body_rot.clone(),
        body_linvel=torch.zeros(e, 52, 3), body_angvel=torch.zeros(e, 52, 3), hinge_pos=ref.hinge.clone(),
        hinge_vel=torch.zeros(e, 51, 3), object_pos=ref.object_pos.clone(), object_quat=ref.object_quat.clone(),
        object_rot=ref.object_rot.clone(), object_linvel=ref.object_linvel.clone(), object_angvel=torch.zeros(e, 3),
        hand_force=torch.zeros(e, 2), joint_object_distance=ref.distance.clone(),
    )
    fields.update(changes)
    return PhysState(**fields)


def _terms(sim, ref, contact=None, root_vel=None, paired=None, points=None):
    e = ref.body_pos.shape[0]
    rv = torch.zeros(e, 3) if root_vel is None else root_vel
    hc = ref.contact.clone() if contact is None else contact
    paired = torch.zeros(e, 32, 3) if paired is None else paired
    points = torch.full((e, 32), -1, dtype=torch.long) if points is None else points
    return C.state_terms(sim, ref, rv, torch.zeros(e, 3), hc, torch.zeros(e, 153), torch.ones(52), paired, points,
                         CostConfig(balance=1.0))


def test_every_term_is_zero_on_the_reference_state():
    ref = _ref()
    terms = _terms(_sim_like(ref), ref)
    assert set(terms) == set(C.TERMS)
    for name, value in terms.items():
        assert torch.allclose(value, torch.zeros_like(value), atol=1e-5), name
    assert torch.allclose(C.weighted_sum(terms, CostConfig()), torch.zeros(3), atol=1e-4)


def test_a_root_shift_costs_root_position_but_not_pose():
    ref = _ref()
    shift = torch.tensor([0.1, 0.0, 0.0])
    terms = _terms(_sim_like(ref, body_pos=ref.body_pos + shift), ref)
    assert torch.allclose(terms["root_position"], torch.full((3,), 0.01), atol=1e-6)
    assert torch.allclose(terms["pose"], torch.zeros(3), atol=1e-6)
    assert (terms["hands"] > 0.009).all() and (terms["feet"] > 0.009).all()


def test_pose_term_is_invariant_to_turning_the_whole_body():
    ref = _ref(e=1)
    angle = 0.7
    turn = torch.tensor([[math.cos(angle), -math.sin(angle), 0.0], [math.sin(angle), math.cos(angle), 0.0], [0, 0, 1.0]])
    pos = ref.body_pos @ turn.T
    rot = turn @ ref.body_rot
    terms = _terms(_sim_like(ref, body_pos=pos, body_rot=rot), ref)
    assert terms["pose"].item() < 1e-9


def test_missing_required_contact_costs_one_per_hand():
    ref = _ref()
    none = torch.zeros(3, 2, dtype=torch.bool)
    terms = _terms(_sim_like(ref), ref, contact=none)
    assert torch.equal(terms["contact"], torch.ones(3))


def test_offset_cost_is_the_weighted_mean_square():
    cfg = CostConfig(offset=2.0)
    off = torch.full((2, 153), 0.1)
    assert torch.allclose(C.offset_cost(off, cfg), torch.full((2,), 0.02))


def test_contact_point_term_is_eq10_on_the_labelled_hand_only():
    from repho.task.reference import HAND_JOINTS

    ref = _ref()  # left hand labelled in contact, right not
    sim = _sim_like(ref)
    hands = sim.body_pos[:, list(HAND_JOINTS)]
    paired = hands.clone()
    paired[:, 0, 0] += 0.1  # left-hand joint 0 is 10 cm from the point it touched before
    paired[:, 16, 0] += 0.3  # right-hand joint 0 is 30 cm off, but the right hand is labelled 0
    points = torch.full((3, 32), -1, dtype=torch.long)
    points[:, [0, 1, 16]] = 7  # pairs on left joints 0 and 1 (1 is exactly on its point) and right joint 0
    terms = _terms(sim, ref, paired=paired, points=points)
    assert torch.allclose(terms["contact_point"], torch.full((3,), 0.01 / 2), atol=1e-6)  # mean over the 2 left pairs
    assert torch.equal(_terms(sim, ref, paired=paired)["contact_point"], torch.zeros(3))  # no table: no cost


def test_a_rule_margin_is_zero_until_its_onset_then_grows_quadratically():
    d = torch.tensor([0.0, 0.3, 0.4, 0.5])
    assert torch.allclose(C.rule_margin(d, 0.5, 0.6), torch.tensor([0.0, 0.0, 0.01, 0.04]))


def test_the_margin_cost_weighs_each_rule_against_its_own_threshold():
    from repho.task.config import TerminationConfig

    term = TerminationConfig(joints_threshold=0.5, object_points_threshold=1.0)
    cfg = CostConfig(joints_margin=100.0, object_margin=10.0, margin_onset=0.5)
    joints, obj = torch.tensor([0.45, 0.1]), torch.tensor([0.2, 0.8])
    # joints: 100 x (0.45 - 0.25)^2 = 4 on the first; object: 10 x (0.8 - 0.5)^2 = 0.9 on the second
    assert torch.allclose(C.margin_cost(joints, obj, term, cfg), torch.tensor([4.0, 0.9]))
    assert torch.equal(C.margin_cost(joints, obj, term, CostConfig()), torch.zeros(2))


def test_a_negative_weight_or_an_onset_past_the_rule_is_refused():
    import pytest

    from repho.errors import RephoError

    with pytest.raises(RephoError, match="cost.joints_margin"):
        CostConfig(joints_margin=-1.0)
    with pytest.raises(RephoError, match="margin_onset"):
        CostConfig(margin_onset=1.0)
    with pytest.raises(RephoError, match="'balance' is not a squared-distance term"):
        CostConfig(robust_terms=("hands", "balance"))
    with pytest.raises(RephoError, match="cost.robust_scale"):
        CostConfig(robust_terms=("hands",), robust_scale=0.0)


def test_pseudo_huber_is_the_square_near_zero_and_linear_in_the_distance_far_away():
    s = 0.1
    near = torch.tensor([1e-6, 1e-5])  # distances of 1 and 3 mm
    far = torch.tensor([1.0, 4.0])  # 1 and 2 m, 10 and 20 x s
    assert torch.allclose(C.pseudo_huber(near, s), near, rtol=1e-3)
    assert torch.allclose(C.pseudo_huber(far, s), 2 * s * far.sqrt() - 2 * s * s, rtol=0.01)
    assert torch.equal(C.pseudo_huber(torch.zeros(2), s), torch.zeros(2))
    # s^2 (2 sqrt 2 - 2) at e = s^2: below the square, above its linear limit
    assert math.isclose(float(C.pseudo_huber(torch.tensor([s * s]), s)), s * s * (2 * math.sqrt(2) - 2), rel_tol=1e-5)


def test_robust_terms_change_only_the_terms_they_name():
    names = C.TERMS
    terms = {name: torch.tensor([0.25, 1e-6]) for name in names}
    plain, robust = CostConfig(), CostConfig(robust_terms=("object_position", "hands"), robust_scale=0.1)
    base, changed = C.weighted_sum(terms, plain), C.weighted_sum(terms, robust)
    huber = C.pseudo_huber(torch.tensor([0.25, 1e-6]), 0.1)
    expected = base - (plain.object_position + plain.hands) * (terms["hands"] - huber)
    assert torch.allclose(changed, expected)
    assert changed[0] < base[0]  # 0.5 m off: the robust terms pull less
    assert torch.allclose(changed[1], base[1], rtol=1e-4)  # 1 mm off: the same


def test_balance_term_costs_a_body_thrown_off_its_feet():
    """The reference stands on its feet (ankles and toes at the ground); the same pose moving at
    3 m/s has its extrapolated centre of mass far outside them."""
    ref = _ref(e=2)
    pos = ref.body_pos.clone()
    pos[..., 2] = pos[..., 2].abs() + 0.5
    pos[:, list(C.FOOT_JOINT_IDS), 2] = 0.0
    ref = RefFrames(**{**ref.__dict__, "body_pos": pos})
    still = _terms(_sim_like(ref), ref)["balance"]
    thrown = _terms(_sim_like(ref), ref, root_vel=torch.tensor([[3.0, 0.0, 0.0], [0.0, 0.0, 0.0]]))["balance"]
    assert torch.allclose(still, torch.zeros(2))
    assert thrown[0] > 0.01 and thrown[1] == 0.0
