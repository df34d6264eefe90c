"""Algorithms 2-3 on a searching tracker (recovery/search_recovery.py), driven by a toy tracker."""

from __future__ import annotations

import dataclasses
import time

import numpy as np
import pytest
from recovery_toy_tracker import ToyTracker, kinematic_states

from repho.errors import RephoError
from repho.recovery.config import RecoveryConfig, SearchRecoveryConfig
from repho.recovery.result import CUT as CUT_SHORT
from repho.recovery.result import END, FALLBACK, KinematicCheck, Segment
from repho.recovery.search_recovery import SearchRecovery
from repho.task.config import TerminationConfig

T = 100
NOISY_FWD = 30
"""The forward search gives up here (its target is noisy) ..."""
NOISY_BWD = 10
"""... and the backward one here, so the backward search reaches frame 30 from 99 (69 frames > n2)."""


def _kin() -> KinematicCheck:
    return KinematicCheck(joints=np.tile([0.0, 0.0, 1.0], (T, 52, 1)), object_points=np.zeros((T, 4, 3)),
                          contact=np.zeros((T, 2), dtype=bool))


def _recovery(cfg: RecoveryConfig = RecoveryConfig.paper(), **schedule) -> tuple[SearchRecovery, ToyTracker]:
    tracker = ToyTracker(T, noisy_forward=(NOISY_FWD,), noisy_backward=(NOISY_BWD,))
    return SearchRecovery(tracker, kinematic_states(T), cfg, SearchRecoveryConfig(**schedule), seed=0), tracker


def _run(rec: SearchRecovery, epochs: int):
    far = time.monotonic() + 3600
    reports = [rec.run_epoch(far) for _ in range(epochs)]
    return reports, rec.result(_kin(), TerminationConfig(), far)


def test_epoch_one_starts_each_direction_at_its_first_frame_and_stores_what_a_long_search_passed():
    rec, tracker = _recovery()
    report = rec.run_epoch(time.monotonic() + 60)
    assert tracker.calls[:2] == [(0, 1), (T - 1, -1)]
    assert report.events[:2] == [f"forward: 0 -> {NOISY_FWD - 1} (gave up: object)",
                                 f"backward: {T - 1} -> {NOISY_BWD + 1} (gave up: object)"]
    fwd, bwd = rec.bufs[1].self_, rec.bufs[-1].self_
    # the forward search (29 frames, not more than L_valid,2 = 40) stores its start only ...
    own_fwd = fwd.writer == 1
    assert fwd.length[0].max() == NOISY_FWD - 1 and np.flatnonzero(own_fwd.any(axis=1)).tolist() == [0]
    # ... the backward one (88 frames) every frame it passed, with the length left from there
    # (its last frame, L = 0, no rule stores)
    passed = np.arange(NOISY_BWD + 2, T)
    own_bwd = (bwd.writer == -1).any(axis=1)
    assert np.flatnonzero(own_bwd).tolist() == passed.tolist()
    np.testing.assert_array_equal(bwd.length[passed, :2].max(axis=1), passed - (NOISY_BWD + 1))
    # so the cross update has backward states to seed the forward slot 3 with (L_d > m)
    seeded = np.flatnonzero(fwd.writer[:, 2] == -1)
    assert seeded.tolist() == list(range(NOISY_BWD + 1, T - 1 - RecoveryConfig().m))


def test_with_the_printed_traverse_rule_epoch_one_stores_only_the_starts():
    rec, _ = _recovery(store_passed_frames=False)
    rec.run_epoch(time.monotonic() + 60)
    for d, start in ((1, 0), (-1, T - 1)):
        own = (rec.bufs[d].self_.writer == d).any(axis=1)
        assert np.flatnonzero(own).tolist() == [start]  # traverse mode: U = {t_start}


def test_a_frame_the_forward_search_cannot_pass_is_crossed_with_backward_states():
    rec, tracker = _recovery(cross_at_stuck=False)  # Alg. 3 alone (tests/test_recovery_seam.py: the crossing)
    rec.run_epoch(time.monotonic() + 60)
    # Alg. 3 line 69: frames the backward search reached after more than n2 = 60 frames
    assert tracker.replaced[1] == set(range(NOISY_BWD + 1, T - 1 - RecoveryConfig().n2))
    assert NOISY_FWD in tracker.replaced[1]
    reports, res = _run(rec, 1)
    assert "forward: adaptive sampling from epoch 2" in reports[0].events
    # the result pass from frame 0 follows the backward states over the noisy frame to the end
    assert res.segments == (Segment(0, T - 1, True, END),)
    # in adaptive mode a long rollout updates every frame it passed (Alg. 2 line 23)
    sb = rec.bufs[1].self_
    written = np.flatnonzero(((sb.epoch == 2) & (sb.writer == 1)).any(axis=1))
    assert len(written) > RecoveryConfig().l_valid_2 and written.tolist() == list(range(written[0], T - 1))


