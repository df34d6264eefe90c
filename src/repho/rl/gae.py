"""Generalised advantage estimation, GAE(lambda) [Schulman et al.], as used in S.5.

Terminated and truncated episodes differ: after a termination the successor state has no value;
after a truncation (time limit, end of reference) the episode was cut short, so the value of the
true successor state (observed before the reset) is bootstrapped.
"""

from __future__ import annotations

import torch


def compute_gae(
    rewards: torch.Tensor, values: torch.Tensor, next_values: torch.Tensor,
    terminated: torch.Tensor, done: torch.Tensor, gamma: float, lam: float,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Advantages and returns, both ``(H, E)``.

    rewards, values: ``(H, E)``; ``values[t] = V(s_t)``. next_values ``(H, E)``: ``V(s'_t)`` of the
    true successor of step t (before any reset). terminated, done ``(H, E)`` bool, done = terminated
    or truncated. ``delta_t = r_t + gamma (1 - term_t) V(s'_t) - V(s_t)``;
    ``A_t = delta_t + gamma lam (1 - done_t) A_{t+1}``; returns = A + values.
    """
    horizon = rewards.shape[0]
    not_term = 1.0 - terminated.to(rewards.dtype)
    not_done = 1.0 - done.to(rewards.dtype)
    deltas = rewards + gamma * not_term * next_values - values
    advantages = torch.zeros_like(rewards)
    running = torch.zeros_like(rewards[0])
    for t in reversed(range(horizon)):
        running = deltas[t] + gamma * lam * not_done[t] * running
        advantages[t] = running
    return advantages, advantages + values
