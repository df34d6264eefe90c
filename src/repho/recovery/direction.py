"""One direction of the recovery: its buffers, its Alg. 2 sampler and its PPO runner.

:class:`DirectionLearner` is the runner's ``StartSampler`` (Alg. 2 lines 13-20: where reset envs
start) and its per-step hook (records each env's trajectory; when an env's rollout ends, the
intra-direction update of Alg. 2 lines 23-39 runs on it before the env is reset).
"""

from __future__ import annotations

from collections import Counter
from typing import Any

import numpy as np

from repho.recovery.buffers import NUM_HAND_JOINTS, DirectionBuffers, from_arrays, init_direction, to_arrays
from repho.recovery.config import RecoveryConfig
from repho.recovery.contact_points import contact_table
from repho.recovery.protocols import RecoveryEnv
from repho.recovery.recorder import EpisodeRecorder
from repho.recovery.sampling import DirectionSampler, maybe_switch, new_sampler, sample_starts
from repho.recovery.updates import intra_update
from repho.rl.config import PPOConfig
from repho.rl.ppo import PPOAgent
from repho.rl.protocols import StepRecord
from repho.rl.runner import EpochStats, Runner


def _np(x) -> np.ndarray:
    return x.detach().cpu().numpy() if hasattr(x, "detach") else np.asarray(x)


class DirectionLearner:
    """Buffers + sampler + runner of one direction (forward ``+1`` or backward ``-1``)."""

    def __init__(
        self, direction: int, env: RecoveryEnv, agent: PPOAgent, kin_states: np.ndarray,
        ppo: PPOConfig, cfg: RecoveryConfig,
    ) -> None:
        """``kin_states (T, D)``: K[t] as simulator states in this direction's time."""
        self.direction = direction
        self.env, self.agent, self.cfg = env, agent, cfg
        self.kin = np.asarray(kin_states, dtype=np.float64)
        self.bufs: DirectionBuffers = init_direction(self.kin, direction)
        self.sampler: DirectionSampler = new_sampler(direction)
        t, d = self.kin.shape
        self.recorder = EpisodeRecorder(env.num_envs, max(ppo.max_episode_length, t) + 1, d, NUM_HAND_JOINTS, direction)
        self.epoch = 0
        """Recovery epoch being collected (set by the trainer; Alg. 2 line 8)."""
        self.tally: Counter[str] = Counter()
        """Counts since the last :meth:`take_tally`: rollouts, self / cross writes, starts by mode."""
        self.runner = Runner(env, agent, self, ppo, direction, hooks=[self.on_step])

    # ------------------------------------------------------------------ StartSampler
    def __call__(self, env_ids: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """Alg. 2 lines 13-20 for the envs being reset; records their start in the recorder."""
        starts = sample_starts(self.sampler, self.bufs, self.kin, len(env_ids), rng)
        self.recorder.begin(np.asarray(env_ids), starts.frames, starts.states, starts.cps, starts.slots)
        self.tally["starts/adaptive" if self.sampler.adaptive else "starts/traverse_rsi"] += len(env_ids)
        return starts.frames, starts.states

    # --------------------------------------------------------------------- step hook
    def on_step(self, record: StepRecord) -> None:
        """Record one step of every env; run the intra-direction update for each finished rollout."""
        info = record.out.info
        cps = self.env.measure().contact_points
        self.recorder.record(_np(info["frame"]).astype(np.int64), _np(info["state"]), _np(record.out.reward), cps)
        for env_id in np.flatnonzero(record.done):
            self._finish(int(env_id))

    def _finish(self, env_id: int) -> None:
        rollout = self.recorder.rollout(env_id)
        stats = intra_update(self.bufs, rollout, self.cfg, self.sampler.adaptive, self.epoch, self.kin)
        self.tally["rollouts"] += 1
        self.tally["rollout_frames"] += rollout.steps
        self.tally["self_writes"] += stats.self_writes
        self.tally["cross_writes"] += stats.cross_writes

    def flush(self) -> int:
        """End every unfinished rollout here (as a truncation) and apply its update; returns how many."""
        ids = np.flatnonzero(self.recorder.steps > 0)
        for env_id in ids:
            self._finish(int(env_id))
            self.recorder.steps[env_id] = 0
        return len(ids)

    # ---------------------------------------------------------------------- epochs
    def begin_epoch(self, epoch: int) -> bool:
        """Alg. 2 lines 10-12 and the contact table for E^cp; True when adaptive mode starts now."""
        self.epoch = epoch
        switched = maybe_switch(self.sampler, self.bufs, epoch, self.cfg)
        self.env.set_contact_table(contact_table(self.bufs.self_.cp, self.bufs.self_.length))
        return switched

    def collect_and_update(self) -> EpochStats:
        """One PPO iteration of this direction (collect one horizon, update)."""
        self.runner.collect()
        return self.runner.update()

    def take_tally(self) -> dict[str, float]:
        """The counts since the last call, plus buffer summaries, as scalars; resets the counts."""
        out = {k: float(v) for k, v in self.tally.items()}
        self.tally.clear()
        length = self.bufs.self_.length
        out["buffer/mean_L"] = float(length.mean())
        out["buffer/max_L"] = float(length.max())
        out["buffer/slots_valid"] = float((length > self.cfg.l_valid_1).sum())
        out["buffer/adaptive"] = float(self.sampler.adaptive)
        out["buffer/track_replaced"] = float((self.bufs.track.writer != 0).sum())
        return out

    # ------------------------------------------------------------------ checkpoint
    def state_dict(self) -> dict[str, Any]:
        """Buffers, sampler, runner and the current episodes' starts (call after :meth:`flush` and
        ``runner.start()``, so no episode is half-recorded)."""
        return {
            "buffers": to_arrays(self.bufs, with_states=True),
            # a list: an empty numpy array pickles a ``bytes()`` call, which a weights-only load refuses
            "sampler": {"adaptive": self.sampler.adaptive, "queue": self.sampler.queue.tolist()},
            "runner": self.runner.state_dict(),
            "starts": self.recorder.starts(),
            "epoch": self.epoch,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict`: buffers and sampler first, then the runner, which resets the
        env to the saved start states (so the env's tracking target must be restored in between,
        see :meth:`RecoveryTrainer.load_state_dict`)."""
        self.load_buffers(state)
        self.load_runner(state)

    def load_buffers(self, state: dict[str, Any]) -> None:
        """The buffers, sampler and epoch of :meth:`state_dict`."""
        self.bufs = from_arrays(state["buffers"], self.direction, "checkpoint")
        self.sampler = DirectionSampler(self.direction, bool(state["sampler"]["adaptive"]),
                                        np.asarray(state["sampler"]["queue"], dtype=np.int64))
        self.epoch = int(state["epoch"])

    def load_runner(self, state: dict[str, Any]) -> None:
        """The runner (env reset to the saved states) and the recorded episode starts."""
        self.env.set_contact_table(contact_table(self.bufs.self_.cp, self.bufs.self_.length))
        self.runner.load_state_dict(state["runner"])
        s = state["starts"]
        ids = np.arange(self.env.num_envs)
        self.recorder.begin(ids, s["frames"], s["states"], s["cps"], s["slots"])