def test_without_the_backward_direction_the_noisy_frame_stays_a_failure():
    rec, tracker = _recovery(RecoveryConfig.paper().replace(forward_only=True))
    _, res = _run(rec, 3)
    assert tracker.replaced[1] == set()  # its own rollout is too short for line 66 (L <= n1)
    assert res.segments == (Segment(0, NOISY_FWD - 1, True, "object"), Segment(NOISY_FWD, T - 1, False, FALLBACK))
    assert res.simulated.sum() == NOISY_FWD


def test_without_the_kinematic_update_the_targets_stay_the_input():
    rec, tracker = _recovery(RecoveryConfig.paper().replace(kinematic_update=False))
    _, res = _run(rec, 2)
    assert tracker.replaced == {1: set(), -1: set()}
    assert not res.simulated[NOISY_FWD]
    np.testing.assert_array_equal(rec.bufs[1].self_.state, np.repeat(kinematic_states(T)[1][:, None], 3, axis=1))


def test_the_cross_update_seeds_the_forward_slot_3_with_reversed_backward_states():
    rec, _ = _recovery()
    _run(rec, 2)
    slot3 = rec.bufs[1].self_
    written = np.flatnonzero(slot3.writer[:, 2] == -1)
    assert len(written) > 0
    # a backward state written into the forward buffer has its velocities reversed (the toy's column 1)
    assert (slot3.state[written, 2, 1] == 1.0).all()
    assert (slot3.state[written, 2, 0] == written).all()


def test_each_epoch_sets_the_contact_tables_and_the_result_pass_keeps_the_last():
    rec, tracker = _recovery()
    _run(rec, 1)  # run_epoch, then the result
    assert tracker.tables == [1, -1]


def test_no_time_left_gives_kinematic_fallback_everywhere():
    rec, tracker = _recovery()
    report = rec.run_epoch(time.monotonic() - 1.0)
    assert tracker.calls == [] and report.counts.get("forward/rollouts", 0) == 0
    res = rec.result(_kin(), TerminationConfig(), time.monotonic() - 1.0)
    assert res.segments == (Segment(0, T - 1, False, FALLBACK),) and not res.simulated.any()


def test_a_forward_search_that_tracks_the_whole_clip_ends_the_run():
    """With nothing noisy the forward search of epoch 1 reaches the last frame: the epoch ends
    there (no backward search, no Alg. 3 update), and the result is that search."""
    tracker = ToyTracker(T)
    rec = SearchRecovery(tracker, kinematic_states(T), RecoveryConfig.paper(), SearchRecoveryConfig(), seed=0,
                         passes=lambda run: True)
    report = rec.run_epoch(time.monotonic() + 60)
    assert report.whole and rec.whole and tracker.calls == [(0, 1)]
    assert report.events[-1].startswith("forward: the search from frame 0 reached the last frame")
    assert rec.state_arrays()["whole"]
    res = rec.result(_kin(), TerminationConfig(), time.monotonic() + 60)
    assert res.segments == (Segment(0, T - 1, True, END),)


def test_a_whole_forward_search_that_fails_against_the_input_or_the_switch_off_goes_on():
    for passes, schedule in ((lambda run: False, SearchRecoveryConfig()),
                             (lambda run: True, SearchRecoveryConfig(stop_when_whole=False))):
        tracker = ToyTracker(T)
        rec = SearchRecovery(tracker, kinematic_states(T), RecoveryConfig.paper(), schedule, seed=0, passes=passes)
        report = rec.run_epoch(time.monotonic() + 60)
        assert not report.whole and tracker.calls[:2] == [(0, 1), (T - 1, -1)]


def test_the_tracking_target_update_runs_on_what_the_searches_found_when_no_time_is_left():
    rec, tracker = _recovery()
    rec.run_epoch(time.monotonic() + 60)
    calls = len(tracker.calls)
    written = rec.track_updates(time.monotonic() - 1.0)  # a budget of 0 s, not a skip
    assert written[-1] != (0, 0) and len(tracker.calls) == calls + 2


