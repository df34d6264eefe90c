"""Each reward formula (Eq. 1-15) on hand-computed numbers."""

import math

import pytest
import torch

from repho.task.config import RewardConfig
from repho.task.rewards import (
    body_position_error,
    body_rotation_error,
    contact_point_error,
    contact_reward,
    energy_errors,
    energy_reward,
    hand_contact_error,
    human_reward,
    joint_object_distance,
    object_errors,
    object_reward,
    proximity_error,
    proximity_reward,
    total_reward,
)

CFG = RewardConfig()


def quat_z(angle):
    return torch.tensor([math.cos(angle / 2), 0.0, 0.0, math.sin(angle / 2)])


def test_table_s2_weights():
    c = RewardConfig()
    assert (c.w_theta_h, c.w_p_h, c.w_theta_o, c.w_p_o, c.w_pdot_o) == (30, 2.5, 5, 0.1, 0.1)
    assert (c.w_cp, c.w_c, c.w_d, c.w_e_h, c.w_e_o, c.w_e_c) == (10, 5, 5, 2e-5, 2e-5, 1e-9)
    assert c.combination == "product" and abs(sum(c.sum_weights) - 1) < 1e-12


def test_human_reward_eq1_3():
    ref_q = torch.tensor([1.0, 0, 0, 0]).expand(1, 52, 4)
    q = ref_q.clone()
    q[0, 3] = quat_z(0.2)  # one body off by 0.2 rad -> mean of squared angles = 0.04 / 52
    e_theta = body_rotation_error(q, ref_q, "mean")
    assert e_theta.item() == pytest.approx(0.04 / 52, rel=1e-5)
    assert body_rotation_error(q, ref_q, "sum").item() == pytest.approx(0.04, rel=1e-5)
    ref_p = torch.zeros((1, 52, 3))
    p = ref_p.clone()
    p[0, :, 0] = 0.1  # every joint 0.1 m off in x -> squared distance 0.01
    p[0, 0, 1] = 0.2  # root also 0.2 in y -> 0.05
    e_p = body_position_error(p, ref_p, "mean")
    assert e_p.item() == pytest.approx((51 * 0.01 + 0.05) / 52, rel=1e-5)
    r = human_reward(e_theta, e_p, CFG)
    assert r.item() == pytest.approx(math.exp(-30 * 0.04 / 52 - 2.5 * (51 * 0.01 + 0.05) / 52), rel=1e-5)


def test_rotation_error_sign_and_small_angles():
    ref = torch.tensor([[[1.0, 0, 0, 0]]])
    q = -quat_z(1e-3)[None, None]  # same rotation up to sign convention: -q
    assert body_rotation_error(q, ref, "sum").item() == pytest.approx(1e-6, rel=1e-3)


def test_object_reward_eq4_7():
    q = quat_z(0.5)[None]
    ref_q = torch.tensor([[1.0, 0, 0, 0]])
    pos, ref_pos = torch.tensor([[1.0, 2.0, 0.0]]), torch.tensor([[1.0, 0.0, 1.0]])  # 4 + 1 = 5
    vel, ref_vel = torch.tensor([[0.0, 0.0, 3.0]]), torch.zeros((1, 3))  # 9
    e_t, e_p, e_v = object_errors(q, ref_q, pos, ref_pos, vel, ref_vel)
    assert (e_t.item(), e_p.item(), e_v.item()) == pytest.approx((0.25, 5.0, 9.0), rel=1e-5)
    assert object_reward(e_t, e_p, e_v, CFG).item() == pytest.approx(math.exp(-5 * 0.25 - 0.1 * 5 - 0.1 * 9), rel=1e-5)


def test_hand_contact_eq9_masked_by_label():
    c = torch.tensor([[False, True], [True, True], [False, False]])
    ref = torch.tensor([[True, False], [True, True], [True, True]])
    # env 0: left required and missing (1), right extra contact ignored (0); env 1: 0; env 2: 2
    assert hand_contact_error(c, ref).tolist() == [1.0, 0.0, 2.0]


