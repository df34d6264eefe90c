"""The recovery trainer: forward and backward policies trained side by side (Alg. 2 and 3).

One epoch = one PPO iteration (collect one horizon, update) of each direction (Alg. 2 lines 8-40),
then every ``cross_period`` epochs the inter-direction cross update (Alg. 3 lines 41-53) and every
``track_period`` epochs the tracking-target update with an inference rollout of each direction
from its best stored state (Alg. 3 lines 54-73).

Checkpoints are exact: :meth:`RecoveryTrainer.prepare_checkpoint` ends every unfinished rollout
(applying its buffer update as a truncation) and restarts all envs through the sampler, so a
checkpoint holds no half-recorded episode; a run resumed from it repeats the uninterrupted run
bit for bit (the uninterrupted run does the same restart at each checkpoint).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from repho.errors import RephoError
from repho.recovery.buffers import DIRECTIONS, direction_name
from repho.recovery.config import RecoveryConfig
from repho.recovery.direction import DirectionLearner
from repho.recovery.tracker import PolicyTracker
from repho.recovery.protocols import RecoveryEnv
from repho.recovery.updates import best_state, inter_cross_update, track_update
from repho.rl.config import PPOConfig
from repho.rl.ppo import PPOAgent


@dataclass
class RecoveryEpoch:
    """What one recovery epoch did."""

    epoch: int
    """Epochs completed, this one included."""
    seconds: float
    """Wall time of the epoch."""
    scalars: dict[str, float] = field(default_factory=dict)
    """``<direction>/<name>`` PPO and buffer statistics, ``recovery/<name>`` update counts."""
    events: list[str] = field(default_factory=list)
    """Human-readable notes (mode switches, cross and tracking-target updates)."""


class RecoveryTrainer:
    """Two :class:`DirectionLearner` (one with ``forward_only``) plus the Alg. 3 updates."""

    def __init__(
        self,
        envs: dict[int, RecoveryEnv],
        infer_envs: dict[int, RecoveryEnv],
        agents: dict[int, PPOAgent],
        kin_states: dict[int, np.ndarray],
        ppo: PPOConfig,
        cfg: RecoveryConfig,
    ) -> None:
        """Per direction (+1, and -1 unless ``cfg.forward_only``): the training env (``ppo.num_envs``
        envs), an inference env (1 env is enough), the agent and K as simulator states in that
        direction's time (``(T, D)``, velocities negated for -1)."""
        self.cfg, self.ppo = cfg, ppo
        self.directions = (1,) if cfg.forward_only else DIRECTIONS
        self.learners = {d: DirectionLearner(d, envs[d], agents[d], kin_states[d], ppo, cfg) for d in self.directions}
        self.infer_envs = {d: infer_envs[d] for d in self.directions}
        self.tracker = PolicyTracker(self.infer_envs, {d: lr.agent for d, lr in self.learners.items()},
                                     int(kin_states[1].shape[0]))
        """The inference rollouts of Alg. 3 line 59 (the interface the sampling recovery shares)."""
        self.kin = {d: np.asarray(kin_states[d], dtype=np.float64) for d in self.directions}
        self.num_frames = int(self.kin[1].shape[0])
        self.epoch = 0
        """Epochs completed."""

    @property
    def agents(self) -> dict[int, PPOAgent]:
        """The policy of each trained direction."""
        return {d: lr.agent for d, lr in self.learners.items()}

    def start(self) -> None:
        """Reset every env through the sampler (call once before the first epoch)."""
        for lr in self.learners.values():
            lr.begin_epoch(self.epoch)
            lr.runner.start()

    # ------------------------------------------------------------------------ epoch
    def train_epoch(self) -> RecoveryEpoch:
        """Alg. 2 for each direction, then the due Alg. 3 updates."""
        t0 = time.perf_counter()
        self.epoch += 1
        epoch = self.epoch
        report = RecoveryEpoch(epoch=epoch, seconds=0.0)
        for d, lr in self.learners.items():
            name = direction_name(d)
            if lr.begin_epoch(epoch):
                report.events.append(f"{name}: adaptive sampling from epoch {epoch}")
            stats = lr.collect_and_update()
            report.scalars.update({f"{name}/{k}": v for k, v in stats.scalars.items()})
        if not self.cfg.forward_only and epoch % self.cfg.cross_period == 0:
            written = inter_cross_update(
                self.learners[1].bufs, self.learners[-1].bufs, self.cfg, epoch, self.kin,
                self.infer_envs[1].time_reversed,
            )
            for d, n in written.items():
                report.scalars[f"recovery/cross_update_{direction_name(d)}"] = float(n)
            report.events.append(f"cross update: {written[1]} forward / {written[-1]} backward slot-3 writes")
        if self.cfg.kinematic_update and epoch % self.cfg.track_period == 0:
            for d in self.directions:
                own, opp = self.track_update(d)
                report.scalars[f"recovery/track_own_{direction_name(d)}"] = float(own)
                report.scalars[f"recovery/track_opp_{direction_name(d)}"] = float(opp)
                report.events.append(f"tracking target from {direction_name(d)}: {own} own / {opp} opponent frames")
        for d, lr in self.learners.items():
            report.scalars.update({f"{direction_name(d)}/{k}": v for k, v in lr.take_tally().items()})
        report.seconds = time.perf_counter() - t0
        return report

    def track_update(self, d: int) -> tuple[int, int]:
        """Alg. 3 lines 56-71 for direction ``d``; pushes the new targets to the envs."""
        lr = self.learners[d]
        t_best, s_best = best_state(lr.bufs)
        run = self.tracker.rollout(t_best, lr.bufs.self_.state[t_best, s_best], d, self.num_frames)
        opp = self.learners.get(-d)
        stats = track_update(lr.bufs, None if opp is None else opp.bufs, run.rollout.frames, run.rollout.states,
                             self.cfg, self.epoch)
        for x in (d, -d):
            if x in self.learners:
                tb = self.learners[x].bufs.track
                frames = np.flatnonzero((tb.epoch == self.epoch) & (tb.writer == d))
                self._push_track(x, frames, d)
        return stats.own_writes, stats.opponent_writes

    def _push_track(self, x: int, frames: np.ndarray, source: int) -> None:
        if len(frames) == 0:
            return
        states = self.learners[x].bufs.track.state[frames]
        for env in (self.learners[x].env, self.infer_envs[x]):
            env.set_tracking_target(frames, states, source)

    # ------------------------------------------------------------------ checkpoint
    def prepare_checkpoint(self) -> None:
        """End all unfinished rollouts (their updates applied) and restart every env."""
        for lr in self.learners.values():
            lr.flush()
            lr.runner.start()

    def state_dict(self) -> dict[str, Any]:
        """Agents (networks, normalisers, optimisers), buffers, samplers, runners, epoch."""
        return {
            "epoch": self.epoch,
            "directions": list(self.directions),
            "agents": {direction_name(d): lr.agent.state_dict() for d, lr in self.learners.items()},
            "learners": {direction_name(d): lr.state_dict() for d, lr in self.learners.items()},
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict` and push the stored tracking targets into the envs."""
        if tuple(state["directions"]) != tuple(self.directions):
            raise RephoError(f"checkpoint: directions: {state['directions']} differ from this run's "
                             f"{list(self.directions)} (--forward-only must match)")
        self.epoch = int(state["epoch"])
        for d, lr in self.learners.items():
            lr.agent.load_state_dict(state["agents"][direction_name(d)])
            lr.load_buffers(state["learners"][direction_name(d)])
        for x, lr in self.learners.items():
            tb = lr.bufs.track
            for source in DIRECTIONS:
                self._push_track(x, np.flatnonzero(tb.writer == source), source)
        for d, lr in self.learners.items():
            lr.load_runner(state["learners"][direction_name(d)])
