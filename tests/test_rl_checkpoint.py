"""Checkpoint save -> resume gives exactly the same next update as an uninterrupted run (CPU, fixed seed)."""

import dataclasses
import random

import numpy as np
import pytest
import torch
from rl_toy_env import ToyTrackingEnv

from repho.errors import RephoError
from repho.rl.checkpoint import load_checkpoint, save_checkpoint
from repho.rl.config import PPOConfig
from repho.rl.ppo import PPOAgent
from repho.rl.runner import Runner
from repho.rl.samplers import UniformStartSampler

CFG = PPOConfig(num_envs=8, horizon=8, minibatch_size=32, mini_epochs=2, actor_hidden=(16,), critic_hidden=(16,),
                max_episode_length=20, learn_std=True, seed=11)


def _build(precision="float32"):
    cfg = dataclasses.replace(CFG, precision=precision)
    env = ToyTrackingEnv(cfg.num_envs)
    agent = PPOAgent(env.obs_dim, env.action_dim, cfg)
    return agent, Runner(env, agent, UniformStartSampler(env.reference_states(), 0, env.num_frames - 2), cfg)


def _seed():
    torch.manual_seed(CFG.seed)
    np.random.seed(CFG.seed)
    random.seed(CFG.seed)


def _params(agent):
    return torch.cat([p.detach().flatten() for p in [*agent.actor.parameters(), *agent.critic.parameters()]])


@pytest.mark.parametrize("precision", ["float32", "bfloat16"])
def test_resume_gives_the_same_next_update(tmp_path, precision):
    _seed()
    agent_a, runner_a = _build(precision)
    runner_a.start()
    for _ in range(3):
        runner_a.train_epoch()
    expected = _params(agent_a)
    expected_norm = agent_a.normalizer.mean.clone()

    _seed()
    agent_b, runner_b = _build(precision)
    runner_b.start()
    for _ in range(2):
        runner_b.train_epoch()
    path = tmp_path / "ckpt.pt"
    save_checkpoint(path, {"policy": agent_b.state_dict()}, {"policy": runner_b.state_dict()}, {"epoch": 2})
    del agent_b, runner_b
    torch.manual_seed(999)  # a fresh process would have other RNG states

    agent_c, runner_c = _build(precision)
    payload = load_checkpoint(path)
    agent_c.load_state_dict(payload["agents"]["policy"])
    runner_c.load_state_dict(payload["runners"]["policy"])
    assert runner_c.epoch == 2 and payload["extra"]["epoch"] == 2
    runner_c.train_epoch()
    torch.testing.assert_close(_params(agent_c), expected, rtol=0, atol=0)
    torch.testing.assert_close(agent_c.normalizer.mean, expected_norm, rtol=0, atol=0)


def test_bad_checkpoint_is_a_user_error(tmp_path):
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(RephoError, match="bad.pt"):
        load_checkpoint(bad)
    with pytest.raises(RephoError, match="not found"):
        load_checkpoint(tmp_path / "missing.pt")
