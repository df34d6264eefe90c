"""Rollout storage of one horizon: H steps x E envs, filled step by step, read as minibatches."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import torch


@dataclass
class Minibatch:
    """Flat samples of one gradient step (N = minibatch size)."""

    obs: torch.Tensor
    """(N, obs_dim) normalised observations."""
    actions: torch.Tensor
    """(N, A) actions taken."""
    old_log_prob: torch.Tensor
    """(N,) log-probability under the policy that collected them."""
    old_mean: torch.Tensor
    """(N, A) action mean of the policy that collected them (for the exact KL)."""
    advantages: torch.Tensor
    """(N,) GAE advantages (normalised when the config says so)."""
    returns: torch.Tensor
    """(N,) value targets."""


class RolloutStorage:
    """Tensors ``(H, E, ...)`` of one horizon; step t is written with :meth:`add`."""

    def __init__(self, horizon: int, num_envs: int, obs_dim: int, action_dim: int, device: str) -> None:
        shape = (horizon, num_envs)
        self.horizon, self.num_envs = horizon, num_envs
        self.obs = torch.zeros(*shape, obs_dim, device=device)
        self.actions = torch.zeros(*shape, action_dim, device=device)
        self.log_prob = torch.zeros(shape, device=device)
        self.mean = torch.zeros(*shape, action_dim, device=device)
        self.log_std = torch.zeros(action_dim, device=device)
        """(A,) log-std of the collecting policy (one per horizon: it changes only in updates)."""
        self.values = torch.zeros(shape, device=device)
        self.next_values = torch.zeros(shape, device=device)
        self.rewards = torch.zeros(shape, device=device)
        self.terminated = torch.zeros(shape, dtype=torch.bool, device=device)
        self.done = torch.zeros(shape, dtype=torch.bool, device=device)
        self.advantages = torch.zeros(shape, device=device)
        self.returns = torch.zeros(shape, device=device)

    def add(
        self, t: int, obs: torch.Tensor, actions: torch.Tensor, log_prob: torch.Tensor,
        rewards: torch.Tensor, terminated: torch.Tensor, done: torch.Tensor, mean: torch.Tensor,
    ) -> None:
        """Write step ``t``: all arguments are ``(E, ...)``. The critic values (:attr:`values`,
        :attr:`next_values`) are filled for the whole horizon once it is collected."""
        self.obs[t] = obs
        self.actions[t] = actions
        self.log_prob[t] = log_prob
        self.mean[t] = mean
        self.rewards[t] = rewards
        self.terminated[t] = terminated
        self.done[t] = done

    def minibatches(self, minibatch_size: int, mini_epochs: int) -> Iterator[Minibatch]:
        """``mini_epochs`` random permutations of the H x E samples, cut in minibatches.

        The permutations come from torch's CPU generator whatever the storage's device, so an update
        from the same generator state takes the same minibatches on a GPU as on the CPU
        (tests/test_device_paths.py compares the two)."""
        n = self.horizon * self.num_envs
        flat = (
            self.obs.reshape(n, -1), self.actions.reshape(n, -1), self.log_prob.reshape(n),
            self.mean.reshape(n, -1), self.advantages.reshape(n), self.returns.reshape(n),
        )
        for _ in range(mini_epochs):
            order = torch.randperm(n).to(self.obs.device)
            for start in range(0, n, minibatch_size):
                idx = order[start:start + minibatch_size]
                yield Minibatch(*(x[idx] for x in flat))
