"""The sampling tracker of :mod:`repho.control` as a :class:`repho.recovery.tracker.Tracker`.

A rollout is one search (:class:`repho.control.search.SamplingTracker`) from the given state and
frame towards the direction's last frame, with the S.6 rules against the tracking target as hard
constraints; it ends at that frame, when the search gives up (no candidate survives a window
after its retries and backtracks: the rollout's early termination, ``terminated``), or at the
budget. What the recovery reads from it:

- ``states``: the best elite's trajectory, the start state first;
- ``rewards``: r_k = exp(-c_k), c_k the search's tracking cost of step k (:mod:`repho.control.cost`,
  built from the task's reward errors): in (0, 1] like the paper's exponential reward terms, and
  monotone in what the search minimises. Only the stored return R (Alg. 2 line 27) uses it, as the
  tie-break between rollouts of about equal length (Alg. 2 line 30);
- contact points (S.2) from the simulated hand joints, object points and hand contact, exactly as
  :class:`repho.recovery.tracking_env.RecoveryTrackingEnv` measures them.

The tracking target is the reference the search reads (``Reference.replace_targets``), shared
with the candidate simulator. Rollouts are deterministic for (start, frame, direction, target,
seed): a :class:`RolloutCache` lets the recovery ask for the same rollout twice without paying
for it twice, and continues a search the time budget cut (the result pass starts from a state an
earlier rollout already started from).
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import torch

from repho.control.candidates import CandidateSimulator
from repho.control.config import TrackerConfig
from repho.control.search import BUDGET, END, Progress, SamplingTracker, SearchState, new_search, result_of
from repho.recovery.buffers import HAND_JOINTS
from repho.recovery.contact_points import contact_points
from repho.recovery.inference import InferenceRollout
from repho.recovery.rollout import Rollout
from repho.task.reference import Reference, Targets
from repho.task.torch_rotations import quat_to_matrix

StartFix = Callable[[np.ndarray], np.ndarray]
"""(D,) state -> (D,) state made valid to start from (:func:`repho.control.start_state.valid_start_state`)."""


@dataclass
class CachedSearch:
    """One search of the cache: its state, the target version it was last run under, its rollout."""

    search: SearchState
    """The search (continued in place when it was cut by the time budget)."""
    version: int
    """The direction's target version when it last ran."""
    run: InferenceRollout | None
    """Its measured rollout once it ended on its own (last frame, ``max_steps``, or giving up);
    None while it was cut by the time budget."""


@dataclass
class RolloutCache:
    """Searches already run, by (frame, direction, start state, seed, max_steps).

    A search is a deterministic function of those and of the targets it read: the frames from its
    start to the farthest window it reached, plus the look-ahead and one frame for the velocity
    differences. An entry is valid while none of those frames' targets changed since it ran; then
    asking for the same rollout returns it (finished) or continues it exactly where the time
    budget cut it (the search state is resumable, docs/tracking.md)."""

    entries: dict[str, CachedSearch] = field(default_factory=dict)
    """Key -> search."""
    hits: int = 0
    """Rollouts served finished from the cache."""
    continued: int = 0
    """Rollouts that continued a search the budget had cut."""

    @staticmethod
    def key(frame: int, direction: int, state: np.ndarray, seed: int, max_steps: int) -> str:
        """A digest of everything a rollout depends on but the targets."""
        h = hashlib.sha1(np.ascontiguousarray(state, dtype=np.float64).tobytes())
        h.update(f"{frame}/{direction}/{seed}/{max_steps}".encode())
        return h.hexdigest()


def frames_read(search: SearchState, horizon: int, num_frames: int) -> tuple[int, int]:
    """(first, last) reference frames whose targets ``search`` has read so far."""
    reached = [search.start_frame] + [node.frame for node in search.nodes]
    lo, hi = min(reached) - horizon - 1, max(reached) + horizon + 1
    return max(lo, 0), min(hi, num_frames - 1)


@dataclass
class SearchRolloutStats:
    """Totals over the rollouts of one :class:`SearchTracker`."""

    rollouts: int = 0
    """Searches run (cache hits not counted)."""
    frames: int = 0
    """Frames tracked by them."""
    control_steps: int = 0
    """Candidate control steps simulated."""
    seconds: float = 0.0
    """Wall time of the searches."""

    @property
    def seconds_per_frame(self) -> float | None:
        """Measured search time per tracked frame (None before the first frame)."""
        return self.seconds / self.frames if self.frames else None


