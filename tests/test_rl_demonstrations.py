"""Demonstrations: PD targets -> actions of the env's mode, and their replay through TrackingEnv
reproduces the states the targets produced (bit-exactly in relative mode)."""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np
import pytest
import torch

from repho.assets.scene import build_scene
from repho.control.result import replay_controls
from repho.data.example import generate_example
from repho.presets import resolve
from repho.rl.demonstrations import actions_for_targets, reached_hinges, replay_demonstration
from repho.sim.factory import make_backend
from repho.task.actions import pd_targets
from repho.task.config import ActionConfig
from repho.task.env import TrackingEnv
from repho.task.reference import build_reference

FRAMES = 10


def test_pd_targets_formula_and_precision():
    a = torch.tensor([[0.5, -2.0, 7.0]], dtype=torch.float64).repeat(1, 51)
    ref = torch.linspace(-1, 1, 153, dtype=torch.float64)[None]
    rel = ActionConfig(mode="relative", scale=0.25, clip=5.0)
    got = pd_targets(a, ref, rel)
    want = ref + 0.25 * a.clamp(-5, 5)
    assert got.dtype == torch.float64 and torch.equal(got, want)
    assert pd_targets(a.float(), ref.float(), rel).dtype == torch.float32
    ab = ActionConfig(mode="absolute", scale=math.pi)
    assert torch.equal(pd_targets(a, None, ab), math.pi * a.clamp(-5, 5))
    fingers = pd_targets(a[:, :63], ref, rel)  # the 90 finger targets follow the reference
    assert torch.equal(fingers[:, 63:], ref[:, 63:]) and torch.equal(fingers[:, :63], want[:, :63])
    with pytest.raises(ValueError):
        pd_targets(a, None, rel)


def test_actions_reproduce_their_targets():
    rng = np.random.default_rng(1)
    ref = torch.as_tensor(rng.uniform(-2, 2, (20, 153)), dtype=torch.float32)
    targets = ref.double().numpy() + rng.normal(0, 0.2, (20, 153))
    rel = ActionConfig(mode="relative", scale=0.25)
    fit = actions_for_targets(targets, ref, rel, 153)
    assert fit.exact.all() and fit.max_error == 0.0 and not fit.clipped.any()
    np.testing.assert_allclose(fit.actions, (targets - ref.double().numpy()) / 0.25, rtol=0, atol=1e-12)
    # scale pi: a -> fl(pi a) skips float64 values, so some targets are one ulp off
    ab = actions_for_targets(targets, ref, ActionConfig(mode="absolute", scale=math.pi), 153)
    assert 0.0 < ab.max_error <= np.spacing(np.abs(targets).max())
    # a target beyond scale * clip is clipped by the env, and said so
    far = targets.copy()
    far[3, 7] = ref[3, 7].item() + 0.25 * 6.0
    clipped = actions_for_targets(far, ref, rel, 153)
    assert clipped.clipped.sum() == 1 and clipped.clipped[3, 7] and not clipped.exact[3] and clipped.exact.sum() == 19
    # fingers following the reference: a finger target off the reference cannot be reproduced
    on_ref = targets.copy()
    on_ref[:, 63:] = ref[:, 63:].double().numpy()
    assert actions_for_targets(on_ref, ref, rel, 63).exact.all()
    assert not actions_for_targets(targets, ref, rel, 63).exact.any()


@functools.lru_cache(maxsize=None)
def _problem(direction: int = 1):
    """The example's first frames and PD targets = reference + random offsets, with the states a
    plain backend replay of those targets gives (what a tracker's controls.npz holds); backward:
    from the last frame along the time-reversed reference."""
    cfg = resolve("cpu")
    seq = generate_example().slice(0, FRAMES)
    scene = build_scene(seq, cfg.scene)
    ref = build_reference(seq, scene, cfg.task)
    frames = np.arange(FRAMES) if direction == 1 else np.arange(FRAMES)[::-1].copy()
    d = 0 if direction == 1 else 1
    rng = np.random.default_rng(0)
    targets = ref.hinge[d, frames[1:]].reshape(FRAMES - 1, -1).double().numpy() + rng.normal(0, 0.05, (FRAMES - 1, 153))
    start = ref.kinematic_states(frames[:1], direction)[0]
    backend = make_backend(scene, 1, cfg.sim)
    try:
        states = replay_controls(backend, start, targets)
    finally:
        backend.close()
    return cfg, scene, ref, targets, states, frames


