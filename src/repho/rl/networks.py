"""Actor (Gaussian policy with an MLP mean) and critic (MLP value) networks (separate, as InterMimic).

Both take ``bf16``: their hidden layers then run in bfloat16 (:mod:`repho.rl.precision`) and the
output layer in float32, so action means, log-probabilities and values keep float32 resolution.
"""

from __future__ import annotations

import copy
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


class Bf16Hidden:
    """Runs an MLP's hidden layers in bfloat16 and its last layer in float32.

    With gradients on (the PPO update) the hidden layers run under ``torch.autocast``, which casts
    the float32 master weights on every call; without (acting, values), a bfloat16 copy of the
    hidden layers is kept and rebuilt only when a parameter changed (an optimiser step or
    ``load_state_dict`` bumps the tensors' version counters): 1.2 vs 2.3 ms per 64-row forward
    pass of the ``cpu`` actor on the 2-core machine. Both paths round the same way (tested).
    Not a module: the copy never enters a state dict.
    """

    def __init__(self) -> None:
        self._key: tuple[tuple[int, int], ...] | None = None
        self._copy: nn.Sequential | None = None

    def __call__(self, net: nn.Sequential, x: torch.Tensor) -> torch.Tensor:
        hidden = net[:-1]
        if torch.is_grad_enabled():
            with torch.autocast(x.device.type, dtype=torch.bfloat16):
                h = hidden(x)
        else:
            h = self._frozen(hidden)(x.to(torch.bfloat16))
        return net[-1](h.float())

    def _frozen(self, hidden: nn.Sequential) -> nn.Sequential:
        key = tuple((id(p), p._version) for p in hidden.parameters())
        if key != self._key:
            self._copy = copy.deepcopy(hidden).to(torch.bfloat16)
            self._key = key
        return self._copy


def run_mlp(net: nn.Sequential, x: torch.Tensor, bf16: Bf16Hidden | None) -> torch.Tensor:
    """``net(x)``, or through ``bf16`` (bfloat16 hidden layers, float32 last layer) when given."""
    return net(x) if bf16 is None else bf16(net, x)


class GaussianActor(nn.Module):
    """pi(a | s) = N(mu(s), diag(exp(log_std))^2); log_std fixed (a buffer) or learned (a parameter)."""

    def __init__(
        self, obs_dim: int, action_dim: int, hidden: tuple[int, ...], activation: str,
        init_log_std: float, learn_std: bool, output_gain: float = 1.0, bf16: bool = False,
    ) -> None:
        super().__init__()
        self.bf16 = Bf16Hidden() if bf16 else None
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
        return run_mlp(self.mean_net, obs, self.bf16)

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

    def __init__(self, obs_dim: int, hidden: tuple[int, ...], activation: str, bf16: bool = False) -> None:
        super().__init__()
        self.bf16 = Bf16Hidden() if bf16 else None
        self.net = mlp(obs_dim, hidden, 1, activation)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """``(N,)`` values."""
        return run_mlp(self.net, obs, self.bf16).squeeze(-1)
