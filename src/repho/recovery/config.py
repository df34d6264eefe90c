"""RecoveryConfig: the inputs of Algorithms 2 and 3 (S.3) and the recovery trainer's switches.

``paper()`` uses the values printed in S.3 exactly (gamma 0.99, L_valid,1 25, L_valid,2 40, m 10,
n1 30, n2 60, Traverse_RSI_Epochs 30) and the periods of Alg. 3 (cross update every 10 epochs,
tracking-target update every 100 epochs). ``cpu()`` scales the epoch-based periods to a CPU budget,
with the reason beside each change. Thresholds in frames are never scaled: they are properties of
the motion (frames at 30 fps), not of the compute budget.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from repho.errors import RephoError

CROSS_TARGETS = ("opponent", "as_printed")
"""Readings of Alg. 3 line 49 (see :attr:`RecoveryConfig.cross_update_target`)."""


@dataclass(frozen=True)
class RecoveryConfig:
    """Inputs of Alg. 2/3 and the recovery trainer. Lengths are in frames, periods in epochs
    (one epoch = one PPO iteration of each direction)."""

    gamma: float = 0.99
    """Discount factor of the stored return R (Alg. 2 line 27; S.3: 0.99)."""
    l_valid_1: int = 25
    """L_valid,1: a slot counts towards the switch to adaptive mode when L > this (Alg. 2 line 10)."""
    l_valid_2: int = 40
    """L_valid,2: in adaptive mode a rollout longer than this updates every frame it passed
    (Alg. 2 line 23); otherwise only its start frame."""
    m: int = 10
    """Length margin m of the self-buffer replacement (Alg. 2 line 30) and the inter-direction
    cross update (Alg. 3 line 48)."""
    n1: int = 30
    """Margin n1 for updating a direction's own tracking target (Alg. 3 line 65)."""
    n2: int = 60
    """Margin n2 for updating the opponent's tracking target (Alg. 3 line 68)."""
    traverse_rsi_epochs: int = 30
    """Traverse_RSI_Epochs: epochs of traverse RSI before adaptive mode may start (Alg. 2 line 10)."""
    min_valid_slots: int = 3
    """Adaptive mode needs more than this many slots with L > L_valid,1 (Alg. 2 line 10: "> 3")."""
    cross_period: int = 10
    """Epochs between inter-direction cross updates (Alg. 3 line 41: epoch mod 10)."""
    track_period: int = 100
    """Epochs between tracking-target updates (Alg. 3 line 54: epoch mod 100)."""
    adaptive_sampling: bool = True
    """Ablation switch: False keeps traverse RSI for the whole run (CLI --no-adaptive-sampling)."""
    kinematic_update: bool = True
    """Ablation switch: False stores the kinematic input K[t] instead of simulated states in every
    buffer write and skips the tracking-target update, so rollouts always start from and track the
    noisy input; lengths and returns are still stored, so adaptive sampling still works
    (CLI --no-kinematic-update)."""
    forward_only: bool = False
    """Ablation switch: train the forward direction only, no dual propagation (CLI --forward-only).
    With no opponent nothing can write slot 3, so the intra-direction update may use all 3 slots."""
    track_min_own_rollouts: bool = False
    """Which slots L_min of Alg. 3 line 64 (compared in lines 65 and 68) is taken over. False: all
    3 slots of the frame, as printed. True: the slots the direction's own rollouts wrote, 0 where
    none did. With a policy's 1024 rollouts per epoch both intra-direction slots of every frame a
    rollout reaches hold one by the first update (epoch 100), and the two readings agree; the
    cross-seeded slot 3 (the opponent's state, with the length the opponent travelled) is then
    never the smallest. With a handful of searches (the search recovery) one slot of a frame
    holds the search that passed it and the other still holds the input with L = 0, so the
    printed min is 0 at frames the direction tracks, and the opponent's tau_track would replace
    targets there by its own states: on the noisy plastic box 001 (draw 2) the backward states
    written at frames 26-64 of a forward search that had tracked 0-99 left the result pass at
    frame 23 (docs/recovery.md)."""
    cross_update_target: str = "opponent"
    """Reading of Alg. 3 line 49. ``opponent``: a state that direction d reached at frame t seeds
    the opponent's slot 3, B_self^dbar[t][3] <- {Kin_d, CP_d, L_d, R_dbar} (the compared L and the
    kept R come from that slot). ``as_printed``: the line as printed, B_self^d[t][3] <- ...
    (kept for the benchmark to compare)."""

    def __post_init__(self) -> None:
        positive = ("l_valid_1", "l_valid_2", "cross_period", "track_period")
        for name in positive:
            if getattr(self, name) <= 0:
                raise RephoError(f"RecoveryConfig: {name}: must be > 0, got {getattr(self, name)}")
        for name in ("m", "n1", "n2", "traverse_rsi_epochs", "min_valid_slots"):
            if getattr(self, name) < 0:
                raise RephoError(f"RecoveryConfig: {name}: must be >= 0, got {getattr(self, name)}")
        if not 0.0 < self.gamma <= 1.0:
            raise RephoError(f"RecoveryConfig: gamma: must be in (0, 1], got {self.gamma}")
        if self.cross_update_target not in CROSS_TARGETS:
            raise RephoError(
                f"RecoveryConfig: cross_update_target: must be one of {CROSS_TARGETS}, "
                f"got {self.cross_update_target!r}"
            )

    def replace(self, **changes) -> RecoveryConfig:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    @staticmethod
    def paper() -> RecoveryConfig:
        """S.3 and Alg. 2/3 exactly."""
        return RecoveryConfig()

    @staticmethod
    def cpu() -> RecoveryConfig:
        """Scaled to 2 CPU cores, where a run has a few hundred epochs instead of Table S.3's 2000
        (2000 epochs of 1024 envs take 16 GPU hours, S.5), so the epoch-based periods shrink.
        The epoch count itself is ``PPOConfig.max_epochs`` (``repho recover --epochs``)."""
        return RecoveryConfig(
            # 30 of 2000 epochs is 1.5 % of the run; 10 epochs of 128 envs still start several
            # thousand traverse-RSI rollouts per direction, each frame of a 300-frame clip many times.
            traverse_rsi_epochs=10,
            # Alg. 3 runs 200 cross updates in 2000 epochs; every 5 epochs keeps 40 in 200, enough
            # for states to cross between directions several times.
            cross_period=5,
            # Alg. 3 runs 20 tracking-target updates in 2000 epochs; every 20 epochs keeps 10 in 200.
            track_period=20,
        )


