"""Behaviour cloning: returns formula, the held-out split, and cloning a replayed demonstration
lowers the held-out action error of the untrained actor, the same way for the same seed."""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np
import pytest
import torch

from repho.assets.scene import build_scene
from repho.data.example import generate_example
from repho.presets import resolve
from repho.rl.bc import clone_demonstrations, demonstration_returns, discounted_returns, split_pairs
from repho.rl.config import BCConfig
from repho.rl.demonstrations import actions_for_targets, reached_hinges, replay_demonstration
from repho.rl.ppo import PPOAgent
from repho.sim.factory import make_backend
from repho.task.config import ActionConfig
from repho.task.env import TrackingEnv
from repho.task.reference import build_reference

FRAMES = 24
BC = BCConfig(epochs=60, batch_size=8, lr=1e-3, critic_lr=1e-2, held_out=0.2, seed=0)


def test_discounted_returns_formula():
    r = np.array([1.0, 2.0, 3.0])
    got = discounted_returns(r, np.zeros(3, dtype=bool), 0.5, 8.0)
    np.testing.assert_allclose(got, [1 + 0.5 * (2 + 0.5 * (3 + 0.5 * 8)), 2 + 0.5 * (3 + 0.5 * 8), 3 + 0.5 * 8])
    stop = discounted_returns(r, np.array([False, True, False]), 0.5, 8.0)  # no bootstrap over a termination
    np.testing.assert_allclose(stop, [1 + 0.5 * 2, 2, 3 + 0.5 * 8])


def test_split_keeps_one_pair_each_side():
    train, held = split_pairs(10, 0.2, 3)
    assert len(held) == 2 and len(train) == 8 and not set(train) & set(held)
    assert sorted([*train, *held]) == list(range(10))
    assert len(split_pairs(3, 0.01, 0)[1]) == 1 and len(split_pairs(2, 0.99, 0)[0]) == 1
    assert len(split_pairs(10, 0.0, 0)[1]) == 0
    assert not np.array_equal(split_pairs(50, 0.2, 0)[1], split_pairs(50, 0.2, 1)[1])


@functools.lru_cache(maxsize=1)
def _demo():
    """24 frames of the example replayed in absolute mode: the actions (PD targets / pi) follow
    the reference pose, which the observation's future blocks carry, plus smooth offsets."""
    cfg = resolve("cpu")
    seq = generate_example().slice(0, FRAMES)
    scene = build_scene(seq, cfg.scene)
    ref = build_reference(seq, scene, cfg.task)
    t = np.linspace(0, 1, FRAMES - 1)[:, None]
    offsets = 0.05 * np.sin(2 * np.pi * t + np.linspace(0, 3, 153)[None])
    targets = ref.hinge[0, 1:].reshape(FRAMES - 1, -1).double().numpy() + offsets
    start = ref.kinematic_states(np.array([0]), 1)[0]
    task = dataclasses.replace(cfg.task, action=ActionConfig(mode="absolute", scale=math.pi))
    env = TrackingEnv(make_backend(scene, 1, cfg.sim), ref, task)
    try:
        frames = np.arange(FRAMES)
        fit = actions_for_targets(targets, reached_hinges(env, frames[1:], 1), task.action, env.action_dim)
        demo = replay_demonstration(env, start, frames, 1, fit.actions)
    finally:
        env.backend.close()
    rl = dataclasses.replace(cfg.rl, actor_hidden=(64,), critic_hidden=(64,), precision="float32")
    return demo, rl


def _clone(seed_torch: int, bc: BCConfig):
    demo, rl = _demo()
    torch.manual_seed(seed_torch)
    agent = PPOAgent(demo.obs.shape[1], demo.actions.shape[1], rl)
    return agent, clone_demonstrations(agent, [demo], bc)


def test_cloning_lowers_the_held_out_action_error():
    agent, report = _clone(0, BC)
    assert report.pairs_train + report.pairs_held_out == FRAMES - 1 and report.pairs_held_out == 5
    assert report.action_rmse_after < 0.5 * report.action_rmse_before
    assert report.train_action_rmse_after < report.action_rmse_before
    assert report.value_rmse_after < report.value_rmse_before
    assert len(report.held_out_curve) == BC.epochs
    assert float(agent.normalizer.count) == report.pairs_train  # fitted on the training pairs only


def test_cloning_is_deterministic_for_a_seed():
    a, ra = _clone(0, BC)
    b, rb = _clone(0, BC)
    assert ra.action_rmse_after == rb.action_rmse_after and ra.held_out_curve == rb.held_out_curve
    for key, value in a.actor.state_dict().items():
        assert torch.equal(value, b.actor.state_dict()[key]), key
    _, rc = _clone(0, dataclasses.replace(BC, seed=1))
    assert rc.held_out_curve != ra.held_out_curve


def test_returns_bootstrap_the_demonstrations_end():
    from repho.rl.demonstrations import Demonstration

    rewards = np.array([0.9, 0.8, 0.5, 0.4])
    demo = Demonstration(np.zeros((4, 2), np.float32), np.zeros((4, 3)), rewards, np.arange(5), np.zeros((5, 1)), 1,
                         np.zeros(4, dtype=bool), np.zeros(4, dtype=bool))
    g = demonstration_returns(demo, 0.99, 2)
    tail = 0.45 / 0.01  # the tracker's last state is alive: bootstrapped like a truncation
    assert g[-1] == pytest.approx(0.4 + 0.99 * tail) and g[0] == pytest.approx(0.9 + 0.99 * g[1])
    fell = dataclasses.replace(demo, terminated=np.array([False, False, False, True]))
    assert demonstration_returns(fell, 0.99, 2)[-1] == pytest.approx(0.4)


def test_bc_config_rejects_bad_values():
    from repho.errors import RephoError

    with pytest.raises(RephoError):
        BCConfig(held_out=1.0)
    with pytest.raises(RephoError):
        BCConfig(batch_size=0)
