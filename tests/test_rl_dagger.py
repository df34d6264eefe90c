"""DAgger: a policy rollout's states labelled by short sampling-tracker searches add pairs whose
actions reproduce the search's first PD target."""

from __future__ import annotations

import dataclasses

import numpy as np
import torch

from repho.assets.scene import build_scene
from repho.control.candidates import make_simulator
from repho.control.config import TrackerConfig
from repho.control.search import SamplingTracker, new_search, result_of
from repho.data.example import generate_example
from repho.presets import resolve
from repho.rl.bc import behaviour_clone
from repho.rl.config import BCConfig, DAggerConfig
from repho.rl.dagger import label_states, rollout_policy
from repho.rl.demonstrations import reached_hinges
from repho.rl.ppo import PPOAgent
from repho.sim.factory import make_backend
from repho.task.actions import pd_targets
from repho.task.env import TrackingEnv
from repho.task.reference import build_reference

FRAMES = 10
SMALL = TrackerConfig(samples=16, elites=4, window=3, lookahead=3, rounds=2)


def test_a_dagger_round_adds_labelled_pairs():
    cfg = resolve("cpu")
    seq = generate_example().slice(0, FRAMES)
    scene = build_scene(seq, cfg.scene)
    ref = build_reference(seq, scene, cfg.task)
    env = TrackingEnv(make_backend(scene, 1, cfg.sim), ref, cfg.task)
    search_backend = make_backend(scene, SMALL.samples, cfg.sim)
    try:
        torch.manual_seed(0)
        rl = dataclasses.replace(cfg.rl, actor_hidden=(16,), critic_hidden=(16,))
        agent = PPOAgent(env.obs_dim, env.action_dim, rl)
        start = ref.kinematic_states(np.array([0]), 1)[0]
        rollout = rollout_policy(env, agent, start, 0, 1, max_steps=6)
        assert len(rollout.frames) == 6 and list(rollout.frames) == list(range(6))
        np.testing.assert_array_equal(rollout.states[0], start)
        assert rollout.frames_tracked == 6 - int(rollout.terminated[-1])
        tracker = SamplingTracker(make_simulator(search_backend, scene, ref, cfg.task, SMALL, cfg.sim.substeps), SMALL)
        dagger = DAggerConfig(label_every=2, search_frames=3, seed=4)
        labels = label_states(tracker, env, rollout, rl.gamma, dagger)
        assert labels.tried == 3 and len(labels.index) == 3 and list(labels.index) == [0, 2, 4]
        np.testing.assert_array_equal(labels.obs, rollout.obs[[0, 2, 4]])
        # each label is the first PD target of a search from that state, in the env's action mode
        k = 2
        want = result_of(tracker.run(new_search(rollout.states[k], k, FRAMES - 1, 1, dagger.seed + k),
                                     max_frames=3)).targets[0]
        nxt = reached_hinges(env, np.array([k + 1]), 1)
        got = pd_targets(torch.as_tensor(labels.actions[1:2]), nxt, cfg.task.action)
        np.testing.assert_array_equal(got[0].numpy(), want)
        # the aggregate grows by the labels, and cloning runs on it
        demo_obs = rollout.obs[:1]
        obs = np.concatenate([demo_obs, labels.obs])
        assert obs.shape[0] == 1 + 3
        report = behaviour_clone(agent, obs, np.concatenate([np.zeros((1, env.action_dim)), labels.actions]),
                                 np.concatenate([np.zeros(1), labels.returns]), BCConfig(epochs=2, held_out=0.25))
        assert report.pairs_train + report.pairs_held_out == 4
    finally:
        env.backend.close()
        search_backend.close()


def test_a_label_search_centred_on_the_policy_keeps_its_action_when_it_samples_nothing_else():
    """With every offset sigma 0 all candidates are the start plan: a search centred on the policy
    (``centre_on_policy``) labels each state with the policy's own action; one centred on the
    reference labels it with the reference's targets (action 0 in the relative mode)."""
    from repho.control.config import OffsetSigmas
    from repho.control.state_io import search_state_from_arrays, search_state_arrays
    from repho.rl.dagger import policy_plan

    cfg = resolve("cpu")
    seq = generate_example().slice(0, FRAMES)
    scene = build_scene(seq, cfg.scene)
    ref = build_reference(seq, scene, cfg.task)
    env = TrackingEnv(make_backend(scene, 1, cfg.sim), ref, cfg.task)
    still = dataclasses.replace(SMALL, samples=4, elites=2, rounds=1, sigmas=OffsetSigmas(0, 0, 0, 0, 0, 0, 0),
                                start_velocity_windows=())  # its searches start from simulated states
    search_backend = make_backend(scene, still.samples, cfg.sim)
    try:
        torch.manual_seed(0)
        rl = dataclasses.replace(cfg.rl, actor_hidden=(16,), critic_hidden=(16,), actor_output_gain=8.0)
        agent = PPOAgent(env.obs_dim, env.action_dim, rl)
        rollout = rollout_policy(env, agent, ref.kinematic_states(np.array([0]), 1)[0], 0, 1, max_steps=4)
        assert np.abs(rollout.actions).max() > 0.05  # the policy does act (a visible offset)
        tracker = SamplingTracker(make_simulator(search_backend, scene, ref, cfg.task, still, cfg.sim.substeps), still)
        plan = policy_plan(tracker, env, rollout, 1)
        searched = new_search(rollout.states[1], 1, FRAMES - 1, 1, 0, plan)
        np.testing.assert_array_equal(search_state_from_arrays(search_state_arrays(searched), "<t>").start_plan, plan)
        centred = label_states(tracker, env, rollout, rl.gamma, DAggerConfig(search_frames=3, centre_on_policy=True))
        plain = label_states(tracker, env, rollout, rl.gamma, DAggerConfig(search_frames=3))
        assert len(centred.index) >= 2 and len(plain.index) >= 2
        applied = np.clip(rollout.actions[centred.index], -cfg.task.action.clip, cfg.task.action.clip)
        np.testing.assert_allclose(centred.actions, applied, atol=1e-9)  # the action the env applies
        np.testing.assert_allclose(plain.actions, 0.0, atol=1e-9)  # no load feed-forward on these frames
    finally:
        env.backend.close()
        search_backend.close()
