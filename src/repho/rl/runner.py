"""The on-policy loop: collect H steps on E envs, reset done envs through a StartSampler, update PPO.

:meth:`Runner.collect` and :meth:`Runner.update` are callable separately (the recovery runs two
runners, forward and backward, and interleaves its buffer updates); :meth:`Runner.train_epoch` is
the two in a row. The runner never touches files: statistics go to the callback given to
:meth:`Runner.train`, which the pipeline turns into tensorboard scalars, checkpoints and a bar.
"""

from __future__ import annotations

import time
from collections import defaultdict
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch

from repho.rl.config import PPOConfig
from repho.rl.ppo import PPOAgent
from repho.rl.protocols import StartSampler, StepHook, StepRecord, VecEnv
from repho.rl.storage import RolloutStorage


@dataclass
class EpochStats:
    """What one epoch did; ``scalars`` are ready for tensorboard (``group/name``)."""

    epoch: int
    """Epochs completed, this one included."""
    env_steps: int
    """Env steps collected in this epoch (H x E)."""
    steps_per_s: float
    """Env steps per wall second over collect + update."""
    update_share: float
    """Fraction of the epoch's wall time spent in the PPO update."""
    mean_episode_length: float
    """Mean length of episodes finished this epoch (NaN when none finished)."""
    seconds: float
    """Wall time of the epoch."""
    scalars: dict[str, float] = field(default_factory=dict)
    """Rewards per term, episode length, termination causes, losses, KL, timings."""


@dataclass(frozen=True)
class Progress:
    """Progress shown to the user after each epoch."""

    epoch: int
    """Epochs completed."""
    max_epochs: int
    """Epochs the run will do in total."""
    steps_per_s: float
    """Env steps per second of the last epoch."""
    mean_episode_length: float
    """Mean finished-episode length of the last epoch."""
    eta_s: float
    """Estimated seconds to ``max_epochs`` from the mean epoch time so far."""


@dataclass
class _CollectTally:
    reward_sum: float = 0.0
    terms: defaultdict[str, float] = field(default_factory=lambda: defaultdict(float))
    causes: defaultdict[str, float] = field(default_factory=lambda: defaultdict(float))
    finished: int = 0
    finished_len_sum: float = 0.0
    time_limit: int = 0


