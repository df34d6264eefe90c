"""S.6 termination rules on hand-computed numbers, and the sequence-level helper."""

import numpy as np
import torch

from repho.task.config import TerminationConfig
from repho.task.terminations import (
    RULES,
    contact_loss_update,
    contact_lost,
    earliest_failure,
    first_failure,
    joints_failed,
    object_points_failed,
    physics_failed,
    root_too_low,
    step_failures,
)


def test_object_points_mean_distance():
    ref = torch.zeros((2, 4, 3))
    sim = torch.zeros((2, 4, 3))
    sim[0, :2, 0] = 0.9  # distances 0.9, 0.9, 0, 0 -> mean 0.45
    sim[1, :3, 1] = 0.7  # 0.7 x3, 0 -> mean 0.525
    assert object_points_failed(sim, ref, 0.5).tolist() == [False, True]


def test_joints_mean_distance():
    ref = torch.zeros((1, 52, 3))
    sim = ref.clone()
    sim[0, :26, 2] = 1.0  # mean 0.5: not more than 0.5
    assert not joints_failed(sim, ref, 0.5)[0]
    sim[0, 26, 2] = 1.0
    assert joints_failed(sim, ref, 0.5)[0]


def test_root_height():
    assert root_too_low(torch.tensor([0.14, 0.15, 0.9]), 0.15).tolist() == [True, False, False]


def test_contact_counter_counts_required_missing_frames_per_hand():
    c = torch.zeros((1, 2), dtype=torch.int64)
    req = torch.tensor([[True, False]])
    miss = torch.tensor([[False, False]])
    for _ in range(10):
        c = contact_loss_update(c, req, miss)
    assert c.tolist() == [[10, 0]]
    assert not contact_lost(c, 10)[0]  # 10 frames is not "over 10"
    c = contact_loss_update(c, req, miss)
    assert contact_lost(c, 10)[0]
    c = contact_loss_update(c, req, torch.tensor([[True, False]]))  # contact back: reset
    assert c.tolist() == [[0, 0]]
    c = contact_loss_update(c, torch.tensor([[False, False]]), miss)  # not required: reset
    assert c.tolist() == [[0, 0]]


def test_physics_guard():
    lin = torch.zeros((3, 52, 3))
    ang = torch.zeros((3, 52, 3))
    lin[1, 5, 0] = 101.0
    ang[2, 0, 0] = float("nan")
    finite = torch.tensor([True, True, True])
    assert physics_failed(finite, lin, ang, 100.0).tolist() == [False, True, True]
    zero = torch.zeros((3, 52, 3))
    assert physics_failed(torch.tensor([False, True, True]), zero, zero, 100.0).tolist() == [True, False, False]


def test_step_failures_disabled():
    cfg = TerminationConfig(enabled=False)
    out = step_failures(torch.zeros((2, 52, 3)), torch.ones((2, 52, 3)), torch.zeros((2, 4, 3)),
                        torch.ones((2, 4, 3)), torch.full((2, 2), 99), torch.zeros(2), cfg)
    assert set(out) == set(RULES) and not any(v.any() for v in out.values())


def test_first_failure_sequence():
    t = 30
    ref_j = np.zeros((t, 52, 3))
    sim_j = np.zeros((t, 52, 3))
    sim_j[20:, :, 0] = 0.6  # joints rule from step 20
    ref_o = np.zeros((t, 8, 3))
    sim_o = np.zeros((t, 8, 3))
    sim_o[25:, :, 2] = 0.51  # object rule from step 25
    ref_c = np.zeros((t, 2), bool)
    ref_c[3:, 1] = True
    hc = np.zeros((t, 2), bool)  # right hand never touches: missing from step 3, > 10 at step 13
    root = np.full(t, 0.9)
    out = first_failure(sim_j, ref_j, sim_o, ref_o, hc, ref_c, root, TerminationConfig())
    assert out == {"object": 25, "contact": 13, "root_height": None, "joints": 20}
    assert earliest_failure(out) == 13
    ok = first_failure(ref_j, ref_j, ref_o, ref_o, ref_c, ref_c, root, TerminationConfig())
    assert earliest_failure(ok) is None