TRACKERS = ("ppo", "sampling")
"""Trackers ``repho recover`` can run the recovery on (``--tracker``)."""


@dataclass(frozen=True)
class SearchRecoveryConfig:
    """The recovery on a tracker that searches (``repho recover --tracker sampling``).

    Algorithms 2-3 run unchanged; what changes is what an epoch is. A policy's epoch is one PPO
    iteration of 1024 short rollouts; a search's rollout tracks until it gives up, minutes for a
    whole clip, so an epoch here is :attr:`rollouts_per_epoch` searches per direction and a run has
    a handful of epochs. The epoch-based values of :class:`RecoveryConfig` are replaced by the
    ones below (the reason beside each); its thresholds in frames (gamma, L_valid, m, n1, n2) and
    its ablation switches apply as they are.
    """

    tracker: str = "sampling"
    """Which tracker ``repho recover`` uses by default: ``sampling`` (this config) or ``ppo``
    (the paper's policies, :class:`RecoveryConfig` and ``rl``)."""
    max_epochs: int = 3
    """Epochs at most (the time budget usually ends the run first); 0 runs only the result pass
    over the input (the benchmark's ``baseline`` on this tracker, pipeline/baseline_search.py)."""
    rollouts_per_epoch: int = 1
    """Searches per direction per epoch. Epoch 1 starts the first at the direction's first frame
    (frame 0 forward, T-1 backward) from the input, the others by Alg. 2."""
    max_rollout_frames: int = 0
    """Frames a search may track at most (0: to the direction's last frame)."""
    traverse_rsi_epochs: int = 1
    """Traverse_RSI_Epochs for the search (S.3: 30 of 2000 epochs). One epoch of traverse RSI: its
    search from the first frame already passes every frame it can reach."""
    min_valid_slots: int = 0
    """Adaptive mode needs more than this many slots with L > L_valid,1 (S.3: 3, reached by 1024
    rollouts per epoch; with one search per epoch, one long search is enough evidence)."""
    cross_period: int = 1
    """Epochs between inter-direction cross updates (Alg. 3: every 10 of 2000; here every epoch,
    since there are only a few)."""
    track_period: int = 1
    """Epochs between tracking-target updates (Alg. 3: every 100 of 2000; here every epoch)."""
    restart_min_length: int | None = None
    """Restart rule of the result pass (S.6 fallback): after a failure the forward rollout goes on
    from the first later frame whose best forward buffer slot holds L >= this. None: L_valid,1
    (the recovery); 0: the very next frame, from whatever the buffer holds there, which for a run
    without epochs is the input (the baseline gets the same restart as the recovery, from what it
    has)."""
    stop_when_whole: bool = True
    """End the run as soon as a forward search from frame 0 reaches the last frame without an S.6
    failure against the input: its trajectory is the result (the result pass returns it from the
    cache), and further epochs could not add a frame to it. False: run the epochs the budget
    allows anyway (the Alg. 3 updates may then replace targets that search tracked, and the
    result pass searches those frames again)."""
    forward_first: bool = True
    """Within an epoch, a forward search its equal time share stops on its way (not stuck, not at
    the end) goes on with the rest of the epoch's time until its next backtrack, and the
    backward direction gets what is left. The backward states help where the forward search is
    stuck; where it is not, the time is better spent going on (on the ``medium`` noisy large box
    of noise seed 1 the forward search alone tracked all 128 frames in 7 minutes, while the equal
    shares left the recovery's forward search at frame 66 with the backward one at 61; with it the
    recovery is whole there, and over that noise draw's five clips level with its baseline, SR-F
    52.4 against 52.8, where with equal shares it had 44.2; docs/recovery.md "The forward search
    first"). False: equal shares."""
    forward_patience: int = 1
    """How many backtracks the forward search that ``forward_first`` continues may come to before
    it yields the epoch's time to the backward direction (each continuation goes on exactly where
    the last stopped). 1: at its first backtrack. Where the forward search passes a hard frame
    only after several backtracks, yielding at the first gives the backward direction the time the
    baseline uses to pass it (draw 2's `medium` noisy chair at 10 minutes: forward stopped at 141,
    the baseline's forward search whole). 3 was measured there and on draw 0's large box, one run
    each: the chair's result 0-149 against 0-147, the box's 0-66 against 0-17 + 19-127, so the
    default stays 1 (docs/recovery.md, "The forward search first")."""
    store_passed_frames: bool = True
    """Alg. 2 line 23 in traverse mode too: a search longer than L_valid,2 stores every frame it
    passed (U = every frame of tau), as adaptive mode does. Traverse RSI stores only t_start
    because over its 30 epochs a rollout starts at every frame in turn; the search's one traverse
    epoch starts one rollout per direction, whose passed frames are the only knowledge of them
    the buffers can get (without it, after epoch 1 the buffers hold an L at each direction's first
    frame only, the cross update has nothing to write and the tracking-target update compares
    with empty slots). False: the printed rule."""
    track_min_own_rollouts: bool = True
    """:attr:`RecoveryConfig.track_min_own_rollouts` for the search: L_min over the slots the
    direction's own searches wrote, since a handful of searches leaves most slots empty."""
    cross_at_stuck: bool = True
    """After each epoch's Alg. 3 updates: a direction whose farthest search from its first frame
    stopped on a frame the opponent's search passed takes the opponent's states as tracking
    targets after the frame where the two paths are closest (:mod:`repho.recovery.seam`). Alg. 3
    line 69 would write them only where the opponent travelled n2 = 60 frames more, which a clip
    of 126 frames with a search stuck at 99 never gives. Needs both directions and the
    kinematics update. Measured on the `medium` noisy plastic box 001 (7 minutes): draw 2, result
    0-111 against 0-99 without (seam at frame 79, paths 31.5 cm apart); draw 0, 0-81 either way
    (paths 70 cm apart at the seam) (docs/recovery.md, "Crossing where the forward search is stuck")."""
    short_backward_yields: bool = True
    """Within an epoch whose forward search stopped stuck on its way (not ended, not given up), a
    backward search that comes to a backtrack before its time share ends, having travelled fewer
    frames than the forward search and not reached the frame that search stopped at, stops there
    and the forward search goes on with the rest of the epoch's time. Such a backward piece helps
    the result neither as a longer piece (``longest_start_first``) nor to cross over
    (``cross_at_stuck``), while the forward search's backtracks often pass its hard frames (the
    baseline's forward search, alone for 7 minutes, went on from the recovery's stuck frame 69 to
    96 on the `medium` noisy plastic box 000 of noise draw 0, while the recovery's backward search
    went 142 -> 124 and was stuck; with this rule the recovery's result there is 0-96 too, against
    0-72 without; docs/recovery.md). False: the backward search keeps its share."""
    longest_start_first: bool = True
    """The result pass first searches forward from the forward buffer's state with the largest L
    when that L exceeds the frames the forward search from frame 0 holds (S.6 against the input),
    then, with the time left, from frame 0 as before; the result is the two joined (the earlier
    piece cut one frame before the later one starts, :func:`repho.recovery.result.with_later_piece`)
    when that makes its longest piece longer, the one SR-F counts (Table S.5 lists segments that
    start late). Such a state is one the backward search reached, written into the forward buffer
    by the cross update with L = the frames it travelled to get there: the inference restart of
    S.6 from the buffer's best state, taken where the forward search is stuck rather than only
    where it failed (a search that the budget stops never fails, so it never restarts). On the
    `medium` noisy wood chair (7 minutes) the result's counted segment became 171-267 and 186-267
    (noise draws 0 and 1, the later piece reaching the last frame) against 0-27 and 0-45 without
    (docs/recovery.md, "The result starts where the buffers promise most"). False: the result
    pass from frame 0 only."""
    epochs_after_result: bool = True
    """When the budget ended the epochs and the result pass leaves time (it reuses what the
    searches hold, so it often takes seconds where its reserve was minutes), more epochs run in a
    share of that time (:attr:`after_result_epoch_share`), then another result pass in the rest,
    until no epoch fits; the result is the pass whose longest simulated piece is longest (then the
    one simulating most frames, then the later), judged against the input as S.6 does, so no
    ground truth chooses it. Before it, the reserve for a pass over the whole clip at the measured
    search time per frame left every budgeted run at one epoch, so Alg. 2's adaptive sampling never
    ran, and on the demo 172 s of its 540 were spent on nothing (its one epoch ended at 360 s, its
    pass took 14 s; docs/recovery.md, "Epochs after the result pass"). False: one result pass
    after the epochs."""
    after_result_epoch_share: float = 0.5
    """Share of the time left after a result pass (less the next pass's margin,
    :data:`repho.pipeline.recover_search.RESULT_MARGIN` x that pass's duration) that the epochs
    after it get; the next pass gets the rest. A pass that took seconds because nothing new had
    been found can take minutes after epochs that found more: on the demo, a second epoch given
    all the time left took the backward search 253 -> 193 and left the pass none to search the
    later piece those states promised."""
    min_epoch_after_result_s: float = 60.0
    """Epochs after a result pass start only when their share is at least this many seconds: a
    search needs about 1-3 s per frame on one core, so less would not carry either direction's
    search past a few windows."""
    seconds_per_frame: float = 2.8
    """Default wall budget per frame of the clip when no budget is given (300 frames: 14 min):
    a forward and a backward search of about 1.2 s per frame each (the noisy largebox clip on the
    2-core machine) do not both fit, so the budget split decides (pipeline/recover_search.py)."""

    def __post_init__(self) -> None:
        if self.tracker not in TRACKERS:
            raise RephoError(f"SearchRecoveryConfig: tracker: must be one of {TRACKERS}, got {self.tracker!r}")
        if self.max_epochs < 0 or (self.restart_min_length is not None and self.restart_min_length < 0):
            raise RephoError("SearchRecoveryConfig: max_epochs and restart_min_length: must be >= 0")
        for name in ("rollouts_per_epoch", "traverse_rsi_epochs", "cross_period", "track_period", "forward_patience"):
            if getattr(self, name) < 1:
                raise RephoError(f"SearchRecoveryConfig: {name}: must be >= 1, got {getattr(self, name)}")
        if self.min_epoch_after_result_s < 0 or not 0 < self.after_result_epoch_share < 1:
            raise RephoError("SearchRecoveryConfig: min_epoch_after_result_s >= 0 and 0 < after_result_epoch_share < 1 "
                             f"required, got {self.min_epoch_after_result_s} and {self.after_result_epoch_share}")
        if self.max_rollout_frames < 0 or self.min_valid_slots < 0 or self.seconds_per_frame <= 0:
            raise RephoError("SearchRecoveryConfig: max_rollout_frames and min_valid_slots >= 0, "
                             "seconds_per_frame > 0 required")

    def recovery_config(self, base: RecoveryConfig) -> RecoveryConfig:
        """``base`` with its epoch-based values replaced by this config's."""
        return base.replace(traverse_rsi_epochs=self.traverse_rsi_epochs, min_valid_slots=self.min_valid_slots,
                            cross_period=self.cross_period, track_period=self.track_period,
                            track_min_own_rollouts=self.track_min_own_rollouts)

    @staticmethod
    def paper() -> SearchRecoveryConfig:
        """The paper's preset recovers with its PPO policies; these values apply to ``--tracker sampling``."""
        return SearchRecoveryConfig(tracker="ppo")

    @staticmethod
    def cpu() -> SearchRecoveryConfig:
        """The sampling tracker: the recovery that fits 2 CPU cores."""
        return SearchRecoveryConfig()
