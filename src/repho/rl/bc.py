"""Behaviour cloning: a :class:`repho.rl.ppo.PPOAgent` fitted to demonstrations (the paper's pi_pre).

The actor's action mean is fitted by MSE to the demonstrated actions, the observation normaliser
to the demonstration observations (the training pairs), and the critic by MSE to the discounted
returns of the env's rewards along each demonstration (:func:`discounted_returns`), so PPO starts
with a critic that already ranks the demonstrated states. Pairs are split at random (seeded) into
training and held-out pairs; the held-out action error before and after says what was learned.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import torch

from repho.rl.config import BCConfig
from repho.rl.demonstrations import Demonstration
from repho.rl.ppo import PPOAgent


def discounted_returns(rewards: np.ndarray, terminated: np.ndarray, gamma: float, tail_value: float) -> np.ndarray:
    """(n,) ``G_t = r_t + gamma G_{t+1}``; at a terminated step ``G_t = r_t`` (no bootstrap), after
    the last step ``G_n = tail_value``."""
    out = np.empty(len(rewards))
    g = float(tail_value)
    for t in range(len(rewards) - 1, -1, -1):
        g = float(rewards[t]) + (0.0 if terminated[t] else gamma * g)
        out[t] = g
    return out


def demonstration_returns(demo: Demonstration, gamma: float, bootstrap_steps: int) -> np.ndarray:
    """(n - 1,) discounted returns of ``demo``'s rewards, bootstrapped after its last step with the
    mean of its last ``bootstrap_steps`` rewards over ``1 - gamma`` (:attr:`BCConfig.bootstrap_steps`)."""
    tail = float(np.mean(demo.rewards[-bootstrap_steps:])) / (1.0 - gamma) if demo.num_pairs else 0.0
    return discounted_returns(demo.rewards, demo.terminated, gamma, tail)


def split_pairs(n: int, held_out: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Indices of the training and the held-out pairs: ``round(held_out * n)`` held out at random,
    at least one each side when ``held_out > 0`` and ``n >= 2``."""
    k = int(round(held_out * n))
    if held_out > 0 and n >= 2:
        k = min(max(k, 1), n - 1)
    order = np.random.default_rng(seed).permutation(n)
    return np.sort(order[k:]), np.sort(order[:k])


@dataclass(frozen=True)
class BCReport:
    """What one cloning did (the numbers of ``pretrain.json``)."""

    pairs_train: int
    """Pairs trained on."""
    pairs_held_out: int
    """Pairs held out."""
    action_rmse_before: float
    """Root mean square of (actor mean - demonstrated action) over the held-out pairs and action
    dimensions, before cloning (action units; NaN without held-out pairs)."""
    action_rmse_after: float
    """The same after cloning."""
    train_action_rmse_after: float
    """The same over the training pairs after cloning."""
    value_rmse_before: float
    """Root mean square of (critic - return) over the held-out pairs before cloning."""
    value_rmse_after: float
    """The same after cloning."""
    epochs: int
    """Passes made over the training pairs."""
    seconds: float
    """Wall time of the cloning."""
    held_out_curve: tuple[float, ...]
    """Held-out action RMSE after each epoch."""


def action_rmse(agent: PPOAgent, obs_norm: torch.Tensor, actions: torch.Tensor) -> float:
    """RMS of the deterministic action error over rows and dimensions (NaN for no rows)."""
    if obs_norm.shape[0] == 0:
        return float("nan")
    with torch.no_grad():
        return float((agent.actor(obs_norm) - actions).square().mean().sqrt())


def value_rmse(agent: PPOAgent, obs_norm: torch.Tensor, returns: torch.Tensor) -> float:
    """RMS of (critic - returns) (NaN for no rows)."""
    if obs_norm.shape[0] == 0:
        return float("nan")
    with torch.no_grad():
        return float((agent.critic(obs_norm) - returns).square().mean().sqrt())


def behaviour_clone(agent: PPOAgent, obs: np.ndarray, actions: np.ndarray, returns: np.ndarray,
                    cfg: BCConfig) -> BCReport:
    """Fit ``agent`` (its normaliser, actor mean and critic, in place) to ``obs (N, obs_dim)``,
    ``actions (N, A)`` and ``returns (N,)``. Own Adam optimisers (:attr:`BCConfig.lr`,
    :attr:`BCConfig.critic_lr`); the agent's PPO optimisers are left untouched. Deterministic for
    a seed and an agent (seed torch before building it)."""
    started = time.perf_counter()
    n = int(obs.shape[0])
    if actions.shape != (n, agent.action_dim) or returns.shape != (n,) or obs.shape[1:] != (agent.obs_dim,):
        raise ValueError(f"obs {obs.shape}, actions {actions.shape}, returns {returns.shape} do not match the agent "
                         f"(obs {agent.obs_dim}, action {agent.action_dim})")
    train, held = split_pairs(n, cfg.held_out, cfg.seed)
    dev = agent.device
    x = torch.as_tensor(obs, dtype=torch.float32, device=dev)
    y = torch.as_tensor(actions, dtype=torch.float32, device=dev)
    g = torch.as_tensor(returns, dtype=torch.float32, device=dev)
    agent.normalize(x[train], update=True)
    xn = agent.normalize(x, update=False)
    before = action_rmse(agent, xn[held], y[held])
    value_before = value_rmse(agent, xn[held], g[held])
    actor_opt = torch.optim.Adam(agent.actor.parameters(), lr=cfg.lr)
    critic_opt = torch.optim.Adam(agent.critic.parameters(), lr=cfg.critic_lr)
    gen = torch.Generator().manual_seed(cfg.seed)
    train_t = torch.as_tensor(train)
    curve = []
    for _ in range(cfg.epochs):
        order = train_t[torch.randperm(len(train_t), generator=gen)]
        for mb in order.split(cfg.batch_size):
            actor_loss = (agent.actor(xn[mb]) - y[mb]).square().mean()
            actor_opt.zero_grad(set_to_none=True)
            actor_loss.backward()
            actor_opt.step()
            critic_loss = (agent.critic(xn[mb]) - g[mb]).square().mean()
            critic_opt.zero_grad(set_to_none=True)
            critic_loss.backward()
            critic_opt.step()
        curve.append(action_rmse(agent, xn[held], y[held]))
    return BCReport(
        pairs_train=len(train), pairs_held_out=len(held),
        action_rmse_before=before, action_rmse_after=action_rmse(agent, xn[held], y[held]),
        train_action_rmse_after=action_rmse(agent, xn[train], y[train]),
        value_rmse_before=value_before, value_rmse_after=value_rmse(agent, xn[held], g[held]),
        epochs=cfg.epochs, seconds=time.perf_counter() - started, held_out_curve=tuple(curve),
    )


def clone_demonstrations(agent: PPOAgent, demos: list[Demonstration], cfg: BCConfig) -> BCReport:
    """:func:`behaviour_clone` on the pairs of every demonstration, the critic on their returns
    (the agent's ``cfg.gamma``)."""
    obs = np.concatenate([d.obs for d in demos])
    actions = np.concatenate([d.actions for d in demos])
    returns = np.concatenate([demonstration_returns(d, agent.cfg.gamma, cfg.bootstrap_steps) for d in demos])
    return behaviour_clone(agent, obs, actions, returns, cfg)
