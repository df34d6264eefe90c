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
for it twice, continues a search the time budget cut (the result pass starts from a state an
earlier rollout already started from), and, when a B_track update or a new contact table changed
targets a search read, cuts it back to before the first of them and continues from there instead
of searching its unchanged frames again.

:meth:`SearchTracker.state_arrays` is its state for the recovery's checkpoint: the targets B_track
wrote (bit for bit), the contact tables, the target versions and every cache entry.
"""

from __future__ import annotations

import dataclasses
import hashlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np
import torch

from repho.control.candidates import CandidateSimulator
from repho.control.config import TrackerConfig
from repho.control.search import (CONTINUABLE, END, Progress, SamplingTracker, SearchState, deaths_text, new_search,
                                  result_of, rewind)
from repho.control.result import TrackResult
from repho.control.start_velocity import StartVelocities
from repho.control.state_io import search_state_arrays, search_state_from_arrays
from repho.errors import input_error
from repho.recovery.buffers import DIRECTIONS, HAND_JOINTS, direction_name
from repho.recovery.contact_points import contact_points
from repho.recovery.inference import InferenceRollout
from repho.recovery.rollout import Rollout
from repho.task.reference import Reference, Targets, direction_index
from repho.task.torch_rotations import quat_to_matrix
from repho.utils.array_dict import from_json_array, json_array, need, prefixed, section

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
    differences. An entry is valid while none of those frames' targets or contact points changed since it ran; then
    asking for the same rollout returns it (finished) or continues it exactly where the time
    budget cut it (the search state is resumable, docs/tracking.md). Asked for after a change, it
    is rewound to its last window boundary made from targets before the first changed frame
    (:func:`repho.control.search.rewind`) and continued from there."""

    entries: dict[str, CachedSearch] = field(default_factory=dict)
    """Key -> search."""
    hits: int = 0
    """Rollouts served finished from the cache."""
    continued: int = 0
    """Rollouts that continued a search the budget had cut."""
    rewound: int = 0
    """Searches cut back to before a target that changed under them (then continued)."""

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
                 start_fix: StartFix, contact_point_distance: float, seed: int,
                 start_velocities: StartVelocities | None = None) -> None:
        """``simulator``: candidates on a backend of ``cfg.samples`` envs over ``reference``;
        ``targets_from_states``: (n, D) states -> :class:`Targets` (B_track updates);
        ``velocity_columns``: the state's velocity columns; ``start_fix``: applied to every start
        state; ``contact_point_distance``: S.2 radius (m); ``seed``: of every search;
        ``start_velocities``: the other velocities a search from a kinematic state starts with
        (:mod:`repho.control.start_velocity`), None for none."""
        self.sim, self.cfg, self.reference = simulator, cfg, reference
        self.search = SamplingTracker(simulator, cfg)
        self.targets_from_states = targets_from_states
        self.velocity_columns = velocity_columns
        self.start_fix = start_fix
        self.start_velocities = start_velocities
        self.contact_point_distance = float(contact_point_distance)
        self.seed = int(seed)
        self.num_frames = reference.num_frames
        self.version = {1: 0, -1: 0}
        """Per direction, how many times what its search reads (tracking target or contact table) changed."""
        self.changed = {1: np.zeros(self.num_frames, dtype=np.int64), -1: np.zeros(self.num_frames, dtype=np.int64)}
        """Per direction and frame, the version at which its target or contact points last changed (0: never)."""
        self.cache = RolloutCache()
        self.stats = SearchRolloutStats()
        self.on_progress: Callable[[Progress], None] | None = None
        """Called after every window of every search (a progress bar)."""

    # ---------------------------------------------------------------------------- Tracker
    def rollout(self, frame: int, state: np.ndarray, direction: int, max_steps: int,
                budget_s: float | None = None, until_stuck: bool = False) -> InferenceRollout:
        """One search from ``state`` at ``frame`` (module doc), from the cache when it holds it;
        ``until_stuck``: it also stops at its next backtrack (and goes on from there when asked
        again)."""
        state = np.asarray(state, dtype=np.float64)
        if self.start_velocities is not None:
            state = self.start_velocities.canonical(state, frame, direction, self.start_fix)
        start = self.start_fix(state)
        end = self.num_frames - 1 if direction == 1 else 0
        max_steps = int(min(max_steps, abs(end - frame)))
        key = RolloutCache.key(frame, direction, start, self.seed, max_steps)
        entry = self.cache.entries.get(key)
        if entry is not None and not self._unchanged(entry, direction):
            rewind(entry.search, self._first_change(entry, direction), self.cfg.horizon)
            entry.run = None
            self.cache.rewound += 1
        if entry is not None and entry.run is not None:
            self.cache.hits += 1
            return entry.run
        if entry is None:
            # the search ends at the frame max_steps away (its window and look-ahead are cut there)
            alternatives = None if self.start_velocities is None else \
                self.start_velocities.alternatives(state, start, frame, direction)
            entry = CachedSearch(new_search(start, frame, frame + direction * max_steps, direction, self.seed,
                                            start_alternatives=alternatives),
                                 self.version[direction], None)
            self.cache.entries[key] = entry
        else:
            self.cache.continued += 1
            entry.search.stopped = ""
        search = entry.search
        before = (len(result_of(search).frames), search.control_steps, search.seconds)
        if max_steps > 0:
            self.search.run(search, budget_s=budget_s, on_progress=self.on_progress, stop_at_backtrack=until_stuck)
        res = result_of(search)
        self.stats.rollouts += 1
        self.stats.frames += max(len(res.frames) - before[0], 0)
        self.stats.control_steps += search.control_steps - before[1]
        self.stats.seconds += search.seconds - before[2]
        run, gave_up = self._path_rollout(search, res)
        if not gave_up and search.stopped != END and search.stall_frame >= 0:
            run = dataclasses.replace(run, stuck=stall_note(search))
        entry.version = self.version[direction]
        entry.run = None if search.stopped in CONTINUABLE else run
        return run

    def held_rollout(self, frame: int, direction: int) -> InferenceRollout | None:
        """The cached search from ``frame`` in ``direction`` whose path reaches farthest, measured as
        it stands: a search whose targets changed is not rewound here (its path was simulated all
        the same), None when the cache holds no such search."""
        best = None
        for entry in self.cache.entries.values():
            search = entry.search
            if search.direction != direction or search.start_frame != frame:
                continue
            path = result_of(search)
            if best is None or len(path.frames) > len(best[1].frames):
                best = (search, path)
        if best is None:
            return None
        return self._path_rollout(*best)[0]

    def _path_rollout(self, search: SearchState, path: TrackResult) -> tuple[InferenceRollout, bool]:
        """``search``'s path (:func:`result_of`) as a measured rollout, and whether the search gave up."""
        gave_up = search.stopped not in ("", END, *CONTINUABLE)
        return self._measured(path.frames, path.states, path.hand_contact, path.step_cost, search.direction,
                              gave_up, search.failed_by), gave_up

    def _unchanged(self, entry: CachedSearch, direction: int) -> bool:
        """No target the entry's search read changed since it last ran."""
        lo, hi = frames_read(entry.search, self.cfg.horizon, self.num_frames)
        return int(self.changed[direction][lo:hi + 1].max()) <= entry.version

    def _first_change(self, entry: CachedSearch, direction: int) -> int:
        """The first frame, in the direction of travel, among those the entry's search read whose
        target changed since it last ran."""
        lo, hi = frames_read(entry.search, self.cfg.horizon, self.num_frames)
        frames = lo + np.flatnonzero(self.changed[direction][lo:hi + 1] > entry.version)
        return int(frames.min() if direction == 1 else frames.max())

    def set_tracking_target(self, direction: int, frames: np.ndarray, states: np.ndarray,
                            source_direction: int) -> None:
        """B_track^direction[frames] <- states, in the reference the search reads.

        A cached search whose own path passed every one of these frames it read in exactly the
        state written there, at least a window's reach behind where it goes on from, keeps its
        place: what it goes on to read did not change (the own-target writes of Alg. 3 line 66,
        which hand a search its own states). Any other search that read one of the frames is
        rewound to before it the next time it is asked for (:func:`repho.control.search.rewind`)."""
        if len(frames) == 0:
            return
        frames = np.asarray(frames, dtype=np.int64)
        states = np.asarray(states, dtype=np.float64)
        own = [e for e in self.cache.entries.values()
               if e.search.direction == direction and self._unchanged(e, direction)
               and self._own_path(e, frames, states)]
        targets = self.targets_from_states(states)
        self.reference.replace_targets(direction, frames, targets, source_direction)
        self.sim.targets_changed()
        self.version[direction] += 1
        self.changed[direction][frames] = self.version[direction]
        for entry in own:
            entry.version = self.version[direction]

    def _own_path(self, entry: CachedSearch, frames: np.ndarray, states: np.ndarray) -> bool:
        """Every frame of ``frames`` the entry's search read lies on its own path, holds the very
        state of ``states`` and lies more than the look-ahead and one frame behind its current
        boundary (the next window reads nothing there)."""
        search = entry.search
        lo, hi = frames_read(search, self.cfg.horizon, self.num_frames)
        inside = (frames >= lo) & (frames <= hi)
        if not inside.any():
            return True
        path = result_of(search)
        at = {int(f): k for k, f in enumerate(path.frames)}
        tip = search.frame
        for f, state in zip(frames[inside], states[inside]):
            k = at.get(int(f))
            if k is None or not np.array_equal(path.states[k], state):
                return False
            if (tip - int(f)) * search.direction <= self.cfg.horizon + 1:
                return False
        return True

    def set_contact_table(self, direction: int, table: np.ndarray) -> None:
        """Eq. 10's contact points of ``direction``, in the reference the search's cost reads; the
        frames whose points changed count as changed targets (a cached search over them is redone)."""
        before = self.reference.contact_points[int(direction_index(direction))].cpu().numpy().copy()
        self.reference.set_contact_points(direction, table)
        after = self.reference.contact_points[int(direction_index(direction))].cpu().numpy()
        frames = np.flatnonzero((before != after).any(axis=1))
        if len(frames):
            self.version[direction] += 1
            self.changed[direction][frames] = self.version[direction]

    def time_reversed(self, states: np.ndarray) -> np.ndarray:
        """States with their velocity columns negated."""
        out = np.array(states, dtype=np.float64, copy=True)
        out[:, self.velocity_columns] *= -1.0
        return out

    # ---------------------------------------------------------------------------- checkpoint
    def state_arrays(self) -> dict[str, np.ndarray]:
        """Targets written by B_track updates (the reference's packed rows, per direction, at the
        frames whose version is not 0), both contact tables, the target versions, the totals and
        every cache entry (one whose targets changed is rewound when it is asked for again)."""
        out: dict[str, np.ndarray] = {
            "version": np.array([self.version[d] for d in DIRECTIONS], dtype=np.int64),
            "changed": np.stack([self.changed[d] for d in DIRECTIONS]),
            "contact_points": self.reference.contact_points.cpu().numpy().copy(),
            "stats": json_array(dataclasses.asdict(self.stats)),
        }
        for d in DIRECTIONS:
            frames = np.flatnonzero(self.changed[d])
            out[f"targets/{direction_name(d)}/frames"] = frames
            out[f"targets/{direction_name(d)}/rows"] = self.reference.target_rows(d, frames)
            out[f"targets/{direction_name(d)}/replaced"] = self.reference.replaced[int(direction_index(d)), frames]
        out.update(prefixed("cache", cache_arrays(self.cache)))
        return out

    def load_state_arrays(self, arrays: Mapping[str, np.ndarray], where: str) -> None:
        """Restore :meth:`state_arrays` (and tell the candidate simulator the targets changed)."""
        changed = np.asarray(need(arrays, "changed", where), dtype=np.int64)
        if changed.shape != (2, self.num_frames):
            raise input_error(where, "tracker/changed", f"shape {changed.shape}: written for a clip of another "
                                                        f"length (this one has {self.num_frames} frames)")
        version = need(arrays, "version", where)
        for i, d in enumerate(DIRECTIONS):
            self.version[d], self.changed[d] = int(version[i]), changed[i].copy()
            name = direction_name(d)
            frames = need(arrays, f"targets/{name}/frames", where)
            replaced = np.asarray(need(arrays, f"targets/{name}/replaced", where), dtype=bool)
            if replaced.shape != np.shape(frames):
                raise input_error(where, f"tracker/targets/{name}/replaced", f"shape {replaced.shape}, expected "
                                                                          f"{np.shape(frames)}")
            self.reference.restore_target_rows(d, frames, need(arrays, f"targets/{name}/rows", where), replaced)
            self.reference.set_contact_points(d, need(arrays, "contact_points", where)[i])
        self.sim.targets_changed()
        self.stats = SearchRolloutStats(**from_json_array(arrays, "stats", where))
        self.cache = cache_from_arrays(section(arrays, "cache"), where)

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


