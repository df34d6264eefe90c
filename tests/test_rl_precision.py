"""bfloat16 hidden layers (PPOConfig.precision): resolution, float32 outputs, PPO ratios stay exact enough."""

import pytest
import torch
from rl_toy_env import ToyTrackingEnv

from repho.errors import RephoError
from repho.rl.config import PPOConfig
from repho.rl.networks import Critic, GaussianActor
from repho.rl.ppo import PPOAgent
from repho.rl.precision import native_bf16, use_bf16
from repho.rl.runner import Runner
from repho.rl.samplers import UniformStartSampler

CPU = torch.device("cpu")


def test_precision_resolution():
    assert not use_bf16("float32", CPU) and use_bf16("bfloat16", CPU)
    assert use_bf16("auto", CPU) == native_bf16(CPU)
    assert PPOConfig.paper().precision == "float32"  # InterMimic's rl_games: mixed_precision False
    assert PPOConfig.cpu().precision == "auto"
    with pytest.raises(RephoError, match="rl.precision"):
        PPOConfig(precision="float16")


def _actor_pair(obs_dim=40, action_dim=7):
    torch.manual_seed(0)
    fp32 = GaussianActor(obs_dim, action_dim, (64, 32), "relu", -2.9, False)
    bf16 = GaussianActor(obs_dim, action_dim, (64, 32), "relu", -2.9, False, bf16=True)
    bf16.load_state_dict(fp32.state_dict())
    return fp32, bf16


def test_bf16_actor_and_critic_give_float32_outputs_close_to_float32():
    fp32, bf16 = _actor_pair()
    obs = torch.randn(128, 40)
    mean32, mean16 = fp32(obs), bf16(obs)
    assert mean16.dtype == torch.float32
    # bfloat16 keeps 8 mantissa bits: ~0.4 % per rounding, a few roundings deep
    assert (mean16 - mean32).abs().max() < 0.03 * mean32.abs().max()
    assert (mean16 - mean32).abs().max() > 0  # it really ran in lower precision
    critic = Critic(40, (64, 32), "relu", bf16=True)
    value = critic(obs)
    assert value.shape == (128,) and value.dtype == torch.float32


def test_bf16_gradients_reach_every_layer_in_float32():
    _, bf16 = _actor_pair()
    bf16(torch.randn(64, 40)).square().sum().backward()
    for name, p in bf16.named_parameters():
        assert p.dtype == torch.float32 and p.grad is not None and p.grad.dtype == torch.float32, name
        assert torch.isfinite(p.grad).all() and p.grad.abs().sum() > 0, name


def test_bf16_log_probs_do_not_depend_on_the_batch():
    # the runner acts on E rows, the update re-evaluates them in minibatches of another size: the
    # PPO ratio of an unchanged policy must stay ~1 (clip epsilon is 0.2)
    _, bf16 = _actor_pair(obs_dim=300, action_dim=153)
    obs = torch.randn(1024, 300).clamp(-5, 5)
    with torch.no_grad():
        mean_small = torch.cat([bf16(obs[i:i + 64]) for i in range(0, 1024, 64)])
        actions = bf16.sample(mean_small)
        diff = bf16.log_prob(bf16(obs), actions) - bf16.log_prob(mean_small, actions)
    assert diff.abs().max() < 0.05, float(diff.abs().max())


def test_bf16_agent_learns_the_toy_problem():
    cfg = PPOConfig(num_envs=32, horizon=32, minibatch_size=512, mini_epochs=4, actor_hidden=(64, 64),
                    critic_hidden=(64, 64), actor_lr=3e-3, critic_lr=3e-3, init_log_std=-1.0,
                    max_episode_length=60, seed=0, precision="bfloat16")
    torch.manual_seed(0)
    env = ToyTrackingEnv(cfg.num_envs)
    agent = PPOAgent(env.obs_dim, env.action_dim, cfg)
    assert agent.precision == "bfloat16"
    runner = Runner(env, agent, UniformStartSampler(env.reference_states(), 0, env.num_frames - 2), cfg)
    rewards = []
    runner.train(20, on_epoch=lambda stats, progress: rewards.append(stats.scalars["reward/mean"]))
    assert sum(rewards[-5:]) / 5 > sum(rewards[:5]) / 5 + 0.3, rewards


def test_bf16_no_grad_copy_matches_autocast_and_follows_updates():
    _, actor = _actor_pair()
    obs = torch.randn(32, 40)
    with torch.no_grad():
        frozen = actor(obs)
    tracked = actor(obs)  # autocast path (gradients on)
    torch.testing.assert_close(frozen, tracked.detach(), rtol=0, atol=0)
    with torch.no_grad():
        actor.mean_net[0].weight.add_(0.5)  # like an optimiser step
        changed = actor(obs)
    torch.testing.assert_close(changed, actor(obs).detach(), rtol=0, atol=0)
    assert not torch.equal(changed, frozen)
    assert all("bf16" not in key for key in actor.state_dict())