def _replay(mode: str, scale: float, fingers: str = "policy", direction: int = 1):
    cfg, scene, ref, targets, states, frames = _problem(direction)
    task = dataclasses.replace(cfg.task, action=ActionConfig(mode=mode, scale=scale, fingers=fingers))
    env = TrackingEnv(make_backend(scene, 1, cfg.sim), ref, task)
    try:
        fit = actions_for_targets(targets, reached_hinges(env, frames[1:], direction), task.action, env.action_dim)
        demo = replay_demonstration(env, states[0], frames, direction, fit.actions)
        # the observations are those the env gives stepping the actions (what a policy sees)
        first = env.reset(np.array([0]), frames[:1], states[:1], direction)
        out = env.step(torch.as_tensor(fit.actions[:1]))
    finally:
        env.backend.close()
    return fit, demo, states, first, out


@pytest.mark.parametrize("direction", [1, -1])
def test_relative_replay_reproduces_the_states_bit_exactly(direction):
    fit, demo, states, first, out = _replay("relative", 0.25, direction=direction)
    assert fit.exact.all() and demo.num_pairs == FRAMES - 1
    np.testing.assert_array_equal(demo.states, states)
    np.testing.assert_array_equal(demo.obs[0], first[0].numpy())
    np.testing.assert_array_equal(demo.obs[1], out.obs[0].numpy())
    assert demo.rewards[0] == pytest.approx(float(out.reward[0]), abs=0) and np.all(demo.rewards > 0)


def test_absolute_replay_is_within_float64_rounding():
    # scale pi cannot hit every float64 target: one ulp (1e-16 rad) per target, states within 1e-8
    fit, demo, states, _, _ = _replay("absolute", math.pi)
    assert fit.max_error <= 4.5e-16 and not fit.clipped.any()
    assert np.abs(demo.states - states).max() < 1e-8


def test_a_policys_float32_actions_drift_from_the_states():
    # why the demonstrations keep float64 actions: float32 targets are ~1e-7 rad off
    cfg, scene, ref, targets, states, frames = _problem()
    env = TrackingEnv(make_backend(scene, 1, cfg.sim), ref, cfg.task)
    try:
        fit = actions_for_targets(targets, reached_hinges(env, frames[1:], 1), cfg.task.action, env.action_dim)
        env.reset(np.array([0]), frames[:1], states[:1], 1)
        out = env.step(torch.as_tensor(fit.actions[:1]).float())
    finally:
        env.backend.close()
    assert np.abs(out.info["state"][0] - states[1]).max() > 0.0


def test_a_clipped_step_is_resynced_onto_the_tracked_state():
    # a target 2 rad off the reference is beyond the cpu preset's 0.25 x 5 = 1.25 rad: the env clips it
    cfg, scene, ref, targets, _, frames = _problem()
    far = targets.copy()
    far[4, 7] = ref.hinge[0, 5].reshape(-1)[7].item() + 2.0
    backend = make_backend(scene, 1, cfg.sim)
    try:
        tracked = replay_controls(backend, ref.kinematic_states(np.array([0]), 1)[0], far)
    finally:
        backend.close()
    env = TrackingEnv(make_backend(scene, 1, cfg.sim), ref, cfg.task)
    try:
        fit = actions_for_targets(far, reached_hinges(env, frames[1:], 1), cfg.task.action, env.action_dim)
        assert fit.clipped.sum() == 1 and fit.clipped[4, 7]
        applied = np.clip(fit.actions, -cfg.task.action.clip, cfg.task.action.clip)
        demo = replay_demonstration(env, tracked[0], frames, 1, applied, tracked)
        reset_obs = env.reset(np.array([0]), frames[5:6], tracked[5:6], 1)
    finally:
        env.backend.close()
    assert list(np.flatnonzero(demo.resynced)) == [4]
    np.testing.assert_array_equal(demo.states, tracked)  # back on the tracked states, exactly, after it
    np.testing.assert_array_equal(demo.obs[5], reset_obs[0].numpy())


def test_replay_refuses_mismatched_inputs():
    cfg, scene, ref, targets, states, frames = _problem()
    env = TrackingEnv(make_backend(scene, 1, cfg.sim), ref, cfg.task)
    try:
        with pytest.raises(ValueError):
            replay_demonstration(env, states[0], np.arange(FRAMES), 1, np.zeros((FRAMES - 2, 153)))
        with pytest.raises(ValueError):
            replay_demonstration(env, states[0], np.arange(FRAMES)[::-1], 1, np.zeros((FRAMES - 1, 153)))
    finally:
        env.backend.close()
