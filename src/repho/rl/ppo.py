"""The PPO agent (S.5, Table S.3): actor, critic, observation normaliser, two Adam optimisers.

One :class:`PPOAgent` is one policy; the recovery instantiates two (forward and backward). The
agent knows nothing about environments: :meth:`act` / :meth:`value` serve the runner, and
:meth:`update` runs the mini-epochs on a filled :class:`RolloutStorage`.
"""

from __future__ import annotations

from typing import Any

import torch
from torch import nn

from repho.errors import RephoError
from repho.rl.config import PPOConfig
from repho.rl.gae import compute_gae
from repho.rl.losses import adapted_lr, bounds_loss, clipped_surrogate_loss, gaussian_kl, value_loss
from repho.rl.networks import Critic, GaussianActor
from repho.rl.normalizer import RunningNormalizer
from repho.rl.precision import use_bf16
from repho.rl.storage import Minibatch, RolloutStorage

VALUE_CHUNK = 8192
"""Rows per critic pass in :meth:`PPOAgent.value` (a paper horizon is 32 x 1024 = 32768 rows)."""


class PPOAgent:
    """Actor and critic with separate Adam optimisers (Table S.3: actor lr 2e-5, critic lr 1e-4)."""

    def __init__(self, obs_dim: int, action_dim: int, cfg: PPOConfig) -> None:
        self.cfg = cfg
        self.obs_dim, self.action_dim = obs_dim, action_dim
        self.device = torch.device(cfg.device)
        bf16 = use_bf16(cfg.precision, self.device)
        self.precision = "bfloat16" if bf16 else "float32"
        """The networks' hidden-layer precision actually used (``cfg.precision`` resolved on this device)."""
        self.actor = GaussianActor(
            obs_dim, action_dim, cfg.actor_hidden, cfg.activation, cfg.init_log_std, cfg.learn_std,
            cfg.actor_output_gain, bf16,
        ).to(self.device)
        self.critic = Critic(obs_dim, cfg.critic_hidden, cfg.activation, bf16).to(self.device)
        self.normalizer = RunningNormalizer(obs_dim, clip=cfg.obs_clip).to(self.device)
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=cfg.actor_lr, foreach=True)
        self.critic_opt = torch.optim.Adam(self.critic.parameters(), lr=cfg.critic_lr, foreach=True)

    def normalize(self, obs: torch.Tensor, update: bool) -> torch.Tensor:
        """Normalised observations ``(N, obs_dim)``; ``update`` merges ``obs`` into the statistics first."""
        if not self.cfg.normalize_observations:
            return obs
        if update:
            self.normalizer.update(obs)
        return self.normalizer(obs)

    @torch.no_grad()
    def act(
        self, obs_norm: torch.Tensor, deterministic: bool = False
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Actions ``(N, A)`` (the mean when deterministic), their log-probabilities ``(N,)`` and
        the action mean ``(N, A)``."""
        mean = self.actor(obs_norm)
        actions = mean if deterministic else self.actor.sample(mean)
        return actions, self.actor.log_prob(mean, actions), mean

    @property
    def actor_lr(self) -> float:
        """The actor's current learning rate (moves under ``lr_schedule = adaptive``)."""
        return float(self.actor_opt.param_groups[0]["lr"])

    @torch.no_grad()
    def value(self, obs_norm: torch.Tensor) -> torch.Tensor:
        """``(N,)`` critic values (in chunks of :data:`VALUE_CHUNK` rows, to bound the activations
        of a whole horizon)."""
        if obs_norm.shape[0] <= VALUE_CHUNK:
            return self.critic(obs_norm)
        return torch.cat([self.critic(chunk) for chunk in obs_norm.split(VALUE_CHUNK)])

    def compute_returns(self, storage: RolloutStorage) -> None:
        """Fill ``storage.advantages`` and ``storage.returns`` with GAE (terminated vs truncated)."""
        adv, ret = compute_gae(
            storage.rewards, storage.values, storage.next_values, storage.terminated, storage.done,
            self.cfg.gamma, self.cfg.gae_lambda,
        )
        if self.cfg.normalize_advantages:
            adv = (adv - adv.mean()) / (adv.std() + 1e-8)
        storage.advantages.copy_(adv)
        storage.returns.copy_(ret)

    def update(self, storage: RolloutStorage, train_actor: bool = True) -> dict[str, float]:
        """GAE, then ``mini_epochs`` passes of minibatch Adam steps; returns mean losses and KL.

        ``train_actor = False`` (a critic warm-up epoch, :attr:`PPOConfig.critic_warmup_epochs`)
        steps only the critic: the actor's parameters, its optimiser state and its learning rate
        are left as they are, and the actor's entries (losses, KL, clip fraction) are left out."""
        self.compute_returns(storage)
        cfg = self.cfg
        sums: dict[str, float] = {"loss/critic": 0.0}
        if train_actor:
            sums.update({"loss/actor": 0.0, "loss/bounds": 0.0, "loss/entropy": 0.0, "kl": 0.0, "clip_fraction": 0.0})
        steps = 0
        for mb in storage.minibatches(cfg.minibatch_size, cfg.mini_epochs):
            if train_actor:
                for key, value in self._actor_step(mb, storage.log_std).items():
                    sums[key] += value
            c_loss = value_loss(self.critic(mb.obs), mb.returns)
            _step(self.critic_opt, self.critic, cfg.value_loss_coef * c_loss, cfg.max_grad_norm)
            sums["loss/critic"] += float(c_loss.detach())
            steps += 1
        out = {k: v / steps for k, v in sums.items()}
        out["lr/actor"] = self.actor_lr
        out["update/actor_trained"] = float(train_actor)
        out["value/explained_variance"] = explained_variance(storage.values, storage.returns)
        out["policy/std"] = float(self.actor.log_std.detach().exp().mean())
        return out

    def _actor_step(self, mb: Minibatch, collect_log_std: torch.Tensor) -> dict[str, float]:
        """One Adam step of the actor on a minibatch (S.5 clipped surrogate + Table S.3 bounds loss,
        the adaptive rate first); its losses, KL to the collecting policy and clip fraction."""
        cfg = self.cfg
        mean = self.actor(mb.obs)
        log_prob = self.actor.log_prob(mean, mb.actions)
        with torch.no_grad():
            kl = float(gaussian_kl(mb.old_mean, collect_log_std.expand_as(mean), mean,
                                   self.actor.log_std.expand_as(mean)))
        if cfg.lr_schedule == "adaptive":
            lr = adapted_lr(self.actor_lr, kl, cfg.desired_kl, cfg.lr_bounds)
            for group in self.actor_opt.param_groups:
                group["lr"] = lr
        surrogate = clipped_surrogate_loss(log_prob, mb.old_log_prob, mb.advantages, cfg.clip_epsilon)
        b_loss = bounds_loss(mean, cfg.bounds_soft_limit)
        entropy = self.actor.entropy(mean).mean()
        actor_loss = surrogate + cfg.bounds_loss_coef * b_loss - cfg.entropy_coef * entropy
        _step(self.actor_opt, self.actor, actor_loss, cfg.max_grad_norm)
        with torch.no_grad():
            ratio = torch.exp(log_prob - mb.old_log_prob)
            clipped = float(((ratio - 1.0).abs() > cfg.clip_epsilon).float().mean())
        return {"loss/actor": float(surrogate.detach()), "loss/bounds": float(b_loss.detach()),
                "loss/entropy": float(entropy.detach()), "kl": kl, "clip_fraction": clipped}

    def state_dict(self) -> dict[str, Any]:
        """Networks, normaliser and both optimisers (everything an update depends on)."""
        return {
            "actor": self.actor.state_dict(), "critic": self.critic.state_dict(),
            "normalizer": self.normalizer.state_dict(),
            "actor_opt": self.actor_opt.state_dict(), "critic_opt": self.critic_opt.state_dict(),
            "obs_dim": self.obs_dim, "action_dim": self.action_dim,
        }

    def policy_state_dict(self) -> dict[str, Any]:
        """Networks and normaliser only (~1/3 of :meth:`state_dict`): enough to act or to ``--init``."""
        state = self.state_dict()
        del state["actor_opt"], state["critic_opt"]
        return state

    def load_state_dict(self, state: dict[str, Any], policy_only: bool = False) -> None:
        """Restore :meth:`state_dict`; ``policy_only`` keeps fresh optimisers (starting from pi_pre), and
        a fresh critic too where the state has none (a prior stores the actor only, rl/prior.py)."""
        if not policy_only and "actor_opt" not in state:
            raise RephoError("agent: actor_opt: this checkpoint holds only a policy; resume from last.pt")
        if (state["obs_dim"], state["action_dim"]) != (self.obs_dim, self.action_dim):
            raise RephoError(
                f"agent: dims: checkpoint dims (obs {state['obs_dim']}, action {state['action_dim']}) differ from "
                f"the agent's (obs {self.obs_dim}, action {self.action_dim})"
            )
        self.actor.load_state_dict(state["actor"])
        if not policy_only or "critic" in state:
            self.critic.load_state_dict(state["critic"])
        self.normalizer.load_state_dict(state["normalizer"])
        if not policy_only:
            self.actor_opt.load_state_dict(state["actor_opt"])
            self.critic_opt.load_state_dict(state["critic_opt"])


def explained_variance(values: torch.Tensor, returns: torch.Tensor) -> float:
    """``1 - Var(R - V) / Var(R)`` of the values the collection predicted: 1 = perfect critic,
    0 = no better than a constant, negative = worse (NaN when the returns do not vary)."""
    var = float(returns.var())
    return float("nan") if var == 0.0 else 1.0 - float((returns - values).var()) / var


def _step(opt: torch.optim.Optimizer, module: nn.Module, loss: torch.Tensor, max_norm: float | None) -> None:
    opt.zero_grad(set_to_none=True)
    loss.backward()
    if max_norm is not None:
        nn.utils.clip_grad_norm_(module.parameters(), max_norm)
    opt.step()