def test_the_tracking_target_update_rolls_both_directions_out_before_it_writes():
    rec, tracker = _recovery()
    log: list[str] = []
    roll, write = tracker.rollout, tracker.set_tracking_target

    def logged_rollout(*args, **kwargs):
        log.append("rollout")
        return roll(*args, **kwargs)

    def logged_write(*args, **kwargs):
        log.append("write")
        return write(*args, **kwargs)

    tracker.rollout, tracker.set_tracking_target = logged_rollout, logged_write
    rec.run_epoch(time.monotonic() + 60)
    first_write = log.index("write")
    assert log[:first_write] == ["rollout"] * 4 and "rollout" not in log[first_write:]


def test_a_search_its_time_share_stopped_is_logged_with_where_it_was_stuck():
    rec, tracker = _recovery()
    run = tracker.rollout(0, kinematic_states(T)[1][0], 1, 10)
    assert rec._ending(run) == "stopped: time share or max_rollout_frames"
    note = "last window with no survivor after frame 6 (object 9)"
    stuck = dataclasses.replace(run, stuck=note)
    assert rec._ending(stuck) == f"stopped: time share or max_rollout_frames; {note}"


CUT = 20
"""Frames a time share lets the share-honouring toy search go."""


class ShareToy(ToyTracker):
    """Stops unterminated after :data:`CUT` frames when given a budget, as a time share would; with
    ``until_stuck`` it goes on (this toy is stuck only where it gives up, at a noisy frame)."""

    def rollout(self, frame, state, direction, max_steps, budget_s=None, until_stuck=False):
        if budget_s is not None and not until_stuck:
            max_steps = min(max_steps, CUT)
        return super().rollout(frame, state, direction, max_steps, budget_s, until_stuck)


def test_a_forward_search_its_share_stops_on_its_way_goes_on_until_it_is_stuck():
    """forward_first: the share stops the forward search at frame 20, not stuck, so it goes on
    with the epoch's time, reaches the last frame and the run is whole (no backward search);
    with equal shares it stays at 20 and the backward search gets the other half."""
    tracker = ShareToy(T)
    rec = SearchRecovery(tracker, kinematic_states(T), RecoveryConfig.paper(), SearchRecoveryConfig(), seed=0,
                         passes=lambda run: True)
    report = rec.run_epoch(time.monotonic() + 60)
    assert report.whole and tracker.calls == [(0, 1), (0, 1)]
    tracker = ShareToy(T)
    rec = SearchRecovery(tracker, kinematic_states(T), RecoveryConfig.paper(),
                         SearchRecoveryConfig(forward_first=False), seed=0, passes=lambda run: True)
    report = rec.run_epoch(time.monotonic() + 60)
    assert not report.whole and tracker.calls[:2] == [(0, 1), (T - 1, -1)]
    assert report.events[0] == f"forward: 0 -> {CUT} (stopped: time share or max_rollout_frames)"


BACKTRACKS = (22, 24, 26)
"""Frames where the backtracking toy's forward search comes to a backtrack."""


class BacktrackToy(ShareToy):
    """With ``until_stuck`` the forward search stops at its next backtrack: the first of
    :data:`BACKTRACKS` past where it got before from that frame (a continuation, as the search's)."""

    def rollout(self, frame, state, direction, max_steps, budget_s=None, until_stuck=False):
        if until_stuck and direction == 1:
            held = self.held.get((int(frame), 1))
            got = int(held.rollout.frames[-1]) if held is not None else int(frame)
            stops = [b for b in BACKTRACKS if b > got]
            if stops:
                max_steps = min(max_steps, stops[0] - int(frame))
        return super().rollout(frame, state, direction, max_steps, budget_s, until_stuck)


@pytest.mark.parametrize("patience, reached", [(1, 22), (3, 26), (4, T - 1)])
def test_the_forward_search_yields_at_its_patience_th_backtrack(patience, reached):
    """forward_patience: the continued forward search comes to a backtrack at 22, 24 and 26; with
    patience 1 it yields at 22 (the backward search goes next), with 3 at 26, with 4 it passes the
    last one and the run is whole."""
    tracker = BacktrackToy(T)
    rec = SearchRecovery(tracker, kinematic_states(T), RecoveryConfig.paper(),
                         SearchRecoveryConfig(forward_patience=patience), seed=0, passes=lambda run: True)
    report = rec.run_epoch(time.monotonic() + 60)
    assert report.events[0].startswith(f"forward: 0 -> {reached} (")
    assert tracker.calls[:1 + min(patience, 4)] == [(0, 1)] * (1 + min(patience, 4))
    assert report.whole == (reached == T - 1)
    if not report.whole:
        assert tracker.calls[1 + patience] == (T - 1, -1)


