"""Algorithms 2-3 on a tracker that searches (:class:`repho.recovery.search_tracker.SearchTracker`).

The buffers, the start sampling, the buffer updates and the result are the very functions the PPO
recovery uses (:mod:`repho.recovery.buffers`, :mod:`.sampling`, :mod:`.updates`, :mod:`.result`);
what an epoch is differs (docs/recovery.md, "On the sampling tracker"):

- **epoch** e: per direction, Alg. 2 lines 10-12 (the switch to adaptive mode), the contact
  table of Eq. 10, then :attr:`SearchRecoveryConfig.rollouts_per_epoch` rollouts, each one search
  from a start chosen by Alg. 2 lines 13-20 (epoch 1: the first from the direction's first frame,
  where the result starts, with the input K there), each followed by the intra-direction update
  of lines 23-39 on what it passed;
- every ``cross_period`` epochs the inter-direction cross update (Alg. 3 lines 41-53), every
  ``track_period`` epochs the tracking-target update (lines 54-73): a rollout of each direction
  from its best stored state (both before any write), whose states replace B_track where the
  stricter conditions hold; the new targets go into the reference the searches read; then, with
  ``cross_at_stuck``, a direction whose search from its first frame is stuck on a frame the
  opponent's passed gets the opponent's states as targets from their seam on
  (:mod:`repho.recovery.seam`); within an
  epoch each direction gets an equal share of the time left, except that a forward search the
  share stops on its way goes on until it is stuck, at its ``forward_patience``-th backtrack
  (``forward_first``), and a backward search that
  is stuck short of it, of no use to the result yet, hands it the rest of the epoch
  (``short_backward_yields``); a forward search from frame 0 that
  reaches the last frame and passes S.6 against the input ends the epoch and the run
  (``stop_when_whole``);
- **result**: the forward rollout from frame 0 with restarts from buffer states, S.6 checked
  against the input (:func:`repho.recovery.result.recover_result`), given the time left; before
  it, with ``longest_start_first``, the forward search from the buffer's longest state when that
  promises more frames than the search from frame 0 holds, joined to the pass's result when that
  makes the longest piece longer. It
  searches with the cost of the last epoch, whose Eq. 10 contact table was set at that epoch's
  start: a policy's inference runs the policy as trained, with no reward, and for a search the
  cost is the policy; a table rebuilt from what the epoch stored would mark the frames whose
  points it changes and rewind the epoch's forward search there, to search again in the little
  time the pass has (on the `medium` noisy plastic box 001 of draw 2: 0-18 against the 0-99 the
  epoch's search held, docs/recovery.md).

Nothing here knows how a rollout is made: it only calls the :class:`~repho.recovery.tracker.Tracker`
interface, so the same driver runs on any tracker (the tests drive it with a toy one).

Between epochs its whole state is :meth:`SearchRecovery.state_arrays` (buffers, samplers, the
start-sampling RNG, the epoch count and the tracker's state), plain arrays for a data-only
checkpoint; :meth:`SearchRecovery.load_state_arrays` on a recovery built the same way continues
with the next epoch exactly as the uninterrupted run does.
"""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np

from repho.errors import input_error
from repho.recovery.buffers import (BACKWARD, DIRECTIONS, FORWARD, DirectionBuffers, direction_name, from_arrays,
                                    init_direction, to_arrays)
from repho.recovery.config import RecoveryConfig, SearchRecoveryConfig
from repho.recovery.contact_points import contact_table
from repho.recovery.inference import InferenceRollout
from repho.recovery.result import (KinematicCheck, RecoveryResult, longest_simulated, longest_start, path_result,
                                   recover_result, with_later_piece)
from repho.recovery.sampling import DirectionSampler, Starts, maybe_switch, new_sampler, sample_starts
from repho.recovery.seam import Seam, frames_after, seam_frame
from repho.recovery.tracker import ResumableTracker
from repho.recovery.updates import best_state, inter_cross_update, intra_update, track_update
from repho.task.config import TerminationConfig
from repho.utils.array_dict import from_json_array, json_array, need, prefixed, section


