"""track_from: frames tracked before the first failure, on the toy env with a policy that stands still."""

import numpy as np
import torch
from rl_toy_env import ToyTrackingEnv

from repho.rl.config import PPOConfig
from repho.rl.evaluate import track_from
from repho.rl.ppo import PPOAgent


def _still_agent(env):
    agent = PPOAgent(env.obs_dim, env.action_dim, PPOConfig(num_envs=1, horizon=1, minibatch_size=1,
                                                            actor_hidden=(8,), critic_hidden=(8,)))
    last = agent.actor.mean_net[-1]
    torch.nn.init.zeros_(last.weight)
    torch.nn.init.zeros_(last.bias)
    return agent


def test_fraction_tracked_counts_frames_before_the_failure():
    env = ToyTrackingEnv(2, num_frames=60)
    ref = env.reference_states()
    # standing still at ref[0]: the first frame whose mean deviation exceeds 0.5 fails
    fail = int(np.argmax(np.abs(ref - ref[0]).mean(axis=1) > 0.5))
    seen = []
    result = track_from(env, _still_agent(env), ref[0], env.num_frames, record=seen.append)
    assert result.failed and result.causes == ("deviation",)
    assert result.end_frame == fail and result.frames_tracked == fail - 1
    assert result.fraction_tracked == (fail - 1) / (env.num_frames - 1)
    assert len(seen) == fail


def test_backward_rollout_counts_down():
    env = ToyTrackingEnv(1, num_frames=60)
    ref = env.reference_states()
    start = 59
    fail = max(t for t in range(start) if np.abs(ref[t] - ref[start]).mean() > 0.5)
    result = track_from(env, _still_agent(env), ref[start], env.num_frames, start_frame=start, direction=-1)
    assert result.end_frame == fail and result.frames_tracked == start - fail - 1
    assert result.fraction_tracked == (start - fail - 1) / start
