"""GAE against hand computations: a truncation (bootstrap) and a termination mid-horizon."""

import torch

from repho.rl.gae import compute_gae


def test_gae_truncation_bootstraps_and_termination_does_not():
    # two envs, H = 3, gamma = lambda = 0.5; both end at t = 1 (env 0 truncated, env 1 terminated)
    rewards = torch.ones(3, 2)
    values = torch.full((3, 2), 2.0)
    next_values = torch.tensor([[2.0, 2.0], [10.0, 10.0], [4.0, 4.0]])
    terminated = torch.tensor([[False, False], [False, True], [False, False]])
    done = torch.tensor([[False, False], [True, True], [False, False]])
    adv, ret = compute_gae(rewards, values, next_values, terminated, done, gamma=0.5, lam=0.5)
    # env 0: deltas 1+1-2=0, 1+5-2=4, 1+2-2=1 -> A2=1, A1=4 (chain cut), A0=0+0.25*4=1
    # env 1: deltas 0, 1+0-2=-1 (no bootstrap), 1 -> A2=1, A1=-1, A0=0.25*-1=-0.25
    expected = torch.tensor([[1.0, -0.25], [4.0, -1.0], [1.0, 1.0]])
    torch.testing.assert_close(adv, expected)
    torch.testing.assert_close(ret, expected + 2.0)


def test_gae_without_dones_matches_discounted_sum():
    # lambda = 1: A_t = sum_k gamma^k r_{t+k} + gamma^(H-t) V_last - V_t
    gamma = 0.9
    rewards = torch.tensor([[1.0], [2.0], [3.0]])
    values = torch.tensor([[0.5], [0.25], [1.0]])
    next_values = torch.tensor([[0.25], [1.0], [2.0]])
    no = torch.zeros(3, 1, dtype=torch.bool)
    adv, _ = compute_gae(rewards, values, next_values, no, no, gamma=gamma, lam=1.0)
    a0 = 1 + gamma * 2 + gamma**2 * 3 + gamma**3 * 2.0 - 0.5
    a2 = 3 + gamma * 2.0 - 1.0
    torch.testing.assert_close(adv[0, 0], torch.tensor(a0))
    torch.testing.assert_close(adv[2, 0], torch.tensor(a2))
