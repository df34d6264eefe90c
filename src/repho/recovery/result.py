"""The recovered motion: forward inference with failure detection against the input (S.6).

The forward tracker (:class:`repho.recovery.tracker.Tracker`: the forward policy, deterministic,
on an env whose early termination is off; or the sampling tracker) follows B_track^F from frame 0
(from the best stored state there); the S.6 rules
are then checked against the **kinematic input** (never a ground truth, S.6 last sentence) with
:func:`repho.task.terminations.first_failure`. When a rule fires, the frames before it form a
successful segment; the rollout continues from the best buffer state after the failure (the
first later frame whose best forward slot holds L >= L_valid,1; its slot with the largest L), and
the frames in between keep the kinematic input (fallback, S.6 "Why different values..."). So the
result covers the whole sequence as simulated segments plus kinematic fallback.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from repho.data.sequence import HOISequence
from repho.recovery.buffers import FORWARD, DirectionBuffers
from repho.recovery.inference import InferenceRollout
from repho.recovery.tracker import Tracker
from repho.task.config import TerminationConfig
from repho.task.terminations import earliest_failure, first_failure

END = "end_of_sequence"
"""``ended_by`` of a segment that reached the last frame."""
PHYSICS = "physics"
"""``ended_by`` when the simulation went non-finite."""
FALLBACK = "kinematic_fallback"
"""``ended_by`` of a fallback range (it ends where simulation restarts)."""
BUDGET = "budget"
"""``ended_by`` of a segment the time budget ended."""
CUT = "cut_for_later_piece"
"""``ended_by`` of a simulated segment cut short because a longer piece starts just after it
(:func:`with_later_piece`)."""


@dataclass(frozen=True)
class Segment:
    """A frame range of the result, like a row of Table S.5."""

    start: int
    """First frame."""
    end: int
    """Last frame (inclusive)."""
    simulated: bool
    """True: produced by the simulation; False: the kinematic input (fallback)."""
    ended_by: str
    """What ended it: an S.6 rule (``object``, ``contact``, ``root_height``, ``joints``, several
    joined by ``+``), :data:`PHYSICS`, :data:`END`, :data:`BUDGET` (the time budget ended it),
    ``time_limit`` (a rollout cut short without a failure), :data:`CUT`, or :data:`FALLBACK`."""


@dataclass(frozen=True, eq=False)
class KinematicCheck:
    """The kinematic input as the S.6 rules see it (the reference of the failure detection)."""

    joints: np.ndarray
    """(T, 52, 3) input joint positions."""
    object_points: np.ndarray
    """(T, P, 3) the env's object points placed by the input object pose."""
    contact: np.ndarray
    """(T, 2) bool input hand contact labels."""


@dataclass(frozen=True, eq=False)
class RecoveryResult:
    """The whole sequence: simulated segments and kinematic fallback."""

    states: np.ndarray
    """(T, D) simulator state per frame (K[t] on fallback frames)."""
    simulated: np.ndarray
    """(T,) bool frames produced by the simulation."""
    hand_contact: np.ndarray
    """(T, 2) bool simulated hand contact (False on fallback frames)."""
    segments: tuple[Segment, ...]
    """Consecutive ranges covering frames 0..T-1."""

    @property
    def fraction_simulated(self) -> float:
        """Share of frames produced by the simulation (the SR-F of S.6 on this run)."""
        return float(self.simulated.mean())

    def to_json(self) -> dict:
        """segments.json content."""
        return {
            "frames": int(len(self.simulated)),
            "simulated_frames": int(self.simulated.sum()),
            "fraction_simulated": self.fraction_simulated,
            "failure_reference": "kinematic input",
            "segments": [
                {"start": s.start, "end": s.end, "simulated": s.simulated, "ended_by": s.ended_by} for s in self.segments
            ],
        }


def failure_position(run: InferenceRollout, kin: KinematicCheck, cfg: TerminationConfig) -> tuple[int | None, str]:
    """First rollout position failing S.6 against the input, and the rule(s); (None, "") if none."""
    f = run.rollout.frames
    fails = first_failure(run.joints, kin.joints[f], run.object_points, kin.object_points[f], run.hand_contact,
                          kin.contact[f], run.joints[:, 0, 2], cfg)
    k = earliest_failure(fails)
    if run.nonfinite and (k is None or k >= len(f) - 1):
        return len(f) - 1, PHYSICS
    if k is None:
        return None, ""
    return k, "+".join(rule for rule, at in fails.items() if at == k)


