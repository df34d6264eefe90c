"""The runner on the real TrackingEnv (kinematic stand-in backend from the task tests): one epoch
collects, resets through RSI, logs the env's reward terms and termination causes, and updates."""

import numpy as np
import torch
from task_kinematic_backend import KinematicBackend, kinematic_reference, standing_sequence

from repho.rl.config import PPOConfig
from repho.rl.evaluate import track_from
from repho.rl.ppo import PPOAgent
from repho.rl.runner import Runner
from repho.rl.samplers import UniformStartSampler
from repho.task.config import TaskConfig
from repho.task.env import TrackingEnv


def test_one_epoch_on_tracking_env():
    torch.manual_seed(0)
    task = TaskConfig()
    reference = kinematic_reference(standing_sequence(20), task)
    cfg = PPOConfig(num_envs=4, horizon=8, minibatch_size=16, mini_epochs=1, actor_hidden=(32,), critic_hidden=(32,),
                    max_episode_length=task.termination.max_episode_length)
    env = TrackingEnv(KinematicBackend(reference, cfg.num_envs), reference, task)
    agent = PPOAgent(env.obs_dim, env.action_dim, cfg)
    states = reference.kinematic_states(np.arange(reference.num_frames), 1)
    runner = Runner(env, agent, UniformStartSampler(states, 0, reference.num_frames - 2), cfg)
    runner.start()
    stats = runner.train_epoch()
    for key in ("reward_terms/h", "reward_terms/o", "termination/end", "loss/actor", "kl"):
        assert key in stats.scalars, key
    assert np.isfinite(stats.scalars["loss/critic"])
    one = TrackingEnv(KinematicBackend(reference, 1), reference, task)
    result = track_from(one, agent, states[0], reference.num_frames)
    assert 0.0 <= result.fraction_tracked <= 1.0