def test_a_forward_patience_below_one_is_refused():
    with pytest.raises(RephoError, match="forward_patience"):
        SearchRecoveryConfig(forward_patience=0)


def test_a_forward_search_that_gives_up_is_not_continued():
    tracker = ShareToy(T, noisy_forward=(CUT - 5,))
    rec = SearchRecovery(tracker, kinematic_states(T), RecoveryConfig.paper(), SearchRecoveryConfig(), seed=0)
    rec.run_epoch(time.monotonic() + 60)
    assert tracker.calls[:2] == [(0, 1), (T - 1, -1)]


SPOILED = 5


class SpoilingToy(ToyTracker):
    """A tracking-target write from the backward direction makes the forward target at
    :data:`SPOILED` untrackable: the seam between two different bodies' states."""

    def set_tracking_target(self, direction, frames, states, source_direction) -> None:
        super().set_tracking_target(direction, frames, states, source_direction)
        if direction == 1 and source_direction == -1:
            self.clean[1][SPOILED] = False


def test_a_forward_search_the_run_held_is_kept_when_the_result_pass_over_new_targets_gets_less_far():
    """The epoch's forward search reached frame 29; the update spoils frame 5 of the forward
    target, so the result pass stops at 4 (no restart allowed here): the result is the held
    search, 0-29, not 0-4. With the plain toy the pass is the result as before."""
    tracker = SpoilingToy(T, noisy_forward=(NOISY_FWD,), noisy_backward=(NOISY_BWD,))
    # the later piece from the backward states would be longer still: this test is about frame 0's
    rec = SearchRecovery(tracker, kinematic_states(T), RecoveryConfig.paper(),
                         SearchRecoveryConfig(restart_min_length=10 ** 6, longest_start_first=False), seed=0)
    _, res = _run(rec, 1)
    assert not tracker.clean[1][SPOILED]
    assert rec.result_source == "held forward search" and rec.pass_longest == SPOILED
    assert res.segments == (Segment(0, NOISY_FWD - 1, True, "object"), Segment(NOISY_FWD, T - 1, False, FALLBACK))
    assert res.simulated.sum() == NOISY_FWD
    assert tracker.calls[-1] == (0, 1)  # the result pass did run, and got less far
    plain, _ = _recovery(restart_min_length=10 ** 6, longest_start_first=False)
    _, res = _run(plain, 1)
    assert plain.result_source == "result pass" and res.segments[0] == Segment(0, T - 1, True, END)


class CarriedToy(ToyTracker):
    """A tracking-target write does not make a frame trackable here (two searches' paths far apart,
    as on the real clips), but a forward search that starts from a backward search's state (the
    toy marks those: column 2 = 1, set by ``time_reversed``) passes the noisy forward frames."""

    def set_tracking_target(self, direction, frames, states, source_direction) -> None:
        self.replaced[direction].update(int(f) for f in frames)

    def time_reversed(self, states):
        out = super().time_reversed(states)
        out[:, 2] = 1.0
        return out

    def rollout(self, frame, state, direction, max_steps, budget_s=None, until_stuck=False):
        if direction == 1 and state[2] == 1.0:
            noisy = self.clean[1].copy()
            self.clean[1][:] = True
            try:
                return super().rollout(frame, state, direction, max_steps, budget_s, until_stuck)
            finally:
                self.clean[1] = noisy
        return super().rollout(frame, state, direction, max_steps, budget_s, until_stuck)


def test_the_result_starts_a_later_piece_from_the_longest_buffer_state():
    """The forward search from frame 0 stops at 29; the backward one reached frame 11 from 99. The
    result searches forward from the backward state at 11 (L = 88, the largest) first: 11-99 one
    piece, frames 0-9 the pass's, 10 fallback between. Without it the pass restarts after its
    failure at 30 from the first frame with L >= L_valid,1 (31): its longest piece 31-99."""
    far = time.monotonic() + 3600
    rec = SearchRecovery(CarriedToy(T, (NOISY_FWD,), (NOISY_BWD,)), kinematic_states(T), RecoveryConfig.paper(),
                         SearchRecoveryConfig(), seed=0)
    rec.run_epoch(far)
    res = rec.result(_kin(), TerminationConfig(), far)
    first = NOISY_BWD + 1
    assert rec.later_start == first
    assert res.segments == (Segment(0, first - 2, True, CUT_SHORT), Segment(first - 1, first - 1, False, FALLBACK),
                            Segment(first, T - 1, True, END))
    np.testing.assert_array_equal(res.simulated, np.arange(T) != first - 1)
    off = SearchRecovery(CarriedToy(T, (NOISY_FWD,), (NOISY_BWD,)), kinematic_states(T), RecoveryConfig.paper(),
                         SearchRecoveryConfig(longest_start_first=False), seed=0)
    off.run_epoch(far)
    res = off.result(_kin(), TerminationConfig(), far)
    assert off.later_start is None
    assert res.segments == (Segment(0, NOISY_FWD - 1, True, "object"), Segment(NOISY_FWD, NOISY_FWD, False, FALLBACK),
                            Segment(NOISY_FWD + 1, T - 1, True, END))