def stall_note(search: SearchState) -> str:
    """``last window with no survivor after frame F (object 3072, joints 12)``."""
    return f"last window with no survivor after frame {search.stall_frame} ({deaths_text(search.stall_deaths)})"


def cache_arrays(cache: RolloutCache) -> dict[str, np.ndarray]:
    """``cache`` as named arrays: ``keys``, ``counts`` (hits, continued) and per entry i
    ``i/version``, ``i/search/...`` (:func:`repho.control.state_io.search_state_arrays`) and, once
    it ended on its own, ``i/run/...`` (:func:`rollout_arrays`)."""
    out: dict[str, np.ndarray] = {"keys": np.array(list(cache.entries), dtype=str),
                                  "counts": np.array([cache.hits, cache.continued, cache.rewound], dtype=np.int64)}
    for i, entry in enumerate(cache.entries.values()):
        out[f"{i}/version"] = np.array(entry.version, dtype=np.int64)
        out.update(prefixed(f"{i}/search", search_state_arrays(entry.search)))
        if entry.run is not None:
            out.update(prefixed(f"{i}/run", rollout_arrays(entry.run)))
    return out


def cache_from_arrays(arrays: Mapping[str, np.ndarray], where: str) -> RolloutCache:
    """Inverse of :func:`cache_arrays`."""
    keys = need(arrays, "keys", where)
    hits, continued, rewound = (int(x) for x in need(arrays, "counts", where))
    entries = {}
    for i, key in enumerate(keys):
        run = section(arrays, f"{i}/run")
        entries[str(key)] = CachedSearch(search_state_from_arrays(section(arrays, f"{i}/search"), where),
                                         int(need(arrays, f"{i}/version", where)),
                                         rollout_from_arrays(run, where) if run else None)
    return RolloutCache(entries, hits, continued, rewound)


