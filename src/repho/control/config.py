"""Configuration of the sampling tracker (docs/tracking.md says what each choice does and why).

``TrackerConfig.cpu()`` is the default of ``repho track`` on a 2-core machine; ``paper()`` is the
same search with more samples (the paper has no sampling tracker: it is our CPU engine under its
Algorithms 1-3, so "paper" here only means "sized for a bigger machine").
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from repho.errors import RephoError


@dataclass(frozen=True)
class OffsetSigmas:
    """Standard deviation (radians) of the PD-target offsets per joint group
    (:func:`repho.assets.humanoid.joint_group`); 0 keeps that group on the reference."""

    legs: float = 0.2
    """Hips, knees, ankles: what keeps the body up and the feet planted."""
    toes: float = 0.1
    """Toes."""
    spine: float = 0.15
    """Torso, spine, chest."""
    neck: float = 0.05
    """Neck and head (little effect on balance; small offsets)."""
    arms: float = 0.1
    """Collars, shoulders, elbows: carry the object."""
    wrists: float = 0.1
    """Wrists: place the hands on the object."""
    fingers: float = 0.0
    """The 30 finger joints follow the reference (their offsets cost samples and buy little)."""

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            if getattr(self, f.name) < 0:
                raise RephoError(f"control config: sigmas.{f.name}: must be >= 0")


DISTANCE_TERMS = ("pose", "root_position", "hands", "feet", "com", "object_position", "contact_point",
                  "hand_object_distance")
"""State terms of the cost that are squared distances (m^2): the ones :attr:`CostConfig.robust_terms`
may name."""


@dataclass(frozen=True)
class CostConfig:
    """Weights of the per-step tracking cost (:func:`repho.control.cost.step_cost`). Each term is a
    squared error; a weight of 1 / s^2 makes an error of s cost 1."""

    pose: float = 100.0
    """Body joints (SMPL-H 0-21) relative to the root, in the root's own frame, mean squared
    distance (m^2): the pose without the root's drift (10 cm -> 1)."""
    body_rotation: float = 2.0
    """Eq. 2 (E_theta^h): mean squared geodesic angle of the 52 world body orientations."""
    root_position: float = 50.0
    """Root (pelvis) world position, squared distance (m^2)."""
    root_rotation: float = 5.0
    """Root world orientation, squared geodesic angle (rad^2)."""
    root_velocity: float = 1.0
    """Root linear velocity, squared difference ((m/s)^2)."""
    hands: float = 50.0
    """Wrists, world positions, mean squared distance (m^2)."""
    feet: float = 50.0
    """Ankles and toes, world positions, mean squared distance (m^2): no sliding, no floating."""
    com: float = 50.0
    """Horizontal centre of mass (body-mass weighted) against the reference's, squared (m^2):
    the balance term."""
    object_position: float = 50.0
    """Eq. 6 (E_p^o): object position, squared distance (m^2)."""
    object_rotation: float = 5.0
    """Eq. 5 (E_theta^o): object orientation, squared geodesic angle (rad^2)."""
    contact: float = 1.0
    """Eq. 9 (E_c): per hand whose reference label is 1 and whose sensor reads no object contact."""
    contact_point: float = 50.0
    """Eq. 10 (E^cp): hand joints against the object points they touched in earlier physical
    rollouts (the recovery's contact table), mean squared distance (m^2); zero where the table has
    no pair (``repho track``, and a recovery's first epoch). 50 = the hands term's weight (same
    units), not tuned: the one A/B (noisy table, 7 minutes, 0 against 50) ended after its first
    epoch, before any table existed, so both runs were identical (docs/recovery.md)."""
    hand_object_distance: float = 100.0
    """Eq. 11 (E_d) over the 32 hand joints: (d - d_hat)^2 of the distances to the object
    surface, mean (m^2): keeps the hands on the object where the reference holds it."""
    acceleration: float = 1e-5
    """Eq. 12 (E_h^e): summed absolute hinge accelerations (rad/s^2): smoothness."""
    balance: float = 0.0
    """Balance (:func:`repho.control.balance.balance_excess`): per m^2 of the extrapolated centre
    of mass's distance outside the support of the feet that are down, beyond the reference's own
    distance (or ``balance_margin``). 0 turns it off. Off by default, measured on one noisy clip
    and one clean one (docs/tracking.md, "Balance: the extrapolated centre of mass over the feet"):
    400 took the ``medium`` noisy chair of the benchmark's first draw 25 frames against 19 in 5
    minutes, and with start velocities from a fit (``task.state_velocity_window`` 9) to 9.5 cm
    MPJPE against 14.7 on frames 0-72 in one seed and 11.6 against 10.3 in another; on the clean
    large box with that fit, seed 0, it tracked all 128 frames (11.3 cm) where the fit alone
    stopped at 100; with the defaults' start velocities it stopped the clean large box at frame 73
    (seed 0; 128 without) and left seed 1 at 15.3 cm (11.1 without)."""
    balance_margin: float = 0.05
    """Metres the XCoM may lie outside the support before the balance term costs, where the
    reference itself is within it (the support is the hull of the ankle and toe joints, the soles
    reach a few cm beyond it)."""
    support_ankle_height: float = 0.10
    """Metres: a foot whose ankle joint is lower than this is down (standing, the OMOMO and
    default humanoids' ankles are 4.5-5 cm high)."""
    support_toe_height: float = 0.05
    """Metres: a foot whose toe joint is lower than this is down (standing: 0-1 cm)."""
    joints_margin: float = 0.0
    """S.6 (iv)'s margin: per m^2 of the joints' mean world distance from the reference beyond
    ``margin_onset`` x the rule's threshold (:func:`repho.control.cost.rule_margin`), so a
    candidate drifting towards the rule costs more before the rule drops it; 0 turns it off. Off by
    default: with both margins at 1000 the five noisy benchmark inputs reached 455 frames against
    465 (better on one clip, worse on four; seed 0, 7 minutes; docs/tracking.md "Margins to the S.6
    rules in the cost, tried")."""
    object_margin: float = 0.0
    """S.6 (i)'s margin: the same for the object points' mean distance; 0 turns it off."""
    margin_onset: float = 0.6
    """Where the margins start, as a fraction of the S.6 thresholds (0.6 x 0.5 m = 0.3 m)."""
    offset: float = 0.1
    """Mean squared PD-target offset (rad^2): prefer the reference's own targets when equal."""
    robust_terms: tuple[str, ...] = ()
    """Squared-distance terms (names in :data:`DISTANCE_TERMS`) scored robustly: a term's value e
    (m^2) becomes the pseudo-Huber 2 s^2 (sqrt(1 + e / s^2) - 1) with s = :attr:`robust_scale`
    (:func:`repho.control.cost.pseudo_huber`), equal to e near 0 and growing with the distance
    instead of its square beyond s, so that a reference frame the simulation cannot reach (a noisy
    object below the floor or off the hands) pulls the search less. Empty (the default): every
    term squared. Tried on the benchmark's noisy inputs (docs/tracking.md, "A robust cost on the
    hands and the object, tried"): whole boxes where the default stopped, a chair lost where it
    did not; not the default."""
    robust_scale: float = 0.1
    """Metres: the distance s beyond which a term of :attr:`robust_terms` grows linearly."""
    lookahead_weight: float = 1.0
    """Factor on the cost of the look-ahead steps beyond the window."""
    lookahead_failure: float = 100.0
    """Added once when an S.6 rule fires in the look-ahead (a failure inside the window drops the
    candidate)."""

    def __post_init__(self) -> None:
        negative = [f.name for f in dataclasses.fields(self)
                    if isinstance(getattr(self, f.name), (int, float)) and getattr(self, f.name) < 0]
        if negative:
            raise RephoError(f"control config: cost.{negative[0]}: must be >= 0")
        if min(self.support_ankle_height, self.support_toe_height) <= 0:
            raise RephoError("control config: cost.support_ankle_height and support_toe_height must be > 0")
        unknown = [name for name in self.robust_terms if name not in DISTANCE_TERMS]
        if unknown:
            raise RephoError(f"control config: cost.robust_terms: {unknown[0]!r} is not a squared-distance term; "
                             f"known: {list(DISTANCE_TERMS)}")
        if self.robust_terms and self.robust_scale <= 0:
            raise RephoError(f"control config: cost.robust_scale: must be > 0 metres, got {self.robust_scale}")
        if self.margin_onset >= 1:
            raise RephoError(f"control config: cost.margin_onset: {self.margin_onset} must be < 1 (a fraction of "
                             "the S.6 threshold)")


