"""Crossing where a direction is stuck (recovery/seam.py, SearchRecoveryConfig.cross_at_stuck)."""

from __future__ import annotations

import time

import numpy as np
from recovery_toy_tracker import ToyTracker, kinematic_states

from repho.recovery.config import RecoveryConfig, SearchRecoveryConfig
from repho.recovery.result import END, KinematicCheck, Segment
from repho.recovery.seam import frames_after, path_distance, seam_frame
from repho.recovery.search_recovery import SearchRecovery
from repho.task.config import TerminationConfig


def _paths(frames, offsets):
    """Joints (n, 2, 3) and object points (n, 1, 3) at x = the frame + an offset per frame."""
    frames = np.asarray(frames)
    x = frames + np.asarray(offsets, dtype=float)
    joints = np.zeros((len(frames), 2, 3))
    joints[:, :, 0] = x[:, None]
    points = np.zeros((len(frames), 1, 3))
    points[:, 0, 0] = frames
    return joints, points


def test_path_distance_adds_the_mean_joint_and_object_distances():
    ja, pa = np.zeros((1, 2, 3)), np.zeros((1, 3, 3))
    jb, pb = ja.copy(), pa.copy()
    jb[0, 0, 0], jb[0, 1, 1] = 0.3, 0.1  # joint distances 0.3 and 0.1: mean 0.2
    pb[0, :, 2] = 0.05
    np.testing.assert_allclose(path_distance(ja, pa, jb, pb), [0.25])


def test_the_seam_is_the_closest_common_frame():
    fa = np.arange(0, 11)  # forward 0 -> 10
    fb = np.arange(15, 5, -1)  # backward 15 -> 6: frames 6..10 in common
    ja, pa = _paths(fa, np.zeros(11))
    off = {15: 0, 14: 0, 13: 0, 12: 0, 11: 0, 10: 0.4, 9: 0.3, 8: 0.05, 7: 0.2, 6: 0.5}
    jb, pb = _paths(fb, [off[f] for f in fb])
    seam = seam_frame(fa, ja, pa, fb, jb, pb)
    assert (seam.frame, seam.overlap) == (8, 5)
    np.testing.assert_allclose(seam.distance, 0.05)


def test_a_tie_takes_the_frame_last_in_the_stuck_paths_travel_and_no_overlap_is_none():
    fa, fb = np.arange(0, 11), np.arange(15, 5, -1)
    ja, pa = _paths(fa, np.zeros(11))
    jb, pb = _paths(fb, np.zeros(10))
    assert seam_frame(fa, ja, pa, fb, jb, pb).frame == 10  # forward: the latest
    assert seam_frame(fb, jb, pb, fa, ja, pa).frame == 6  # backward: the earliest
    jc, pc = _paths(np.arange(20, 30), np.zeros(10))
    assert seam_frame(fa, ja, pa, np.arange(20, 30), jc, pc) is None


def test_frames_after_the_seam_in_each_direction():
    assert frames_after(7, 1, 10).tolist() == [8, 9]
    assert frames_after(2, -1, 10).tolist() == [0, 1]


T = 100
STUCK = 80
"""The forward search gives up at frame 80, the backward one goes from 99 to 11: Alg. 3 line 69
writes backward states only where the backward search travelled more than n2 = 60 frames (t < 39)."""


def _kin() -> KinematicCheck:
    return KinematicCheck(joints=np.tile([0.0, 0.0, 1.0], (T, 52, 1)), object_points=np.zeros((T, 4, 3)),
                          contact=np.zeros((T, 2), dtype=bool))


def _run(**schedule):
    tracker = ToyTracker(T, noisy_forward=(STUCK,), noisy_backward=(10,))
    rec = SearchRecovery(tracker, kinematic_states(T), RecoveryConfig.paper(), SearchRecoveryConfig(**schedule), seed=0)
    far = time.monotonic() + 3600
    report = rec.run_epoch(far)
    return rec, tracker, report, rec.result(_kin(), TerminationConfig(), far)


def test_without_crossing_the_stuck_frame_stays_a_failure():
    rec, tracker, _, res = _run(cross_at_stuck=False)
    assert STUCK not in tracker.replaced[1]
    assert res.segments[0] == Segment(0, STUCK - 1, True, "object")


def test_crossing_gives_the_stuck_search_the_opponents_states_after_the_seam():
    rec, tracker, report, res = _run(cross_at_stuck=True)
    # the toy's paths are equal everywhere: the seam is the last common frame the forward reached
    assert tracker.replaced[1] >= set(range(STUCK, T))
    tb = rec.bufs[1].track
    assert (tb.writer[STUCK:] == -1).all() and (tb.state[STUCK:, 0] == np.arange(STUCK, T)).all()
    assert (tb.state[STUCK:, 1] == -1).all()  # the backward search's states, as it simulated them
    assert any(e.startswith(f"crossing: forward targets after frame {STUCK - 1}") for e in report.events)
    assert report.counts["track/forward_crossing"] == T - STUCK
    assert res.segments == (Segment(0, T - 1, True, END),)


def test_a_crossing_already_written_is_not_written_again():
    tracker = ToyTracker(T, noisy_forward=(STUCK,), noisy_backward=(10,))
    rec = SearchRecovery(tracker, kinematic_states(T), RecoveryConfig.paper(),
                         SearchRecoveryConfig(cross_at_stuck=True), seed=0)
    rec.run_epoch(time.monotonic() + 60)
    assert rec.bufs[1].track.writer[STUCK] == -1  # the epoch crossed; its paths are still the held ones
    writes = []
    tracker.set_tracking_target = lambda *args: writes.append(args)
    assert rec.crossings() == {} and writes == []


def test_crossing_needs_both_directions():
    fwd_only = SearchRecovery(ToyTracker(T, noisy_forward=(STUCK,)), kinematic_states(T),
                              RecoveryConfig.paper().replace(forward_only=True), SearchRecoveryConfig(cross_at_stuck=True),
                              seed=0)
    report = fwd_only.run_epoch(time.monotonic() + 60)
    assert not any(e.startswith("crossing") for e in report.events)