class Runner:
    """One policy on one vectorised env, in one direction (+1 forward, -1 backward)."""

    def __init__(
        self, env: VecEnv, agent: PPOAgent, sampler: StartSampler, cfg: PPOConfig, direction: int = 1,
        hooks: Sequence[StepHook] = (),
    ) -> None:
        if env.num_envs != cfg.num_envs:
            raise ValueError(f"env has {env.num_envs} envs, config rl.num_envs is {cfg.num_envs}")
        self.env, self.agent, self.sampler, self.cfg = env, agent, sampler, cfg
        self.direction = direction
        self.hooks = list(hooks)
        self.rng = np.random.default_rng(cfg.seed)
        self.epoch = 0
        self.storage = RolloutStorage(cfg.horizon, env.num_envs, env.obs_dim, env.action_dim, cfg.device)
        n = env.num_envs
        self.obs: torch.Tensor | None = None
        """(E, obs_dim) raw observation of the current step."""
        self.frame = np.zeros(n, dtype=np.int64)
        """(E,) reference frame each env is at."""
        self.state: np.ndarray | None = None
        """(E, S) physical state of each env (for resuming)."""
        self.start_frame = np.zeros(n, dtype=np.int64)
        """(E,) frame the current episode started at."""
        self.episode_step = np.zeros(n, dtype=np.int64)
        """(E,) steps taken in the current episode."""
        self._tally = _CollectTally()
        self._collect_s = 0.0
        self._epoch_times: list[float] = []

    # ---------------------------------------------------------------- episodes
    def start(self) -> None:
        """Reset every env at a start chosen by the sampler (call once before the first collect)."""
        self._reset(np.arange(self.env.num_envs))

    def _reset(self, env_ids: np.ndarray) -> torch.Tensor:
        frames, states = self.sampler(env_ids, self.rng)
        return self._reset_to(env_ids, np.asarray(frames, dtype=np.int64), np.asarray(states, dtype=np.float64))

    def _reset_to(self, env_ids: np.ndarray, frames: np.ndarray, states: np.ndarray) -> torch.Tensor:
        obs = self.env.reset(env_ids, frames, states, self.direction)
        if self.obs is None:
            self.obs = torch.zeros(self.env.num_envs, self.env.obs_dim, device=obs.device, dtype=obs.dtype)
            self.state = np.zeros((self.env.num_envs, states.shape[1]), dtype=np.float64)
        self.obs[torch.as_tensor(env_ids, device=self.obs.device)] = obs
        self.frame[env_ids] = frames
        self.state[env_ids] = states
        self.start_frame[env_ids] = frames
        self.episode_step[env_ids] = 0
        return obs

    # ----------------------------------------------------------------- collect
    def collect(self) -> RolloutStorage:
        """Run H steps on all envs with the stochastic policy and fill :attr:`storage`."""
        if self.obs is None:
            raise RuntimeError("Runner.start() or load_state_dict() must come before collect()")
        t0 = time.perf_counter()
        cfg, agent, st = self.cfg, self.agent, self.storage
        tally = _CollectTally()
        truncated_mask = torch.zeros_like(st.done)
        successors: list[torch.Tensor] = []  # normalised true successors of truncated steps, (t, env) order
        obs = self.obs
        st.log_std.copy_(agent.actor.log_std.detach())
        update_normalizer = self.normalizer_updates
        for t in range(cfg.horizon):
            obs_n = agent.normalize(obs, update=update_normalizer)
            actions, log_prob, mean = agent.act(obs_n)
            out = self.env.step(actions)
            self.episode_step += 1
            time_limit = torch.as_tensor(self.episode_step >= cfg.max_episode_length, device=out.done.device)
            terminated = out.terminated.bool()
            truncated = (out.truncated.bool() | time_limit) & ~terminated
            done = terminated | truncated
            st.add(t, obs_n, actions, log_prob, out.reward, terminated, done, mean)
            self.frame[:] = _to_numpy(out.info["frame"])
            self.state = _to_numpy(out.info["state"]).astype(np.float64, copy=True)
            done_np = _to_numpy(done).astype(bool)
            record = StepRecord(self.epoch, t, self.start_frame.copy(), self.episode_step.copy(), actions, out, done_np)
            for hook in self.hooks:
                hook(record)
            _tally_step(tally, out, done_np, self.episode_step, time_limit & ~terminated)

            next_obs = out.obs
            if bool(truncated.any()):
                # bootstrap on truncation: V of the true successor, observed before the reset
                successors.append(agent.normalize(next_obs[truncated], update=False))
                truncated_mask[t] = truncated
            if done_np.any():
                ids = np.flatnonzero(done_np)
                self.obs = next_obs.clone()
                self._reset(ids)
                next_obs = self.obs
            self.obs = next_obs
            obs = next_obs
        # the critic does not change while collecting, so one batched pass over the horizon gives
        # the values a per-step pass would (and keeps it out of the env loop)
        h, e = cfg.horizon, self.env.num_envs
        st.values.copy_(agent.value(st.obs.reshape(h * e, -1)).reshape(h, e))
        st.next_values[:-1] = st.values[1:]
        st.next_values[-1] = agent.value(agent.normalize(obs, update=False))
        if successors:
            st.next_values[truncated_mask] = agent.value(torch.cat(successors))
        self._tally = tally
        self._collect_s = time.perf_counter() - t0
        return st

    @property
    def warming_up(self) -> bool:
        """True while the epoch being collected / updated is a critic warm-up epoch
        (:attr:`PPOConfig.critic_warmup_epochs`, counted in epochs done, so a resume continues it)."""
        return self.epoch < self.cfg.critic_warmup_epochs

    @property
    def normalizer_updates(self) -> bool:
        """Whether this epoch's collection merges its observations into the normaliser: not during
        the critic warm-up (the policy acting must be the one the run started from) and never with
        :attr:`PPOConfig.freeze_normalizer`."""
        return not (self.warming_up or self.cfg.freeze_normalizer)

    # ------------------------------------------------------------------ update
    def update(self) -> EpochStats:
        """PPO update on the collected horizon (critic only during the warm-up); advances
        :attr:`epoch` and returns the epoch's stats."""
        t0 = time.perf_counter()
        losses = self.agent.update(self.storage, train_actor=not self.warming_up)
        update_s = time.perf_counter() - t0
        self.epoch += 1
        seconds = self._collect_s + update_s
        self._epoch_times.append(seconds)
        steps = self.cfg.horizon * self.env.num_envs
        tally = self._tally
        mean_len = tally.finished_len_sum / tally.finished if tally.finished else float("nan")
        scalars = dict(losses)
        scalars["reward/mean"] = tally.reward_sum / steps
        for name, total in tally.terms.items():
            scalars[f"reward_terms/{name}"] = total / steps
        for name, count in tally.causes.items():
            scalars[f"termination/{name}"] = count / max(tally.finished, 1)
        scalars["episode/time_limit_share"] = tally.time_limit / max(tally.finished, 1)
        scalars["episode/length"] = mean_len
        scalars["episode/finished"] = float(tally.finished)
        scalars["perf/steps_per_s"] = steps / seconds
        scalars["perf/update_share"] = update_s / seconds
        scalars["perf/collect_s"] = self._collect_s
        scalars["perf/update_s"] = update_s
        return EpochStats(self.epoch, steps, steps / seconds, update_s / seconds, mean_len, seconds, scalars)

    def train_epoch(self) -> EpochStats:
        """:meth:`collect` then :meth:`update`."""
        self.collect()
        return self.update()

    def train(
        self, max_epochs: int, on_epoch: Callable[[EpochStats, Progress], None] | None = None,
        stop: Callable[[EpochStats], bool] | None = None,
    ) -> None:
        """Train until :attr:`epoch` reaches ``max_epochs`` (or ``stop(stats)`` is true after an epoch),
        calling ``on_epoch`` after each epoch."""
        if self.obs is None:
            self.start()
        while self.epoch < max_epochs:
            stats = self.train_epoch()
            if on_epoch is not None:
                recent = self._epoch_times[-20:]
                eta = (max_epochs - self.epoch) * float(np.mean(recent))
                on_epoch(stats, Progress(self.epoch, max_epochs, stats.steps_per_s, stats.mean_episode_length, eta))
            if stop is not None and stop(stats):
                return

    # -------------------------------------------------------------- checkpoint
    def state_dict(self) -> dict[str, Any]:
        """Epoch, sampler RNG and where every env is (frame, state, episode bookkeeping)."""
        return {
            "epoch": self.epoch, "rng": self.rng.bit_generator.state, "direction": self.direction,
            "frame": self.frame.copy(), "state": None if self.state is None else self.state.copy(),
            "start_frame": self.start_frame.copy(), "episode_step": self.episode_step.copy(),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict`: every env is reset to its saved frame and physical state.

        Env-internal counters (e.g. the contact-lost count of termination rule ii) restart at the
        resume; episode lengths and start frames are kept.
        """
        self.epoch = int(state["epoch"])
        self.rng.bit_generator.state = state["rng"]
        self.direction = int(state["direction"])
        ids = np.arange(self.env.num_envs)
        self._reset_to(ids, np.asarray(state["frame"]), np.asarray(state["state"]))
        self.start_frame[:] = state["start_frame"]
        self.episode_step[:] = state["episode_step"]


def _tally_step(
    tally: _CollectTally, out: Any, done: np.ndarray, episode_step: np.ndarray, time_limit: torch.Tensor,
) -> None:
    tally.reward_sum += float(out.reward.sum())
    for name, value in out.info["reward_terms"].items():
        tally.terms[name] += float(torch.as_tensor(value).float().sum())
    if done.any():
        tally.finished += int(done.sum())
        tally.finished_len_sum += float(episode_step[done].sum())
        tally.time_limit += int(time_limit.sum())
        for rule, fired in out.info["termination"].items():
            tally.causes[rule] += float(_to_numpy(fired)[done].sum())


def _to_numpy(x: Any) -> np.ndarray:
    if isinstance(x, torch.Tensor):
        return x.detach().cpu().numpy()
    return np.asarray(x)