def restart_point(bufs: DirectionBuffers, after: int, min_length: int) -> tuple[int, int] | None:
    """(frame, slot) of the first frame > ``after`` whose best slot has L >= ``min_length``."""
    best_l = bufs.self_.length.max(axis=1)
    later = np.flatnonzero((np.arange(len(best_l)) > after) & (best_l >= min_length))
    if len(later) == 0:
        return None
    t = int(later[0])
    return t, int(np.argmax(bufs.self_.length[t]))


def longest_start(bufs: DirectionBuffers, than: int) -> tuple[int, int] | None:
    """(frame, slot) of the forward buffer's largest L after frame 0 (the earliest on a tie), when
    that L exceeds ``than`` frames; else None. A forward slot whose L exceeds what the forward
    search from frame 0 holds is, in practice, a state of the backward search written by the cross
    update (Alg. 3 line 49): its L is the frames the backward search travelled to reach it, the
    frames a forward search from it goes over. The last frame never counts (nothing to track)."""
    length = np.array(bufs.self_.length, copy=True)
    length[0] = 0
    length[-1] = 0
    t, s = np.unravel_index(int(np.argmax(length)), length.shape)
    return (int(t), int(s)) if length[t, s] > than else None


def with_later_piece(res: RecoveryResult, run: InferenceRollout, kin_states: np.ndarray, kin: KinematicCheck,
                     cfg: TerminationConfig) -> RecoveryResult:
    """``res`` with the forward rollout ``run`` (from a frame t > 0) written over frames t on: its
    frames before its first S.6 failure against the input simulated, fallback after them; frame
    t - 1 is made fallback, so the two pieces stay separate segments (the state jumps between
    them), and a simulated segment of ``res`` reaching past t - 2 is cut there (:data:`CUT`)."""
    f = run.rollout.frames
    if len(f) == 0 or f[0] < 1 or run.rollout.direction != FORWARD:
        raise ValueError("with_later_piece: a forward rollout starting after frame 0 is needed")
    t_all, start = len(kin_states), int(f[0])
    states, simulated, contact = res.states.copy(), res.simulated.copy(), res.hand_contact.copy()
    states[start - 1:] = kin_states[start - 1:]
    simulated[start - 1:] = False
    contact[start - 1:] = False
    segments = []
    for s in res.segments:
        if s.start <= start - 2:
            cut = s.simulated and s.end > start - 2
            segments.append(Segment(s.start, min(s.end, start - 2), s.simulated, CUT if cut else s.ended_by))
    segments.append(Segment(start - 1, start - 1, False, FALLBACK))
    pos, rule = failure_position(run, kin, cfg)
    good = len(f) if pos is None else pos
    if good > 0:
        _write_piece(states, simulated, contact, run, good)
        ended = END if f[good - 1] == t_all - 1 else (rule or "+".join(run.causes) or BUDGET)
        segments.append(Segment(start, int(f[good - 1]), True, ended))
    after = start + good
    if after <= t_all - 1:
        segments.append(Segment(after, t_all - 1, False, FALLBACK))
    return RecoveryResult(states, simulated, contact, tuple(_merge(segments)))