def test_a_later_piece_shorter_than_the_pass_is_not_joined():
    """The backward search reaches frame 90 only (L = 9 < the 30 frames from frame 0): no later
    piece is searched, the pass is the result."""
    far = time.monotonic() + 3600
    tracker = CarriedToy(T, (NOISY_FWD,), (T - 11,))
    rec = SearchRecovery(tracker, kinematic_states(T), RecoveryConfig.paper(), SearchRecoveryConfig(), seed=0)
    rec.run_epoch(far)
    calls = len(tracker.calls)
    rec.result(_kin(), TerminationConfig(), far)
    assert rec.later_start is None and tracker.calls[calls] == (0, 1)


class StuckToy(ToyTracker):
    """A search stops, not given up, on the frame before its direction's hard frame the first
    ``times[d]`` times it gets there (a backtrack, or a time share ended while it was stuck there),
    and passes it after that."""

    def __init__(self, num_frames: int, hard: dict[int, int], times: dict[int, int]):
        super().__init__(num_frames)
        self.hard, self.times = hard, dict(times)

    def rollout(self, frame, state, direction, max_steps, budget_s=None, until_stuck=False):
        ahead = (self.hard[direction] - frame) * direction
        if self.times[direction] > 0 and 0 < ahead <= max_steps:
            self.times[direction] -= 1
            max_steps = ahead - 1
        return super().rollout(frame, state, direction, max_steps, budget_s, until_stuck)


def test_a_backward_search_stuck_short_of_the_forward_one_yields_the_epoch_to_it():
    """The forward search is stuck at 39 (twice: its share, then its first backtrack); the
    backward one is stuck at 91 after 8 frames, short of it: the forward search goes on with the
    epoch's time, passes 40 and the run is whole. Without the rule the backward search keeps its
    share and the forward search stays at 39."""
    kin = kinematic_states(T)
    rec = SearchRecovery(StuckToy(T, {1: 40, -1: 90}, {1: 2, -1: 1}), kin, RecoveryConfig.paper(),
                         SearchRecoveryConfig(), seed=0, passes=lambda run: True)
    report = rec.run_epoch(time.monotonic() + 60)
    assert report.events[:4] == ["forward: 0 -> 39 (stopped: time share or max_rollout_frames)",
                                 "backward: stuck at 91 after 8 frames, short of the forward search: the forward "
                                 "search goes on with the epoch's time",
                                 f"forward: 0 -> {T - 1} (ended)",
                                 "forward: the search from frame 0 reached the last frame, every S.6 rule held "
                                 "against the input: the result is whole, the run ends"]
    assert report.whole and rec.bufs[1].self_.length[0].max() == T - 1
    rec = SearchRecovery(StuckToy(T, {1: 40, -1: 90}, {1: 2, -1: 1}), kin, RecoveryConfig.paper(),
                         SearchRecoveryConfig(short_backward_yields=False), seed=0, passes=lambda run: True)
    report = rec.run_epoch(time.monotonic() + 60)
    assert not report.whole and report.events[1] == "backward: 99 -> 91 (stopped: time share or max_rollout_frames)"


def test_a_backward_search_past_the_forward_one_keeps_its_share_at_a_backtrack():
    """Stuck at 31 after 68 frames, past the forward search's 39: it goes on with its share."""
    rec = SearchRecovery(StuckToy(T, {1: 40, -1: 30}, {1: 2, -1: 1}), kinematic_states(T), RecoveryConfig.paper(),
                         SearchRecoveryConfig(), seed=0)
    report = rec.run_epoch(time.monotonic() + 60)
    assert report.events[1] == "backward: 99 -> 0 (ended)"