@dataclass
class SearchEpoch:
    """What one epoch did."""

    epoch: int
    """Epochs completed, this one included."""
    seconds: float
    """Wall time of the epoch."""
    counts: dict[str, int] = field(default_factory=dict)
    """``<direction>/<name>``: rollouts, frames tracked, self / cross writes; ``cross/...``,
    ``track/...``: Alg. 3 writes."""
    events: list[str] = field(default_factory=list)
    """Human-readable notes: each rollout's range and end, mode switches, Alg. 3 updates."""
    whole: bool = False
    """A forward search from frame 0 reached the last frame without an S.6 failure against the
    input (:attr:`SearchRecoveryConfig.stop_when_whole`): the epoch ended there, and the run ends."""


@dataclass(frozen=True)
class Phase:
    """Where the recovery is, for a progress bar."""

    name: str
    """``epoch N: forward``, ``epoch N: backward``, ``epoch N: tracking targets``, ``result``, with
    ``, frame F`` while a search runs."""
    elapsed_s: float
    """Wall time since the run started."""
    budget_s: float
    """The run's wall budget."""


class SearchRecovery:
    """Buffers and samplers of both directions (one with ``forward_only``) over one tracker."""

    def __init__(self, tracker: ResumableTracker, kin_states: dict[int, np.ndarray], cfg: RecoveryConfig,
                 schedule: SearchRecoveryConfig, seed: int,
                 passes: Callable[[InferenceRollout], bool] | None = None) -> None:
        """``kin_states``: per direction, K as (T, D) simulator states in that direction's time;
        ``passes``: whether a forward rollout holds every S.6 rule against the input (the result
        pass's check), for :attr:`SearchRecoveryConfig.stop_when_whole`; None: it never stops early."""
        self.passes = passes
        self.tracker = tracker
        self.cfg = schedule.recovery_config(cfg)
        self.schedule = schedule
        self.directions = (FORWARD,) if cfg.forward_only else DIRECTIONS
        self.kin = {d: np.asarray(kin_states[d], dtype=np.float64) for d in self.directions}
        self.num_frames = int(self.kin[FORWARD].shape[0])
        self.bufs: dict[int, DirectionBuffers] = {d: init_direction(self.kin[d], d) for d in self.directions}
        self.samplers: dict[int, DirectionSampler] = {d: new_sampler(d) for d in self.directions}
        self.rng = np.random.default_rng(seed)
        self.epoch = 0
        """Epochs completed."""
        self.whole = False
        """An epoch ended because the result is whole (:attr:`SearchEpoch.whole`): no more epochs."""
        self.result_source = ""
        """What :meth:`result` returned: ``result pass``, or ``held forward search`` when a forward
        search from frame 0 the run held before the pass reached farther (empty before)."""
        self.pass_longest = 0
        """Frames of the longest simulated piece the result pass itself found (whichever was returned)."""
        self.later_start = None
        """Where the result's later piece starts (:attr:`SearchRecoveryConfig.longest_start_first`)
        when :meth:`result` joined one; None otherwise."""

    # ------------------------------------------------------------------------------- epochs
    def run_epoch(self, deadline: float, on_phase: Callable[[str], None] | None = None) -> SearchEpoch:
        """One epoch (module doc); rollouts get the time left before ``deadline`` (monotonic s)."""
        t0 = time.monotonic()
        self.epoch += 1
        report = SearchEpoch(self.epoch, 0.0)
        tally: Counter[str] = Counter()
        forward: tuple[int, np.ndarray, InferenceRollout] | None = None  # (frame, state, rollout) of its last search
        for i, d in enumerate(self.directions):
            name = direction_name(d)
            bufs, sampler = self.bufs[d], self.samplers[d]
            if maybe_switch(sampler, bufs, self.epoch, self.cfg):
                report.events.append(f"{name}: adaptive sampling from epoch {self.epoch}")
            self.tracker.set_contact_table(d, contact_table(bufs.self_.cp, bufs.self_.length))
            if on_phase is not None:
                on_phase(f"epoch {self.epoch}: {name}")
            # each direction gets an equal share of the time left (a search the share cuts is
            # continued exactly when the same rollout is asked for again)
            share = time.monotonic() + (deadline - time.monotonic()) / (len(self.directions) - i)
            starts = self._starts(d)
            for k in range(len(starts.frames)):
                left = share - time.monotonic()
                if left <= 0:
                    break
                frame = int(starts.frames[k])
                short = d == BACKWARD and self._may_yield(forward)
                run = self.tracker.rollout(frame, starts.states[k], d, self._max_steps(), left, until_stuck=short)
                if short and self._yielded(run, share):
                    if self._short_of(run, forward[2]):
                        run = self._yield_to_forward(run, forward, deadline, report, tally)
                    else:  # of use already: on with its share
                        run = self.tracker.rollout(frame, starts.states[k], d, self._max_steps(),
                                                   max(share - time.monotonic(), 0.0))
                if d == FORWARD and self.schedule.forward_first and self._on_its_way(run):
                    # cut by its share on its way: on with the epoch's time until it is stuck, that
                    # is, until its forward_patience-th backtrack
                    for _ in range(self.schedule.forward_patience):
                        run = self.tracker.rollout(frame, starts.states[k], d, self._max_steps(),
                                                   max(deadline - time.monotonic(), 0.0), until_stuck=True)
                        if not self._on_its_way(run) or time.monotonic() >= deadline:
                            break
                self._store(d, run, tally)
                report.events.append(f"{name}: {frame} -> {run.rollout.t_end} ({self._ending(run)})")
                if d == FORWARD:
                    forward = (frame, starts.states[k], run)
                    self._mark_whole(frame, run, report)
                    if report.whole:
                        break
            if report.whole:
                self.whole = True
                report.counts = dict(tally)
                report.seconds = time.monotonic() - t0
                return report
        if not self.cfg.forward_only and self.epoch % self.cfg.cross_period == 0:
            written = inter_cross_update(self.bufs[1], self.bufs[-1], self.cfg, self.epoch, self.kin,
                                         self.tracker.time_reversed)
            for d, n in written.items():
                tally[f"cross/{direction_name(d)}"] += n
            report.events.append(f"cross update: {written[1]} forward / {written[-1]} backward slot-3 writes")
        if self.cfg.kinematic_update and self.epoch % self.cfg.track_period == 0:
            if on_phase is not None:
                on_phase(f"epoch {self.epoch}: tracking targets")
            for d, (own, opp) in self.track_updates(deadline).items():
                tally[f"track/{direction_name(d)}_own"] += own
                tally[f"track/{direction_name(d)}_opponent"] += opp
                report.events.append(f"tracking target from {direction_name(d)}: {own} own / {opp} opponent frames")
        if self._crossing_on():
            for d, (seam, written) in self.crossings().items():
                tally[f"track/{direction_name(d)}_crossing"] += written
                report.events.append(
                    f"crossing: {direction_name(d)} targets after frame {seam.frame} are the "
                    f"{direction_name(-d)} search's states ({written} frames; paths "
                    f"{100 * seam.distance:.1f} cm apart there, {seam.overlap} frames in common)")
        report.counts = dict(tally)
        report.seconds = time.monotonic() - t0
        return report

    def _store(self, d: int, run: InferenceRollout, tally: Counter[str]) -> None:
        """Alg. 2 lines 23-39 on what ``run`` (of direction ``d``) passed, counted in ``tally``."""
        every_frame = self.samplers[d].adaptive or self.schedule.store_passed_frames
        stats = intra_update(self.bufs[d], run.rollout, self.cfg, every_frame, self.epoch, self.kin[d])
        name = direction_name(d)
        tally[f"{name}/rollouts"] += 1
        tally[f"{name}/frames"] += run.rollout.steps
        tally[f"{name}/self_writes"] += stats.self_writes
        tally[f"{name}/cross_writes"] += stats.cross_writes

    def _may_yield(self, forward: tuple[int, np.ndarray, InferenceRollout] | None) -> bool:
        """:attr:`SearchRecoveryConfig.short_backward_yields` applies: the epoch's forward search
        stopped on its way, stuck (not ended, not given up)."""
        return (self.schedule.short_backward_yields and forward is not None and not forward[2].terminated
                and forward[2].rollout.t_end != self.num_frames - 1)

    def _yielded(self, run: InferenceRollout, share: float) -> bool:
        """A search asked to stop at its next backtrack stopped before its time share ended,
        neither at its last frame nor given up: it came to a backtrack."""
        last = self.num_frames - 1 if run.rollout.direction == FORWARD else 0
        return (not run.terminated and run.rollout.t_end != last and run.rollout.steps < self._max_steps()
                and time.monotonic() < share)

    @staticmethod
    def _short_of(run: InferenceRollout, forward: InferenceRollout) -> bool:
        """A backward search that travelled fewer frames than the forward one and has not reached
        the frame the forward one stopped at: its piece is of no use to the result yet, neither as
        a longer piece (:attr:`SearchRecoveryConfig.longest_start_first`) nor to cross over."""
        return run.rollout.steps < forward.rollout.steps and run.rollout.t_end > forward.rollout.t_end

    def _yield_to_forward(self, run: InferenceRollout, forward: tuple[int, np.ndarray, InferenceRollout],
                          deadline: float, report: SearchEpoch, tally: Counter[str]) -> InferenceRollout:
        """:attr:`SearchRecoveryConfig.short_backward_yields`: the epoch's forward search goes on
        with the epoch's time left, its frames stored; then the backward search ``run`` (stopped at
        its backtrack) as it stands, which the caller stores."""
        frame, state, _ = forward
        report.events.append(f"backward: stuck at {run.rollout.t_end} after {run.rollout.steps} frames, short of "
                             "the forward search: the forward search goes on with the epoch's time")
        more = self.tracker.rollout(frame, state, FORWARD, self._max_steps(), max(deadline - time.monotonic(), 0.0))
        self._store(FORWARD, more, tally)
        report.events.append(f"forward: {frame} -> {more.rollout.t_end} ({self._ending(more)})")
        self._mark_whole(frame, more, report)
        return run

    def _mark_whole(self, frame: int, run: InferenceRollout, report: SearchEpoch) -> None:
        """The epoch's report says the result is whole when the forward ``run`` from ``frame`` is."""
        if self._whole(frame, run):
            report.whole = True
            report.events.append("forward: the search from frame 0 reached the last frame, every S.6 rule "
                                 "held against the input: the result is whole, the run ends")

    def _crossing_on(self) -> bool:
        return self.schedule.cross_at_stuck and not self.cfg.forward_only and self.cfg.kinematic_update

    def crossings(self) -> dict[int, tuple[Seam, int]]:
        """:attr:`SearchRecoveryConfig.cross_at_stuck` (:mod:`repho.recovery.seam`): per direction
        whose farthest search from its first frame stopped short of its last frame on a frame the
        opponent's farthest search from its own first frame passed, that direction's targets after
        the seam become the opponent's states there (B_track and the tracker's reference, written
        by the opponent); (seam, frames written) per direction that got them. Both paths are read
        before either direction is written."""
        last = {FORWARD: self.num_frames - 1, BACKWARD: 0}
        held = {d: self.tracker.held_rollout(last[-d], d) for d in self.directions}
        out: dict[int, tuple[Seam, int]] = {}
        for d in self.directions:
            own, opp = held[d], held[-d]
            if own is None or opp is None or own.rollout.t_end == last[d]:
                continue
            seam = seam_frame(own.rollout.frames, own.joints, own.object_points,
                              opp.rollout.frames, opp.joints, opp.object_points)
            if seam is None:
                continue
            frames = frames_after(seam.frame, d, self.num_frames)
            at = {int(f): k for k, f in enumerate(opp.rollout.frames)}
            states = opp.rollout.states[[at[int(f)] for f in frames]]
            tb = self.bufs[d].track
            if (tb.writer[frames] == -d).all() and np.array_equal(tb.state[frames], states):
                continue  # written so by an earlier epoch: writing again would rewind the search on them
            tb.state[frames], tb.writer[frames], tb.epoch[frames] = states, np.int8(-d), self.epoch
            self.tracker.set_tracking_target(d, frames, states, -d)
            out[d] = (seam, len(frames))
        return out

    def _starts(self, d: int) -> Starts:
        n = self.schedule.rollouts_per_epoch
        if self.epoch > 1:
            return sample_starts(self.samplers[d], self.bufs[d], self.kin[d], n, self.rng)
        first = 0 if d == FORWARD else self.num_frames - 1
        rest = sample_starts(self.samplers[d], self.bufs[d], self.kin[d], n - 1, self.rng) if n > 1 else None
        frames = np.array([first], dtype=np.int64)
        states = self.kin[d][[first]]
        cps = np.full((1, self.bufs[d].self_.cp.shape[2]), -1, dtype=np.int32)
        if rest is None:
            return Starts(frames=frames, slots=np.array([-1]), states=states, cps=cps)
        return Starts(frames=np.concatenate([frames, rest.frames]), slots=np.concatenate([[-1], rest.slots]),
                      states=np.concatenate([states, rest.states]), cps=np.concatenate([cps, rest.cps]))

    def _on_its_way(self, run: InferenceRollout) -> bool:
        """A forward rollout its time share stopped: not terminated, short of the last frame and
        of the frame cap (where it is in a hard place, its next backtrack comes soon)."""
        return (not run.terminated and run.rollout.t_end != self.num_frames - 1
                and run.rollout.steps < self._max_steps())

    def _whole(self, frame: int, run: InferenceRollout) -> bool:
        """A forward rollout from frame 0 that reached the last frame and passes (``passes``)."""
        return (self.schedule.stop_when_whole and self.passes is not None and frame == 0 and not run.terminated
                and run.rollout.t_end == self.num_frames - 1 and self.passes(run))

    def _ending(self, run: InferenceRollout) -> str:
        if run.terminated:
            return "gave up: " + ("+".join(run.causes) or "no survivor")
        last = self.num_frames - 1 if run.rollout.direction == FORWARD else 0
        if run.rollout.t_end == last:
            return "ended"
        return "stopped: time share or max_rollout_frames" + (f"; {run.stuck}" if run.stuck else "")

    def _max_steps(self) -> int:
        cap = self.schedule.max_rollout_frames
        return cap if cap > 0 else self.num_frames

    def track_updates(self, deadline: float) -> dict[int, tuple[int, int]]:
        """Alg. 3 lines 55-72: per direction the rollout from its best stored state (given the
        time left before ``deadline``, none at all when it has passed), all of them before any
        write, then each one's buffer writes and the new targets handed to the tracker; per
        direction (own, opponent) frames written. Rolling out both first keeps a search from
        being rewound, within the update, by the other direction's writes (the paper rolls the
        two policies out side by side)."""
        runs = {d: self._track_rollout(d, deadline) for d in self.directions}
        written = {}
        for d in self.directions:
            run = runs[d]
            if run is None:
                written[d] = (0, 0)
                continue
            stats = track_update(self.bufs[d], self.bufs.get(-d), run.rollout.frames, run.rollout.states, self.cfg,
                                 self.epoch)
            for x in (d, -d):
                if x in self.bufs:
                    tb = self.bufs[x].track
                    frames = np.flatnonzero((tb.epoch == self.epoch) & (tb.writer == d))
                    if len(frames):
                        self.tracker.set_tracking_target(x, frames, tb.state[frames], d)
            written[d] = (stats.own_writes, stats.opponent_writes)
        return written

    def _track_rollout(self, d: int, deadline: float) -> InferenceRollout | None:
        """Alg. 3 line 59 for direction ``d``; None when no rollout of it got anywhere yet."""
        bufs = self.bufs[d]
        t_best, s_best = best_state(bufs)
        if bufs.self_.length[t_best, s_best] == 0:
            return None
        # the search from that state goes on with the time left; with none left it is what the
        # search from there found so far (the cache holds it: the epoch's own search)
        left = max(deadline - time.monotonic(), 0.0)
        return self.tracker.rollout(t_best, bufs.self_.state[t_best, s_best], d, self.num_frames, left)

    # ------------------------------------------------------------------------------- checkpoint
    def state_arrays(self) -> dict[str, np.ndarray]:
        """Everything the next epoch depends on, as named arrays (module doc): ``epoch``, ``whole``,
        ``directions``, ``rng`` (the bit generator's state, JSON), per direction
        ``buffers/<dir>/<self|cross|track>/<field>`` (states included) and
        ``sampler/<dir>/<adaptive|queue>`` (Alg. 2 line 6's mode and the traverse-RSI queue), and
        the tracker's state under ``tracker/``."""
        out: dict[str, np.ndarray] = {
            "epoch": np.array(self.epoch, dtype=np.int64),
            "whole": np.array(self.whole),
            "directions": np.array(self.directions, dtype=np.int64),
            "rng": json_array(self.rng.bit_generator.state),
        }
        for d in self.directions:
            name = direction_name(d)
            out.update(prefixed("buffers", to_arrays(self.bufs[d], with_states=True)))
            out[f"sampler/{name}/adaptive"] = np.array(self.samplers[d].adaptive)
            out[f"sampler/{name}/queue"] = self.samplers[d].queue.copy()
        out.update(prefixed("tracker", self.tracker.state_arrays()))
        return out

    def load_state_arrays(self, arrays: Mapping[str, np.ndarray], where: str) -> None:
        """Restore :meth:`state_arrays` into this recovery (built for the same clip and config);
        a mismatch raises RephoError naming ``where`` (the checkpoint file)."""
        directions = tuple(int(d) for d in need(arrays, "directions", where))
        if directions != self.directions:
            raise input_error(where, "directions", f"{list(directions)}, this run has {list(self.directions)} "
                                                   "(--forward-only must match)")
        bufs = section(arrays, "buffers")
        for d in self.directions:
            self.bufs[d] = self._checked(from_arrays(bufs, d, where), where)
            name = direction_name(d)
            self.samplers[d].adaptive = bool(need(arrays, f"sampler/{name}/adaptive", where))
            self.samplers[d].queue = np.array(need(arrays, f"sampler/{name}/queue", where), dtype=np.int64)
        self.rng.bit_generator.state = from_json_array(arrays, "rng", where)
        self.epoch = int(need(arrays, "epoch", where))
        self.whole = bool(need(arrays, "whole", where))
        self.tracker.load_state_arrays(section(arrays, "tracker"), where)

    def _checked(self, bufs: DirectionBuffers, where: str) -> DirectionBuffers:
        """``bufs`` when its arrays have this run's shapes (T frames, D state values) and dtypes."""
        fresh = self.bufs[bufs.direction]
        for part in ("self_", "cross", "track"):
            for key, want in vars(getattr(fresh, part)).items():
                got = getattr(getattr(bufs, part), key)
                if got.shape != want.shape or got.dtype != want.dtype:
                    raise input_error(where, f"{direction_name(bufs.direction)}/{part.rstrip('_')}/{key}",
                                      f"{got.dtype} {got.shape}, this run needs {want.dtype} {want.shape}")
        return bufs

    # ------------------------------------------------------------------------------- result
    def result(self, kin: KinematicCheck, termination: TerminationConfig, deadline: float | None) -> RecoveryResult:
        """The forward rollout from frame 0 with restarts, S.6 against the input (module doc);
        when the forward search from frame 0 the run held before it (made over earlier targets,
        simulated all the same) passes the input's rules over a longer piece than the pass's
        longest, that search with kinematic fallback after it instead (:attr:`result_source`): a
        tracking-target update must not take away a path the method had found. With
        :attr:`SearchRecoveryConfig.longest_start_first`, a later piece first (:attr:`later_start`)."""
        fwd, kin_states = self.bufs[FORWARD], self.kin[FORWARD]
        # before the pass rewinds it; the pass keeps the contact table of the last epoch (module doc)
        held = self.tracker.held_rollout(0, FORWARD)
        kept = None if held is None else path_result(held, kin_states, kin, termination)
        later = self._later_piece(0 if kept is None else longest_simulated(kept), deadline)
        restart = self.schedule.restart_min_length
        res = recover_result(self.tracker, fwd, kin_states, kin, termination,
                             self.cfg.l_valid_1 if restart is None else restart, deadline)
        self.result_source, self.pass_longest = "result pass", longest_simulated(res)
        if kept is not None and longest_simulated(kept) > self.pass_longest:
            self.result_source, res = "held forward search", kept
        self.later_start = None
        if later is not None:
            joined = with_later_piece(res, later, kin_states, kin, termination)
            if longest_simulated(joined) > longest_simulated(res):
                self.later_start, res = int(later.rollout.frames[0]), joined
        return res

    def _later_piece(self, held: int, deadline: float | None) -> InferenceRollout | None:
        """:attr:`SearchRecoveryConfig.longest_start_first`: the forward search from the forward
        buffer's longest state when its L exceeds ``held`` frames (the forward search from frame 0
        as the run holds it), given the time left; None when there is none."""
        if not self.schedule.longest_start_first:
            return None
        start = longest_start(self.bufs[FORWARD], held)
        if start is None:
            return None
        t, s = start
        left = None if deadline is None else max(deadline - time.monotonic(), 0.0)
        return self.tracker.rollout(t, self.bufs[FORWARD].self_.state[t, s], FORWARD, self.num_frames, left)

    def summary(self) -> dict[str, object]:
        """Buffer facts per direction, for result.json."""
        return {direction_name(d): {"adaptive": self.samplers[d].adaptive,
                                    "mean_L": float(b.self_.length.mean()), "max_L": int(b.self_.length.max()),
                                    "track_replaced": int((b.track.writer != 0).sum())}
                for d, b in self.bufs.items()}


