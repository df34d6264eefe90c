"""The one interface the recovery rolls out through, and its PPO implementation.

A :class:`Tracker` rolls out from (state, frame, direction) under a budget and reports every
frame it passed: the states, the step rewards, the contact points, the simulated joints, object
points and hand contact, and why it stopped (an S.6 rule against its tracking target, the physics,
the reference's end, or the budget). Algorithms 2-3 use it for the inference rollout of the
tracking-target update (Alg. 3 line 59) and the result (S.6); their buffer updates read only
what it reports. Two implementations:

- :class:`PolicyTracker` (here): the direction's PPO policy, rolled out deterministically
  (:func:`repho.recovery.inference.infer`); ``repho recover --tracker ppo``.
- :class:`repho.recovery.search_tracker.SearchTracker`: the sampling tracker of
  :mod:`repho.control`; ``repho recover --tracker sampling``.

The tracking target B_track^d and the contact points of Eq. 10 are set through the tracker too,
so the recovery never needs to know which one it drives. A :class:`ResumableTracker` also gives
its state as plain arrays, for the sampling recovery's checkpoint (``--resume``).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Protocol

import numpy as np

from repho.recovery.inference import InferenceRollout, infer
from repho.recovery.protocols import RecoveryEnv
from repho.rl.ppo import PPOAgent


class Tracker(Protocol):
    """Rolls out from a state at a frame in a direction; owns the tracking target it follows."""

    num_frames: int
    """T, frames of the sequence."""

    def rollout(self, frame: int, state: np.ndarray, direction: int, max_steps: int,
                budget_s: float | None = None, until_stuck: bool = False) -> InferenceRollout:
        """Start from ``state (D,)`` at reference ``frame`` and track direction ``direction``'s
        target for at most ``max_steps`` steps (and about ``budget_s`` seconds when given); stop
        at the first S.6 failure against the tracking target, the physics failing, or the
        direction's last frame. ``until_stuck``: a tracker that can be stuck and go on (a search
        that backtracks) also stops, unterminated, where it is first stuck in this call. Row 0 of
        the result is the start state. A stop by a rule sets ``terminated`` and ``causes``; its
        last row is where it stopped: for a policy the step on which the rule fired, for a search
        the last frame a candidate reached alive (failed candidates are never kept)."""
        ...

    def set_tracking_target(self, direction: int, frames: np.ndarray, states: np.ndarray,
                            source_direction: int) -> None:
        """B_track^direction[frames] <- ``states (n, D)``, taken from a rollout of
        ``source_direction`` (Alg. 3 lines 66 / 69)."""
        ...

    def set_contact_table(self, direction: int, table: np.ndarray) -> None:
        """(T, H) contact points of Eq. 10 at each reference frame of ``direction`` (-1 = none)."""
        ...

    def time_reversed(self, states: np.ndarray) -> np.ndarray:
        """(n, D) states with every velocity negated."""
        ...


class ResumableTracker(Tracker, Protocol):
    """A tracker whose state (tracking targets, contact tables, anything its rollouts depend on)
    is saved with the recovery's after each epoch and restored on ``--resume``."""

    def state_arrays(self) -> dict[str, np.ndarray]:
        """Everything a continuation needs, as named numeric or string arrays (no objects)."""
        ...

    def load_state_arrays(self, arrays: Mapping[str, np.ndarray], where: str) -> None:
        """Restore :meth:`state_arrays`; a missing or mismatching entry raises RephoError naming
        ``where`` (the checkpoint file)."""
        ...

    def held_rollout(self, frame: int, direction: int) -> InferenceRollout | None:
        """The farthest rollout from ``frame`` in ``direction`` the tracker holds as it stands
        (nothing is run, nothing changes; a search whose targets changed since is not rewound),
        or None when it holds none."""
        ...


class PolicyTracker:
    """The PPO policies of the recovery as a :class:`Tracker` (one inference env per direction)."""

    def __init__(self, envs: dict[int, RecoveryEnv], agents: dict[int, PPOAgent], num_frames: int) -> None:
        """``envs``: per direction, an env (env 0 is rolled out) whose reference is the direction's
        tracking target; ``agents``: the policy of each direction."""
        if set(envs) != set(agents):
            raise ValueError(f"policy tracker: envs for {sorted(envs)} but agents for {sorted(agents)}")
        self.envs, self.agents, self.num_frames = envs, agents, int(num_frames)

    def rollout(self, frame: int, state: np.ndarray, direction: int, max_steps: int,
                budget_s: float | None = None, until_stuck: bool = False) -> InferenceRollout:
        """Deterministic policy rollout (``budget_s`` is not used: a policy rollout is fast;
        ``until_stuck`` neither: a policy is never stuck, it fails)."""
        return infer(self.envs[direction], self.agents[direction], frame, state, direction, max_steps)

    def set_tracking_target(self, direction: int, frames: np.ndarray, states: np.ndarray,
                            source_direction: int) -> None:
        """Through the direction's env (which shares its reference with the training env)."""
        self.envs[direction].set_tracking_target(frames, states, source_direction)

    def set_contact_table(self, direction: int, table: np.ndarray) -> None:
        """Through the direction's env."""
        self.envs[direction].set_contact_table(table)

    def time_reversed(self, states: np.ndarray) -> np.ndarray:
        """Through any env (all share one state layout)."""
        return next(iter(self.envs.values())).time_reversed(states)