@dataclass(frozen=True)
class TrackerConfig:
    """The search: elites, windows, samples, refinement, retries (docs/tracking.md)."""

    samples: int = 256
    """Candidates simulated per refinement round (one batch on all cores)."""
    elites: int = 16
    """K: simulator states kept at the end of each window; the next window's candidates start from
    them round-robin."""
    window: int = 3
    """Control steps committed per window."""
    lookahead: int = 6
    """Control steps simulated beyond the window, scored but not committed, so that a candidate is
    not chosen for a state it cannot recover from."""
    rounds: int = 3
    """Refinement rounds per window (cross-entropy style): round 1 samples around each elite's
    previous offsets (times :attr:`warm_decay`), later rounds around the best candidates so far."""
    refine_scale: float = 0.5
    """Offset standard deviation of each later round, relative to the one before."""
    warm_decay: float = 0.5
    """Factor on the plan each elite carries into the next window, the mean of its round-1 samples
    (:func:`repho.control.search.warm_starts`): 1 carries the chosen offsets whole, below 1 pulls
    them back towards the reference's own PD targets every window, 0 samples around the reference
    each window. Where the cost cannot tell candidates apart (a twist about a bone, spine joints
    twisting against each other), the chosen offsets are a random draw, so with 1 they walk away
    window after window (the sum of about 40 draws over a 128-frame clip) and the joints follow
    them; with ``d`` < 1 they stay within about sigma / sqrt(1 - d^2) of the reference. 0.5 by
    default (docs/tracking.md, "The carried plan pulled back to the reference"): on the clean
    sub8_largebox_000, seeds 0-3, MPJPE 5.1-7.0 cm against 8.7-15.0 with 1 (0.8: 6.1-9.9; 0: 6.9,
    seed 0), every run whole; on the ``medium`` noisy benchmark's first draw (five
    clips, the baseline's forward search, 5 minutes) SR-F 61.2 against 55.2 and both plastic
    boxes whole, but the noisy large box stopped at frame 41 where 1 tracked it whole."""
    knots: int = 2
    """Offset knots over window + look-ahead; offsets are linear between them (smooth in time)."""
    sigmas: OffsetSigmas = dataclasses.field(default_factory=OffsetSigmas)
    """Offset standard deviation per joint group (radians)."""
    retries: int = 2
    """When no candidate survives a window: retries with wider offsets and more samples."""
    retry_sigma_scale: float = 1.75
    """Offset standard deviation of each retry relative to the one before."""
    retry_sample_scale: int = 2
    """Batches of ``samples`` per retry round relative to the one before (2: double)."""
    anchored_elites: int = 0
    """Of the K elites kept at each window boundary, how many are chosen by an anchored cost, the
    cost with the root-position weight raised to ``anchored_root_position``: the best survivors by
    it among those the cost itself did not keep (the other K - this are the best by the cost, as
    with 0). Two lineages live side by side, one that follows the whole target and one that holds
    the root to it, and a window fails only when both die. 0 turns it off. Off by default: with 8 of
    16 the five noisy benchmark inputs reached 395 frames against 502 with 0 (worse on four of them;
    seed 0, 7 minutes, paired runs; docs/tracking.md "Elites that hold the root, tried")."""
    anchored_root_position: float = 200.0
    """Root-position weight (per m^2) of the anchored cost (:attr:`anchored_elites`); the default
    cost's is ``cost.root_position``. 200 (four times the default) took the noisy table and
    plastic box 000 to their end where 50 stopped them, and stopped the noisy large box where 50
    did not (docs/tracking.md "A heavier root cost, tried")."""
    start_velocity_windows: tuple[int, ...] = (0, 5, 9, 15)
    """Other velocities of a start state that is the reference's own (a search from the input's
    first frame; a recovery buffer's kinematic state): the same positions with the velocities of a
    local quadratic fit over each of these frame counts (0: at rest) start beside it as elites of
    the first boundary, and the cost of the first windows chooses (:mod:`repho.control.start_velocity`);
    (): the start state alone. On by default: on the benchmark's draws 0 and 2 (``medium`` noise, 5
    minutes) the baseline's SR-F rose from 61.2 to 72.6 and from 49.9 to 67.6 and the recovery's
    from 66.8 to 73.3 (draw 0), the noisy chair reaching frames 147-168 instead of 18-48; SR-B fell
    by one clip on each draw (plastic box 000 stops at frames 93-96); on the clean clips the runs
    stayed within their seeds' spread (docs/tracking.md, "Start velocities chosen by the search")."""
    max_backtracks: int = 20
    """Windows the search may step back over the whole clip (the n-th failure at a frame steps n
    windows back, then searches them again wider)."""
    cost: CostConfig = dataclasses.field(default_factory=CostConfig)
    """Weights of the tracking cost."""
    load_compensation: bool = True
    """Add the feed-forward offsets that carry the held object's load
    (:mod:`repho.control.load`) to every candidate's PD targets. On by default: on the ``medium``
    noisy largebox clip (noise seed 0) the forward search tracked all 128 frames in 108 s with it
    and stopped at frame 55 of 128 after 6 minutes without (seed 0, one run each, 2026-12-18); on
    the built-in example it tracked 64 frames with it against 79 without (one run each; the lift
    fails either way). docs/tracking.md."""
    lift_height: float = 0.05
    """Metres above its lowest reference height from which the object counts as carried by the
    hands alone (load compensation applies there)."""
    grip_force: float = 0.0
    """Newtons per palm pressing the object between the palms along the grip line, as PD-target
    offsets added to every candidate's targets where the reference has both hands in contact and
    the object between the palms (:mod:`repho.control.grip`); 0 turns it off. Off by default: 150 N
    held the example's carried box in the hold test (13 cm drop in 30 frames against 87) but made
    the tracked sub8_largebox_000 worse (MPJPE 22 17.1 cm against 10.7, object 12.9 cm against 5.2;
    seed 0, one run each, 2026-12-18) and did not carry the example's lift (docs/tracking.md, "The
    grip feed-forward, measured")."""

    hand_sigma: float = 0.02
    """Metres: standard deviation of a hand's world displacement sampled where the reference has
    that hand in contact (x, y, z each; turned into arm hinge offsets by :mod:`repho.control.hand_space`),
    on top of the joint-space offsets; 0 turns it off. On by default: with it, clean OMOMO clips
    reached their last frame in 10 of 13 runs (largebox 2/2, plasticbox_000 2/2, plasticbox_001 3/3,
    largetable 2/3, woodchair 1/3), without it in 3 of 10 (plasticbox_001 0/2, largetable 0/3,
    plasticbox_000 1/2, woodchair 2/3); the built-in example's lift fails either way (112-118
    frames with it, 115-154 without); 2026-12-22, docs/tracking.md "The hands' task space"."""
    squeeze_sigma: float = 0.0
    """Metres: standard deviation of the squeeze sampled where both hands hold the object between
    the palms (both palms moved towards each other along the grip line by the same amount,
    :mod:`repho.control.hand_space`); 0 turns it off. Off by default: on the largetable it changed
    nothing (its grip line does not pass through the table: the run equalled the one without it to
    the last control step), and on the example its one paired run tracked 115 frames against 124
    without it (docs/tracking.md)."""

    reach_surface: bool = False
    """Add the feed-forward offsets that move each palm the reference says holds the object onto
    the object's surface (:mod:`repho.control.reach`: signed distance ``reach_gap``) to every
    candidate's PD targets. Off: on six ``medium`` noisy runs (one tracker seed each, 7 minutes;
    docs/tracking.md, "Reaching the object's surface", 2026-12-22) it took the table and plastic
    box to their end in 3 of 4 runs (0 of 4 without) but the large box to 40 and 49 of 128 frames
    (109 and 128 without)."""
    reach_gap: float = -0.025
    """Metres: the palm geom's signed distance to the object that ``reach_surface`` aims for
    (negative: inside). -2.5 cm: the clean OMOMO clips' own palms lie 2.4-3.3 cm inside the
    object on their contact frames (sub8_largebox_000, sub2_largetable_000; 2026-12-22)."""
    reach_max_shift: float = 0.10
    """Metres: the longest palm displacement ``reach_surface`` asks for."""
    reach_closed_loop: bool = False
    """With ``reach_surface``: compute the reach offsets at every window from each elite's own
    simulated state (its palms against the object where its physics put it, :class:`repho.control.
    reach.EliteReach`) instead of once from the reference's object. docs/tracking.md, "Reaching the
    object's surface". Off: on the same six runs it reached 701 frames in all (622 without any
    reach, 628 open loop) and the end in 2 (1 without, 3 open loop), the plastic box less far than
    the open loop."""
    reach_smoothing_frames: float = 2.0
    """Standard deviation (frames) of the Gaussian over ``reach_surface``'s palm displacements
    (grasp onsets become ramps; the input's per-frame object jitter does not reach the arms); 0 none."""

    def __post_init__(self) -> None:
        if min(self.samples, self.elites, self.window, self.rounds, self.knots) < 1:
            raise RephoError("control config: samples, elites, window, rounds and knots must be >= 1")
        if self.elites > self.samples:
            raise RephoError(f"control config: elites: {self.elites} > samples {self.samples}")
        if self.lookahead < 0 or self.retries < 0 or self.max_backtracks < 0:
            raise RephoError("control config: lookahead, retries and max_backtracks must be >= 0")
        if not 0 <= self.anchored_elites < self.elites:
            raise RephoError(f"control config: anchored_elites: {self.anchored_elites} must be >= 0 and below "
                             f"elites ({self.elites}): at least one elite follows the cost itself")
        if self.anchored_root_position < 0:
            raise RephoError(f"control config: anchored_root_position: {self.anchored_root_position} < 0")
        if self.grip_force < 0:
            raise RephoError(f"control config: grip_force: {self.grip_force} < 0")
        if self.reach_closed_loop and not self.reach_surface:
            raise RephoError("control config: reach_closed_loop needs reach_surface")
        if self.reach_max_shift < 0 or self.reach_smoothing_frames < 0:
            raise RephoError("control config: reach_max_shift and reach_smoothing_frames must be >= 0")
        if self.hand_sigma < 0 or self.squeeze_sigma < 0:
            raise RephoError("control config: hand_sigma and squeeze_sigma must be >= 0")
        if any(w < 0 for w in self.start_velocity_windows) or len(self.start_velocity_windows) >= self.samples:
            raise RephoError(f"control config: start_velocity_windows: {self.start_velocity_windows}: frame counts "
                             f">= 0 (0: at rest), fewer than samples ({self.samples}): each start draws candidates")
        if not 0 <= self.warm_decay <= 1:
            raise RephoError(f"control config: warm_decay: {self.warm_decay} must be in [0, 1]")
        if not 0 < self.refine_scale <= 1 or self.retry_sigma_scale < 1 or self.retry_sample_scale < 1:
            raise RephoError("control config: refine_scale in (0, 1], retry scales >= 1")

    @property
    def horizon(self) -> int:
        """Control steps simulated per candidate: window + look-ahead."""
        return self.window + self.lookahead

    def replace(self, **changes) -> TrackerConfig:
        """A copy with fields changed (validated)."""
        return dataclasses.replace(self, **changes)

    @classmethod
    def cpu(cls) -> TrackerConfig:
        """256 candidates, 16 elites, 3 rounds: a 128-frame clip in minutes on 2 cores."""
        return cls()

    @classmethod
    def paper(cls) -> TrackerConfig:
        """The same search with 4x the candidates, for a many-core machine."""
        return cls(samples=1024)
