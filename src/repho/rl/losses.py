"""PPO loss terms as pure functions on tensors (S.5, Table S.3). Each returns a scalar to minimise."""

from __future__ import annotations

import torch


def clipped_surrogate_loss(
    log_prob: torch.Tensor, old_log_prob: torch.Tensor, advantages: torch.Tensor, clip_epsilon: float
) -> torch.Tensor:
    """Negative S.5 objective ``-E[min(r A, clip(r, 1 - eps, 1 + eps) A)]``, r = exp(logp - logp_old)."""
    ratio = torch.exp(log_prob - old_log_prob)
    unclipped = ratio * advantages
    clipped = ratio.clamp(1.0 - clip_epsilon, 1.0 + clip_epsilon) * advantages
    return -torch.min(unclipped, clipped).mean()


def value_loss(values: torch.Tensor, returns: torch.Tensor) -> torch.Tensor:
    """Unclipped mean squared error ``E[(V(s) - R)^2]`` (InterMimic ``clip_value: False``)."""
    return (values - returns).square().mean()


def bounds_loss(mean: torch.Tensor, soft_limit: float) -> torch.Tensor:
    """Action-bounds loss (Table S.3; rl_games' ``bound_loss``): zero while |mu| <= soft_limit.

    ``E_n[ sum_i max(mu_i - b, 0)^2 + min(mu_i + b, 0)^2 ]`` over a batch of means ``(N, A)``.
    """
    high = torch.clamp_min(mean - soft_limit, 0.0).square()
    low = torch.clamp_max(mean + soft_limit, 0.0).square()
    return (high + low).sum(dim=-1).mean()


def approx_kl(log_prob: torch.Tensor, old_log_prob: torch.Tensor) -> torch.Tensor:
    """Low-variance KL(old || new) estimate ``E[(r - 1) - log r]`` (Schulman's k3), for logging."""
    log_ratio = log_prob - old_log_prob
    return (torch.exp(log_ratio) - 1.0 - log_ratio).mean()
