"""The two trackers of the recovery pass the same contract (recovery/tracker.py): the PPO policy on
the toy env and the sampling tracker on a few frames of the built-in example."""

from __future__ import annotations

import functools

import numpy as np
import pytest
import torch
from recovery_toy_env import ToyRecoveryEnv

from repho.assets.scene import build_scene
from repho.control.candidates import make_simulator
from repho.control.config import TrackerConfig
from repho.data.example import generate_example
from repho.presets import resolve
from repho.recovery.search_tracker import SearchTracker
from repho.recovery.tracker import PolicyTracker
from repho.rl.config import PPOConfig
from repho.rl.ppo import PPOAgent
from repho.sim.config import SimConfig
from repho.sim.factory import make_backend
from repho.sim.state import StateLayout
from repho.task.reference import StateTargets, build_reference

T = 10


class _Policy:
    """PolicyTracker on the toy env; a start 5 units off the curve breaks its deviation rule."""

    def __init__(self):
        torch.manual_seed(0)
        ppo = PPOConfig(num_envs=1, horizon=4, minibatch_size=4, actor_hidden=(8,), critic_hidden=(8,))
        envs = {d: ToyRecoveryEnv(1, T, terminations=True) for d in (1, -1)}
        agents = {d: PPOAgent(envs[1].obs_dim, envs[1].action_dim, ppo) for d in (1, -1)}
        self.tracker = PolicyTracker(envs, agents, T)
        self.kin = envs[1].kinematic

    def state(self, frame, direction):
        return self.kin[frame].copy()

    def broken(self, frame, direction):
        return self.kin[frame] + 5.0


class _Search:
    """SearchTracker on the example; a start with the object 1 m away breaks the object rule."""

    def __init__(self):
        cfg = resolve("cpu")
        seq = generate_example().slice(0, T)
        scene = build_scene(seq, cfg.scene)
        self.layout = StateLayout.from_scene(scene)
        self.ref = build_reference(seq, scene, cfg.task)
        tc = TrackerConfig(samples=16, elites=4, window=3, lookahead=3, rounds=1, retries=0, max_backtracks=0)
        backend = make_backend(scene, tc.samples, SimConfig())
        sim = make_simulator(backend, scene, self.ref, cfg.task, tc, cfg.sim.substeps)
        self.tracker = SearchTracker(sim, tc, self.ref, StateTargets(scene), self.layout.qvel, lambda s: s,
                                     cfg.task.contact_point_distance, seed=0)

    def state(self, frame, direction):
        return self.ref.kinematic_states(np.array([frame]), direction)[0]

    def broken(self, frame, direction):
        s = self.state(frame, direction)
        s[self.layout.qpos.start + self.layout.object_qpos] += 1.0
        return s


@functools.lru_cache(maxsize=None)
def _impl(name):
    return {"policy": _Policy, "sampling": _Search}[name]()


IMPLS = ["policy", "sampling"]


def _check_shapes(run, n):
    assert run.rollout.states.shape[0] == n and run.rollout.rewards.shape == (n - 1,)
    assert run.rollout.cps.shape == (n, 32) and run.rollout.cps.dtype == np.int32
    assert run.joints.shape == (n, 52, 3) and run.hand_contact.shape == (n, 2)
    assert run.object_points.shape[0] == n and np.isfinite(run.rollout.states).all()


@pytest.mark.parametrize("name", IMPLS)
def test_a_rollout_starts_from_the_given_state_and_respects_max_steps(name):
    impl = _impl(name)
    start = impl.state(2, 1)
    run = impl.tracker.rollout(2, start, 1, 4)
    assert run.rollout.frames.tolist() == [2, 3, 4, 5, 6] and not run.terminated
    np.testing.assert_array_equal(run.rollout.states[0], start)
    _check_shapes(run, 5)


@pytest.mark.parametrize("name", IMPLS)
def test_a_backward_rollout_runs_down_to_frame_0(name):
    impl = _impl(name)
    run = impl.tracker.rollout(T - 1, impl.state(T - 1, -1), -1, 100)
    assert run.rollout.frames.tolist() == list(range(T - 1, -1, -1)) and not run.terminated
    assert run.rollout.direction == -1
    _check_shapes(run, T)


@pytest.mark.parametrize("name", IMPLS)
def test_a_start_that_breaks_an_s6_rule_ends_the_rollout_early_with_its_rule(name):
    impl = _impl(name)
    run = impl.tracker.rollout(0, impl.broken(0, 1), 1, 100)
    assert run.terminated and run.causes and run.rollout.t_end < T - 1
    _check_shapes(run, len(run.rollout.frames))
