"""Runner wiring on the toy env: resets through the sampler, hooks, time-limit truncation, bootstrap."""

import numpy as np
import torch
from rl_toy_env import ToyTrackingEnv

from repho.rl.config import PPOConfig
from repho.rl.ppo import PPOAgent
from repho.rl.runner import Runner
from repho.rl.samplers import UniformStartSampler


def _small_cfg(**kw) -> PPOConfig:
    base = dict(num_envs=8, horizon=16, minibatch_size=64, mini_epochs=2, actor_hidden=(32,), critic_hidden=(32,),
                max_episode_length=10, seed=3)
    base.update(kw)
    return PPOConfig(**base)


def _runner(cfg, hooks=()):
    torch.manual_seed(cfg.seed)
    env = ToyTrackingEnv(cfg.num_envs)
    agent = PPOAgent(env.obs_dim, env.action_dim, cfg)
    sampler = UniformStartSampler(env.reference_states(), 0, env.num_frames - 2)
    return env, agent, Runner(env, agent, sampler, cfg, hooks=hooks)


def test_collect_truncates_at_max_episode_length_and_bootstraps():
    records = []
    cfg = _small_cfg(init_log_std=-6.0)
    env, agent, runner = _runner(cfg, hooks=[records.append])
    runner.start()
    # start close to the reference and keep the policy still (tiny std): episodes end by the time limit
    # or the reference end, both truncations
    st = runner.collect()
    assert len(records) == cfg.horizon
    lengths = np.stack([r.episode_step for r in records])
    assert lengths.max() <= cfg.max_episode_length
    trunc = st.done & ~st.terminated
    assert bool(trunc.any())
    t, e = map(int, torch.nonzero(trunc)[0])
    if t + 1 < cfg.horizon:
        # a truncated step bootstraps from the pre-reset successor, not from the next episode's first value
        assert float(st.next_values[t, e]) != float(st.values[t + 1, e])
    stats = runner.update()
    assert stats.epoch == 1 and stats.env_steps == cfg.horizon * cfg.num_envs
    for key in ("reward/mean", "reward_terms/track", "termination/deviation", "episode/time_limit_share",
                "episode/length", "loss/actor", "loss/critic", "loss/bounds", "kl", "perf/steps_per_s",
                "perf/update_share"):
        assert key in stats.scalars, key
    assert 0.0 < stats.update_share < 1.0


def test_done_envs_restart_where_the_sampler_says():
    calls = []

    class FixedSampler:
        def __init__(self, states):
            self.states = states

        def __call__(self, env_ids, rng):
            calls.append(np.array(env_ids))
            frames = np.full(len(env_ids), 5)
            return frames, self.states[frames]

    cfg = _small_cfg(max_episode_length=3)
    env = ToyTrackingEnv(cfg.num_envs)
    agent = PPOAgent(env.obs_dim, env.action_dim, cfg)
    runner = Runner(env, agent, FixedSampler(env.reference_states()), cfg)
    runner.start()
    runner.collect()
    assert len(calls) > 1  # the initial reset plus resets of done envs
    assert (runner.start_frame == 5).all()


def test_values_of_the_horizon_equal_a_per_step_pass():
    """The critic runs once over the collected horizon: the values, the bootstrap of truncated steps
    (the pre-reset successor) and the last step's successor equal per-step critic passes."""
    records = []
    cfg = _small_cfg(init_log_std=-6.0, normalize_observations=False)
    env, agent, runner = _runner(cfg, hooks=[records.append])
    runner.start()
    st = runner.collect()
    for t in range(cfg.horizon):
        torch.testing.assert_close(st.values[t], agent.critic(st.obs[t]).detach())
    trunc = st.done & ~st.terminated
    assert bool(trunc.any())
    for t, e in torch.nonzero(trunc).tolist():
        successor = records[t].out.obs[e : e + 1]
        torch.testing.assert_close(st.next_values[t, e], agent.critic(successor).detach()[0])
    for t, e in torch.nonzero(~st.done[:-1]).tolist():
        assert float(st.next_values[t, e]) == float(st.values[t + 1, e])
    going = ~st.done[-1]
    torch.testing.assert_close(st.next_values[-1][going], agent.critic(runner.obs).detach()[going])
