"""A short learning run on the toy tracking problem: the mean reward must rise (< 1 minute)."""

import torch
from rl_toy_env import ToyTrackingEnv

from repho.rl.config import PPOConfig
from repho.rl.ppo import PPOAgent
from repho.rl.runner import Runner
from repho.rl.samplers import UniformStartSampler


def test_reward_rises_on_toy_tracking():
    # Table S.3's method with learning rates and std sized for a 4-D toy problem and 25 epochs
    cfg = PPOConfig(num_envs=32, horizon=32, minibatch_size=512, mini_epochs=4, actor_hidden=(64, 64),
                    critic_hidden=(64, 64), actor_lr=3e-3, critic_lr=3e-3, init_log_std=-1.0,
                    max_episode_length=60, seed=0)
    torch.manual_seed(0)
    env = ToyTrackingEnv(cfg.num_envs)
    agent = PPOAgent(env.obs_dim, env.action_dim, cfg)
    runner = Runner(env, agent, UniformStartSampler(env.reference_states(), 0, env.num_frames - 2), cfg)
    rewards = []
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # tiny nets: one thread is ~5x faster than two contended ones
    try:
        runner.train(25, on_epoch=lambda stats, progress: rewards.append(stats.scalars["reward/mean"]))
    finally:
        torch.set_num_threads(threads)
    first, last = sum(rewards[:5]) / 5, sum(rewards[-5:]) / 5
    assert last > first + 0.3, (first, last)


def _toy_runner(**overrides):
    cfg = PPOConfig(num_envs=16, horizon=16, minibatch_size=64, mini_epochs=2, actor_hidden=(32,),
                    critic_hidden=(32,), max_episode_length=60, seed=0, **overrides)
    torch.manual_seed(0)
    env = ToyTrackingEnv(cfg.num_envs)
    agent = PPOAgent(env.obs_dim, env.action_dim, cfg)
    return Runner(env, agent, UniformStartSampler(env.reference_states(), 0, env.num_frames - 2), cfg), agent


def test_adaptive_lr_follows_the_kl():
    # a KL target no update can meet drives the actor rate to its floor; one every update meets, to its ceiling
    runner, agent = _toy_runner(lr_schedule="adaptive", actor_lr=1e-3, desired_kl=1e-12, lr_bounds=(1e-5, 1e-2))
    runner.train(2)
    assert agent.actor_lr == 1e-5
    runner, agent = _toy_runner(lr_schedule="adaptive", actor_lr=1e-3, desired_kl=1e6, lr_bounds=(1e-5, 1e-2))
    runner.train(2)
    assert agent.actor_lr == 1e-2
    runner, agent = _toy_runner(actor_lr=1e-3, desired_kl=1e-12)  # constant: the KL is ignored
    runner.start()
    stats = runner.train_epoch()
    assert agent.actor_lr == 1e-3 and stats.scalars["kl"] > 0.0


def test_actor_output_gain_scales_the_initial_mean():
    obs = torch.randn(64, 8)
    means = {}
    for gain in (1.0, 0.01):
        torch.manual_seed(0)
        agent = PPOAgent(8, 3, PPOConfig(num_envs=16, horizon=16, minibatch_size=64, actor_hidden=(32,),
                                         critic_hidden=(32,), actor_output_gain=gain))
        means[gain] = agent.act(obs, deterministic=True)[0]
    torch.testing.assert_close(means[0.01], 0.01 * means[1.0])