_ROLLOUT_ARRAYS = ("frames", "states", "cps", "rewards")
_MEASURED_ARRAYS = ("joints", "object_points", "hand_contact")


def rollout_arrays(run: InferenceRollout) -> dict[str, np.ndarray]:
    """A measured rollout as named arrays (its flags and causes included)."""
    out = {name: getattr(run.rollout, name) for name in _ROLLOUT_ARRAYS}
    out.update({name: getattr(run, name) for name in _MEASURED_ARRAYS})
    out["direction"] = np.array(run.rollout.direction, dtype=np.int64)
    out["flags"] = np.array([run.terminated, run.nonfinite], dtype=bool)
    out["causes"] = np.array(list(run.causes), dtype=str)
    out["stuck"] = np.array(run.stuck)
    return out


def rollout_from_arrays(arrays: Mapping[str, np.ndarray], where: str) -> InferenceRollout:
    """Inverse of :func:`rollout_arrays`."""
    part = {name: np.array(need(arrays, name, where)) for name in _ROLLOUT_ARRAYS + _MEASURED_ARRAYS}
    terminated, nonfinite = (bool(x) for x in need(arrays, "flags", where))
    rollout = Rollout(int(need(arrays, "direction", where)), *(part[name] for name in _ROLLOUT_ARRAYS))
    return InferenceRollout(rollout, *(part[name] for name in _MEASURED_ARRAYS), terminated=terminated,
                            nonfinite=nonfinite, causes=tuple(str(c) for c in need(arrays, "causes", where)),
                            stuck=str(need(arrays, "stuck", where)))
