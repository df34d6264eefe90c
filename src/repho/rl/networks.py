"""Actor (Gaussian policy with an MLP mean) and critic (MLP value) networks (separate, as InterMimic)."""

from __future__ import annotations

import math

import torch
from torch import nn

_ACTIVATIONS = {"relu": nn.ReLU, "elu": nn.ELU, "tanh": nn.Tanh}


def mlp(in_dim: int, hidden: tuple[int, ...], out_dim: int, activation: str) -> nn.Sequential:
    """Linear layers ``in_dim -> hidden... -> out_dim`` with ``activation`` between them."""
    layers: list[nn.Module] = []
    last = in_dim
    for width in hidden:
        layers += [nn.Linear(last, width), _ACTIVATIONS[activation]()]
        last = width
    layers.append(nn.Linear(last, out_dim))
    return nn.Sequential(*layers)


class GaussianActor(nn.Module):
    """pi(a | s) = N(mu(s), diag(exp(log_std))^2); log_std fixed (a buffer) or learned (a parameter)."""

    def __init__(
        self, obs_dim: int, action_dim: int, hidden: tuple[int, ...], activation: str,
        init_log_std: float, learn_std: bool, output_gain: float = 1.0,
    ) -> None:
        super().__init__()
        self.mean_net = mlp(obs_dim, hidden, action_dim, activation)
        with torch.no_grad():  # output_gain < 1 starts the mean near 0 (see PPOConfig.actor_output_gain)
            self.mean_net[-1].weight.mul_(output_gain)
            self.mean_net[-1].bias.mul_(output_gain)
        log_std = torch.full((action_dim,), float(init_log_std))
        if learn_std:
            self.log_std = nn.Parameter(log_std)
        else:
            self.register_buffer("log_std", log_std)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """Action mean ``(N, A)`` for normalised observations ``(N, obs_dim)``."""
        return self.mean_net(obs)

    def log_prob(self, mean: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """``(N,)`` log-density of ``actions (N, A)`` under N(mean, std^2), summed over dims."""
        return gaussian_log_prob(mean, self.log_std.expand_as(mean), actions)

    def entropy(self, mean: torch.Tensor) -> torch.Tensor:
        """``(N,)`` entropy of the diagonal Gaussian."""
        log_std = self.log_std.expand_as(mean)
        return (0.5 + 0.5 * math.log(2 * math.pi) + log_std).sum(dim=-1)

    def sample(self, mean: torch.Tensor) -> torch.Tensor:
        """One action per row drawn with torch's global RNG."""
        return mean + torch.randn_like(mean) * self.log_std.exp()


def gaussian_log_prob(mean: torch.Tensor, log_std: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
    """``sum_i [-(x_i - mu_i)^2 / (2 sigma_i^2) - log sigma_i - log(2 pi) / 2]`` over the last dim."""
    z = (x - mean) * torch.exp(-log_std)
    return (-0.5 * z.square() - log_std - 0.5 * math.log(2 * math.pi)).sum(dim=-1)


class Critic(nn.Module):
    """V(s): an MLP from normalised observations to one value."""

    def __init__(self, obs_dim: int, hidden: tuple[int, ...], activation: str) -> None:
        super().__init__()
        self.net = mlp(obs_dim, hidden, 1, activation)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """``(N,)`` values."""
        return self.net(obs).squeeze(-1)