class SearchTracker:
    """Rollouts by search on one scene; the tracking targets live in the shared ``reference``."""

    def __init__(self, simulator: CandidateSimulator, cfg: TrackerConfig, reference: Reference,
                 targets_from_states: Callable[[np.ndarray], Targets], velocity_columns: slice,
                 start_fix: StartFix, contact_point_distance: float, seed: int) -> None:
        """``simulator``: candidates on a backend of ``cfg.samples`` envs over ``reference``;
        ``targets_from_states``: (n, D) states -> :class:`Targets` (B_track updates);
        ``velocity_columns``: the state's velocity columns; ``start_fix``: applied to every start
        state; ``contact_point_distance``: S.2 radius (m); ``seed``: of every search."""
        self.sim, self.cfg, self.reference = simulator, cfg, reference
        self.search = SamplingTracker(simulator, cfg)
        self.targets_from_states = targets_from_states
        self.velocity_columns = velocity_columns
        self.start_fix = start_fix
        self.contact_point_distance = float(contact_point_distance)
        self.seed = int(seed)
        self.num_frames = reference.num_frames
        self.version = {1: 0, -1: 0}
        """Per direction, how many times its tracking target changed."""
        self.changed = {1: np.zeros(self.num_frames, dtype=np.int64), -1: np.zeros(self.num_frames, dtype=np.int64)}
        """Per direction and frame, the version at which its target last changed (0: the input)."""
        self.cache = RolloutCache()
        self.stats = SearchRolloutStats()
        self.on_progress: Callable[[Progress], None] | None = None
        """Called after every window of every search (a progress bar)."""

    # ---------------------------------------------------------------------------- Tracker
    def rollout(self, frame: int, state: np.ndarray, direction: int, max_steps: int,
                budget_s: float | None = None) -> InferenceRollout:
        """One search from ``state`` at ``frame`` (module doc), from the cache when it holds it."""
        start = self.start_fix(np.asarray(state, dtype=np.float64))
        end = self.num_frames - 1 if direction == 1 else 0
        max_steps = int(min(max_steps, abs(end - frame)))
        key = RolloutCache.key(frame, direction, start, self.seed, max_steps)
        entry = self.cache.entries.get(key)
        if entry is not None and not self._unchanged(entry, direction):
            entry = None
        if entry is not None and entry.run is not None:
            self.cache.hits += 1
            return entry.run
        if entry is None:
            # the search ends at the frame max_steps away (its window and look-ahead are cut there)
            entry = CachedSearch(new_search(start, frame, frame + direction * max_steps, direction, self.seed),
                                 self.version[direction], None)
            self.cache.entries[key] = entry
        else:
            self.cache.continued += 1
            entry.search.stopped = ""
        search = entry.search
        before = (len(result_of(search).frames), search.control_steps, search.seconds)
        if max_steps > 0:
            self.search.run(search, budget_s=budget_s, on_progress=self.on_progress)
        res = result_of(search)
        self.stats.rollouts += 1
        self.stats.frames += max(len(res.frames) - before[0], 0)
        self.stats.control_steps += search.control_steps - before[1]
        self.stats.seconds += search.seconds - before[2]
        gave_up = search.stopped not in ("", END, BUDGET)
        run = self._measured(res.frames, res.states, res.hand_contact, res.step_cost, direction, gave_up,
                             search.failed_by)
        entry.version = self.version[direction]
        entry.run = None if search.stopped == BUDGET else run
        return run

    def _unchanged(self, entry: CachedSearch, direction: int) -> bool:
        """No target the entry's search read changed since it last ran."""
        lo, hi = frames_read(entry.search, self.cfg.horizon, self.num_frames)
        return int(self.changed[direction][lo:hi + 1].max()) <= entry.version

    def set_tracking_target(self, direction: int, frames: np.ndarray, states: np.ndarray,
                            source_direction: int) -> None:
        """B_track^direction[frames] <- states, in the reference the search reads."""
        if len(frames) == 0:
            return
        targets = self.targets_from_states(np.asarray(states, dtype=np.float64))
        self.reference.replace_targets(direction, np.asarray(frames), targets, source_direction)
        self.sim.targets_changed()
        self.version[direction] += 1
        self.changed[direction][np.asarray(frames, dtype=np.int64)] = self.version[direction]

    def set_contact_table(self, direction: int, table: np.ndarray) -> None:
        """Stored in the reference (the search's cost does not use Eq. 10's contact points)."""
        self.reference.set_contact_points(direction, table)

    def time_reversed(self, states: np.ndarray) -> np.ndarray:
        """States with their velocity columns negated."""
        out = np.array(states, dtype=np.float64, copy=True)
        out[:, self.velocity_columns] *= -1.0
        return out

    # ---------------------------------------------------------------------------- helpers
    def _measured(self, frames: np.ndarray, states: np.ndarray, hand_contact: np.ndarray, step_cost: np.ndarray,
                  direction: int, gave_up: bool, failed_by: tuple[str, ...]) -> InferenceRollout:
        """The rollout with joints, object points and contact points measured on its states."""
        joints, points = self.measure(states)
        ref_contact = self.reference.contact[torch.as_tensor(frames)]
        cps = contact_points(torch.as_tensor(joints[:, list(HAND_JOINTS)]), torch.as_tensor(points),
                             torch.as_tensor(hand_contact), ref_contact, self.contact_point_distance)
        rewards = np.exp(-np.asarray(step_cost[1:], dtype=np.float64))
        rollout = Rollout(direction, np.asarray(frames, dtype=np.int64), np.asarray(states), cps, rewards)
        return InferenceRollout(rollout, joints, points, np.asarray(hand_contact, dtype=bool), terminated=gave_up,
                                nonfinite=False, causes=tuple(failed_by) if gave_up else ())

    def measure(self, states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(n, 52, 3) joint positions and (n, P, 3) object points of ``states (n, D)``, from the
        candidate simulator's backend (in chunks of its capacity)."""
        backend = self.sim.backend
        cap = backend.num_envs
        joints, points = [], []
        for a in range(0, len(states), cap):
            chunk = np.asarray(states[a:a + cap], dtype=np.float64)
            ids = np.arange(len(chunk))
            backend.set_state(ids, chunk, contact_forces=False)
            frame = backend.frame(ids)
            joints.append(frame.body_pos.double().cpu().numpy())
            rot = quat_to_matrix(frame.object_quat.float())
            points.append(self.reference.world_points(frame.object_pos.float(), rot).double().cpu().numpy())
        return np.concatenate(joints), np.concatenate(points)