def recover_result(
    tracker: Tracker, bufs: DirectionBuffers, kin_states: np.ndarray, kin: KinematicCheck,
    cfg: TerminationConfig, min_restart_length: int, deadline: float | None = None,
) -> RecoveryResult:
    """Forward inference over the whole sequence with failure detection and restarts (module doc).

    ``tracker``: its forward direction tracks B_track^F (a policy on an env with S.6 early
    termination off and no time limit below T). ``bufs``: the forward buffers; ``kin_states (T, D)``:
    K as forward states. ``deadline`` (``time.monotonic()`` seconds): rollouts get the time left
    before it as their budget; once it has passed, the remaining frames are kinematic fallback.
    """
    t_all = len(kin_states)
    states, simulated, contact = _fallback_everywhere(kin_states)
    segments: list[Segment] = []
    frame, slot = 0, int(np.argmax(bufs.self_.length[0]))
    start_state = bufs.self_.state[0, slot]
    while True:
        left = None if deadline is None else deadline - time.monotonic()
        if left is not None and left <= 0:
            first = frame + 1 if simulated[frame] else frame  # a piece that stopped here holds frame
            if first <= t_all - 1:
                segments.append(Segment(first, t_all - 1, False, FALLBACK))
            break
        run = tracker.rollout(frame, start_state, FORWARD, t_all, left)
        pos, rule = failure_position(run, kin, cfg)
        f = run.rollout.frames
        if pos is None and f[-1] != t_all - 1 and (run.terminated or len(f) == 1):
            # the tracker stopped by its own rules (against its target, not the input) or made no
            # progress: its frames stand, the next frame fails
            pos, rule = len(f), "+".join(run.causes) or "tracker"
        good = len(f) if pos is None else pos
        if good > 0:
            _write_piece(states, simulated, contact, run, good)
            stop = BUDGET if deadline is not None and time.monotonic() >= deadline else "time_limit"
            ended = END if pos is None and f[good - 1] == t_all - 1 else (rule or stop)
            segments.append(Segment(int(f[0]), int(f[good - 1]), True, ended))
        if pos is None and f[-1] == t_all - 1:
            break
        if pos is None:  # stopped early without a failure: go on from where it stopped
            frame, start_state = int(f[-1]), run.rollout.states[-1]
            continue
        failed_at = int(f[pos]) if pos < len(f) else int(f[-1]) + 1
        if failed_at > t_all - 1:
            break
        nxt = restart_point(bufs, failed_at, min_restart_length)
        if nxt is None:
            segments.append(Segment(failed_at, t_all - 1, False, FALLBACK))
            break
        if nxt[0] > failed_at:
            segments.append(Segment(failed_at, nxt[0] - 1, False, FALLBACK))
        frame, start_state = nxt[0], bufs.self_.state[nxt[0], nxt[1]]
    return RecoveryResult(states, simulated, contact, tuple(_merge(segments)))


def path_result(run: InferenceRollout, kin_states: np.ndarray, kin: KinematicCheck,
                cfg: TerminationConfig) -> RecoveryResult:
    """A forward rollout from frame 0 as the whole result: its frames before its first S.6
    failure against the input simulated, every frame after kinematic fallback (no restart)."""
    t_all = len(kin_states)
    states, simulated, contact = _fallback_everywhere(kin_states)
    f = run.rollout.frames
    if len(f) == 0 or f[0] != 0:
        raise ValueError("path_result: the rollout must start at frame 0")
    pos, rule = failure_position(run, kin, cfg)
    good = len(f) if pos is None else pos
    segments = []
    if good > 0:
        _write_piece(states, simulated, contact, run, good)
        ended = END if f[good - 1] == t_all - 1 else (rule or "+".join(run.causes) or BUDGET)
        segments.append(Segment(0, int(f[good - 1]), True, ended))
    if good < t_all:
        segments.append(Segment(good, t_all - 1, False, FALLBACK))
    return RecoveryResult(states, simulated, contact, tuple(segments))


def longest_simulated(res: RecoveryResult) -> int:
    """Frames of the longest simulated segment of ``res`` (the one SR-F counts, Table S.5)."""
    return max((s.end - s.start + 1 for s in res.segments if s.simulated), default=0)


def _fallback_everywhere(kin_states: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A result's (states, simulated, contact) before any piece: the input K, nothing simulated."""
    t_all = len(kin_states)
    return (np.array(kin_states, dtype=np.float64, copy=True), np.zeros(t_all, dtype=bool),
            np.zeros((t_all, 2), dtype=bool))


def _write_piece(states: np.ndarray, simulated: np.ndarray, contact: np.ndarray, run: InferenceRollout,
                 good: int) -> None:
    """The first ``good`` frames of ``run`` into a result's arrays, as simulated."""
    f = run.rollout.frames[:good]
    states[f] = run.rollout.states[:good]
    simulated[f] = True
    contact[f] = run.hand_contact[:good]


def _merge(segments: list[Segment]) -> list[Segment]:
    """Fallback ranges that touch are joined."""
    out: list[Segment] = []
    for s in segments:
        if out and not s.simulated and not out[-1].simulated and out[-1].end + 1 >= s.start:
            out[-1] = Segment(out[-1].start, max(out[-1].end, s.end), False, FALLBACK)
        else:
            out.append(s)
    return out


def merge_fallback(simulated_seq: HOISequence, kinematic: HOISequence, simulated: np.ndarray) -> HOISequence:
    """The output sequence: ``simulated_seq``'s pose on simulated frames, the input's elsewhere."""
    mask = np.asarray(simulated, dtype=bool)
    changes = {}
    for key in ("root_pos", "joint_rot", "object_pos", "object_rot"):
        arr = np.array(getattr(simulated_seq, key), copy=True)
        arr[~mask] = getattr(kinematic, key)[~mask]
        changes[key] = arr
    return simulated_seq.replace(**changes)