def test_contact_point_eq10():
    hands = torch.zeros((2, 32, 3))
    hands[0, 0] = torch.tensor([0.1, 0.0, 0.0])  # left wrist
    hands[0, 16] = torch.tensor([0.0, 0.3, 0.0])  # right wrist
    points = torch.zeros((2, 5, 3))
    points[:, 2] = torch.tensor([0.0, 0.0, 0.2])
    cp = torch.full((2, 32), -1)
    cp[:, 0] = 2  # left wrist <-> point 2: squared distance 0.01 + 0.04 = 0.05
    cp[:, 16] = 0  # right wrist <-> point 0: 0.09
    paired = torch.gather(points, 1, cp.clamp_min(0)[..., None].expand(-1, -1, 3))
    both = torch.tensor([[True, True], [True, True]])
    e = contact_point_error(hands, paired, cp, both)
    assert e[0].item() == pytest.approx((0.05 + 0.09) / 2, rel=1e-5)
    left_only = torch.tensor([[True, False], [False, False]])
    e = contact_point_error(hands, paired, cp, left_only)
    assert e[0].item() == pytest.approx(0.05, rel=1e-5) and e[1].item() == 0.0
    none = contact_point_error(hands, paired, torch.full((2, 32), -1), both)
    assert none.tolist() == [0.0, 0.0]
    r = contact_reward(torch.tensor([1.0]), torch.tensor([0.07]), CFG)
    assert r.item() == pytest.approx(math.exp(-5) * math.exp(-10 * 0.07), rel=1e-5)


def test_proximity_eq11():
    joints = torch.tensor([[[0.0, 0.0, 0.0], [3.0, 0.0, 0.0]]])
    points = torch.tensor([[[1.0, 0.0, 0.0], [0.0, 2.0, 0.0]]])
    d = joint_object_distance(joints, points)
    assert d.tolist() == [[1.0, 2.0]]
    ref_d = torch.zeros((1, 52))
    d52 = torch.zeros((1, 52))
    d52[0, :2] = torch.tensor([0.1, 0.2])
    e = proximity_error(d52, ref_d, "mean")
    assert e.item() == pytest.approx(0.05 / 52, rel=1e-5)
    assert proximity_reward(e, CFG).item() == pytest.approx(math.exp(-5 * 0.05 / 52), rel=1e-5)


def test_energy_eq12_15():
    acc = torch.zeros((1, 153))
    acc[0, :3] = torch.tensor([1.0, -2.0, 3.0])
    e_h, e_o, e_c = energy_errors(acc, torch.tensor([[3.0, 4.0, 0.0]]), torch.tensor([1000.0]))
    assert (e_h.item(), e_o.item(), e_c.item()) == (6.0, 5.0, 1000.0)
    r = energy_reward(e_h, e_o, e_c, CFG)
    assert r.item() == pytest.approx(math.exp(-2e-5 * 6 - 2e-5 * 5 - 1e-9 * 1000), rel=1e-6)


def test_total_reward_modes():
    terms = {k: torch.tensor([v]) for k, v in zip("hocde", (0.5, 0.8, 1.0, 0.9, 0.99))}
    assert total_reward(terms, CFG).item() == pytest.approx(0.5 * 0.8 * 1.0 * 0.9 * 0.99)
    ws = RewardConfig(combination="weighted_sum")
    assert total_reward(terms, ws).item() == pytest.approx(0.4 * 0.5 + 0.3 * 0.8 + 0.1 * 1.0 + 0.1 * 0.9 + 0.1 * 0.99)


def test_joint_object_distance_matches_brute_force_far_from_origin():
    g = torch.Generator().manual_seed(0)
    pts = torch.rand((2, 300, 3), generator=g) * 0.4 + torch.tensor([50.0, -30.0, 0.2])
    joints = pts[:, :52] + torch.tensor([0.004, 0.0, 0.0])  # 4 mm from a point (or closer)
    brute = torch.cdist(joints.double(), pts.double()).amin(dim=-1)
    torch.testing.assert_close(joint_object_distance(joints, pts).double(), brute, atol=2e-5, rtol=0)


def test_config_rejects_unknown_modes():
    from repho.errors import RephoError
    from repho.task.config import ActionConfig, ObservationConfig

    for make in (lambda: RewardConfig(combination="max"), lambda: RewardConfig(joint_reduction="median"),
                 lambda: ActionConfig(mode="torque"), lambda: ObservationConfig(future_offsets=(0, 16))):
        with pytest.raises(RephoError):
            make()
