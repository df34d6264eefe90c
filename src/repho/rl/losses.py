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


def gaussian_kl(
    old_mean: torch.Tensor, old_log_std: torch.Tensor, mean: torch.Tensor, log_std: torch.Tensor
) -> torch.Tensor:
    """Mean over samples of the exact KL(old || new) between diagonal Gaussians, summed over dims:

    ``sum_i log(s_i / s_old_i) + (s_old_i^2 + (mu_old_i - mu_i)^2) / (2 s_i^2) - 1/2``. Drives the
    adaptive learning rate (rl_games / rsl_rl compute the same closed form).
    """
    var_ratio = torch.exp(2.0 * (old_log_std - log_std))
    mean_term = (old_mean - mean).square() * torch.exp(-2.0 * log_std)
    per_dim = (log_std - old_log_std) + 0.5 * (var_ratio + mean_term) - 0.5
    return per_dim.sum(dim=-1).mean()


def adapted_lr(lr: float, kl: float, desired_kl: float, bounds: tuple[float, float]) -> float:
    """rl_games / rsl_rl adaptive schedule: ``lr / 1.5`` when ``kl > 2 desired``, ``lr * 1.5`` when
    ``kl < desired / 2``, else unchanged; clamped to ``bounds``."""
    if kl > 2.0 * desired_kl:
        lr = lr / 1.5
    elif kl < 0.5 * desired_kl:
        lr = lr * 1.5
    return min(max(lr, bounds[0]), bounds[1])
