"""Configs of the tracking task: rewards (S.2, Table S.2), terminations (S.6), observations, actions.

``TaskConfig.paper()`` follows the paper's tables exactly; ``TaskConfig.cpu()`` is the same method
with the changes a 2-core machine needs (each with its reason in the classmethod's docstring).
``repho.presets`` composes these into named run presets.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Literal

from repho.errors import RephoError

RewardCombination = Literal["product", "weighted_sum"]
ActionMode = Literal["absolute", "relative"]
FingerControl = Literal["policy", "reference"]
ErrorReduction = Literal["mean", "sum"]


@dataclass(frozen=True)
class RewardConfig:
    """Reward weights of Table S.2 and how the five terms r^h, r^o, r^c, r^d, r^e combine."""

    w_theta_h: float = 30.0
    """lambda_theta^h (Eq. 1): weight of the body rotation error E_theta^h."""
    w_p_h: float = 2.5
    """lambda_p^h (Eq. 1): weight of the body position error E_p^h."""
    w_theta_o: float = 5.0
    """lambda_theta^o (Eq. 4): weight of the object orientation error E_theta^o."""
    w_p_o: float = 0.1
    """lambda_p^o (Eq. 4): weight of the object position error E_p^o."""
    w_pdot_o: float = 0.1
    """lambda_pdot^o (Eq. 4): weight of the object linear velocity error E_pdot^o."""
    w_cp: float = 10.0
    """lambda^cp (Eq. 8): weight of the contact-point distance E^cp (Eq. 10)."""
    w_c: float = 5.0
    """lambda_c (Eq. 8): weight of the binary hand contact error E_c (Eq. 9)."""
    w_d: float = 5.0
    """lambda_d (Eq. 11): weight of the per-joint object distance error E_d."""
    w_e_h: float = 2e-5
    """lambda_h^e (Eq. 15): weight of the summed joint acceleration magnitudes E_h^e (Eq. 12)."""
    w_e_o: float = 2e-5
    """lambda_o^e (Eq. 15): weight of the object acceleration magnitude E_o^e (Eq. 13)."""
    w_e_c: float = 1e-9
    """lambda_c^e (Eq. 15): weight of the largest contact force on a human body E_c^e (Eq. 14)."""
    joint_reduction: ErrorReduction = "mean"
    """How the per-joint squared errors of Eq. 2, 3 and 11 are reduced over the 52 joints.
    ``mean`` (default) is InterMimic's convention, for which the Table S.2 weights were tuned;
    ``sum`` reads ||.||^2 literally (with weight 30 it drives r^h to ~0 at 0.1 rad per joint)."""
    combination: RewardCombination = "product"
    """``product``: r = r^h r^o r^c r^d r^e (default; InterMimic, which RePHO builds on, multiplies its
    terms, so a step scores high only when human, object and contact all track); ``weighted_sum``:
    r = sum_k sum_weights[k] r^k (DeepMimic style; tolerates one failing term)."""
    sum_weights: tuple[float, float, float, float, float] = (0.4, 0.3, 0.1, 0.1, 0.1)
    """Weights of (r^h, r^o, r^c, r^d, r^e) in ``weighted_sum`` mode (ours; the paper gives none):
    human and object tracking dominate, the shaping terms share the rest; they sum to 1."""

    def __post_init__(self) -> None:
        if self.combination not in ("product", "weighted_sum"):
            raise RephoError(f"task config: reward.combination: unknown {self.combination!r}, use product or weighted_sum")
        if self.joint_reduction not in ("mean", "sum"):
            raise RephoError(f"task config: reward.joint_reduction: unknown {self.joint_reduction!r}, use mean or sum")
        if len(self.sum_weights) != 5:
            raise RephoError("task config: reward.sum_weights: needs 5 weights (h, o, c, d, e)")


@dataclass(frozen=True)
class TerminationConfig:
    """Early termination during training = failure during evaluation (S.6, following InterMimic)."""

    object_points_threshold: float = 0.5
    """S.6 (i): metres; fail when object sample points are on average farther from the reference."""
    contact_loss_frames: int = 10
    """S.6 (ii): fail when a required hand contact is missing for MORE than this many consecutive
    frames (hand-object contact only, S.6 note)."""
    root_height_threshold: float = 0.15
    """S.6 (iii): metres; fail when the root (pelvis) is below this height."""
    joints_threshold: float = 0.5
    """S.6 (iv): metres; fail when the 52 joints are on average farther from the reference."""
    num_object_points: int = 128
    """S.6 (i) uses the first this many of the reference's object points (an area-uniform sample):
    the mean deviation of 128 points is within ~1 cm of the mean over all, against a 0.5 m
    threshold, at a quarter of the cost per step."""
    max_body_speed: float = 100.0
    """Guard (ours): m/s or rad/s; a body moving faster marks the physics as exploded (non-finite
    rule), counted and never passed to PPO. A human body never moves at 100 m/s."""
    max_episode_length: int = 300
    """Table S.3: steps after which an episode is truncated (bootstrapped, not a failure)."""
    enabled: bool = True
    """False switches the four S.6 rules off (end of sequence, non-finite and the time limit stay)."""

    def __post_init__(self) -> None:
        if self.contact_loss_frames < 0 or self.max_episode_length < 1:
            raise RephoError("task config: termination: contact_loss_frames >= 0 and max_episode_length >= 1 required")


@dataclass(frozen=True)
class ObservationConfig:
    """What the policy sees (features and dimensions in docs/observations.md)."""

    future_offsets: tuple[int, ...] = (1, 16)
    """Reference frames ahead of the current one (in the rollout direction) shown to the policy, as
    differences to the current state; clamped at the sequence end."""
    contact_force_scale: float = 1.0
    """Hand contact forces enter as log(1 + f / scale) (f in N): bounded growth for large forces."""

    def __post_init__(self) -> None:
        if not self.future_offsets or min(self.future_offsets) < 1:
            raise RephoError("task config: observation.future_offsets: needs offsets >= 1")
        if self.contact_force_scale <= 0:
            raise RephoError("task config: observation.contact_force_scale: must be > 0")


@dataclass(frozen=True)
class ActionConfig:
    """How a policy action (E, 153) becomes PD targets for the 153 hinges."""

    mode: ActionMode = "absolute"
    """``absolute``: target = scale * a (InterMimic: the action is the PD target itself);
    ``relative``: target = reference hinge angles of the next frame + scale * a (a residual)."""
    scale: float = math.pi
    """Radians per unit action. Default pi: InterMimic maps the action range [-1, 1] onto the joint
    range (PD offset + scale from the limits), which is +-180 deg for the body hinges, so the PPO
    bounds loss (|mean| <= 1.1) still lets a squat's knee reach ~2 rad."""
    clip: float = 5.0
    """Actions are clipped to [-clip, clip] before scaling (the PPO bounds loss keeps them inside)."""
    fingers: FingerControl = "policy"
    """``policy``: the action sets all 153 hinge targets (the paper; InterMimic). ``reference``: the
    90 hinges of the 30 finger joints (SMPL-H joints 22-51) follow the reference (PD target = the
    next reference angles, in both modes) and the action is the 63 body hinges only, so PPO's
    exploration noise and its KL step go to the joints that keep the body up."""

    def __post_init__(self) -> None:
        if self.mode not in ("absolute", "relative"):
            raise RephoError(f"task config: action.mode: unknown {self.mode!r}, use absolute or relative")
        if self.fingers not in ("policy", "reference"):
            raise RephoError(f"task config: action.fingers: unknown {self.fingers!r}, use policy or reference")
        if self.scale <= 0 or self.clip <= 0:
            raise RephoError("task config: action: scale and clip must be > 0")


@dataclass(frozen=True)
class DistanceFieldConfig:
    """Resolution and extent of the precomputed object distance field."""

    voxel: float = 0.02
    """Grid spacing, metres (coarsened automatically to stay under ``max_voxels``)."""
    margin: float = 0.6
    """Metres the grid extends beyond the object's bounding box on every side."""
    max_voxels: int = 2_000_000
    """Upper bound on grid nodes (memory: 4 bytes each)."""
    samples: int = 50_000
    """Surface samples the grid distances are measured to."""
    seed: int = 0
    """Seed of the surface sampling."""


@dataclass(frozen=True)
class TaskConfig:
    """The tracking task: one sequence, one direction per env, physics stepping at the control rate."""

    reward: RewardConfig = dataclasses.field(default_factory=RewardConfig)
    """Reward weights and combination (S.2, Table S.2)."""
    termination: TerminationConfig = dataclasses.field(default_factory=TerminationConfig)
    """Early termination / failure rules (S.6)."""
    observation: ObservationConfig = dataclasses.field(default_factory=ObservationConfig)
    """Observation features."""
    action: ActionConfig = dataclasses.field(default_factory=ActionConfig)
    """Action to PD target mapping."""
    contact_force_threshold: float = 0.1
    """Newtons; a hand is in contact when its force sensor reads more (InterMimic uses 0.1). Used by
    Eq. 9 and by the S.6 (ii) rule."""
    num_object_points: int = 512
    """Object surface points sampled once per reference (seeded) for the S.6 (i) rule, the per-joint
    distances of Eq. 11 and the contact points of Eq. 10. A box mesh has only 8 vertices, so raw
    vertices would make "distance to the object" a distance to its corners."""
    object_points_seed: int = 0
    """Seed of that sampling (the same points for every run of a sequence)."""
    contact_point_distance: float = 0.02
    """Metres; a hand joint closer than this to an object point forms a contact point pair (Eq. 10)
    when contact points are taken from a simulated state."""
    distance_field: DistanceFieldConfig = dataclasses.field(default_factory=DistanceFieldConfig)
    """The precomputed object distance field giving the per-joint distances d of Eq. 11."""
    state_velocity_window: int = 1
    """Frames (odd) of the local quadratic fit whose rates are the velocities of the reference's
    kinematic states (:func:`repho.sim.state.reference_qvel`): the start states of RSI, of the
    recovery's buffers and of the sampling tracker; 1: central differences of neighbouring frames
    (one-sided at the clip's ends). 1 by default: measured once each (docs/tracking.md, "Start
    velocities from a fit"), 9 took the ``medium`` noisy sub2_woodchair_000 of the benchmark's first
    draw from frame 19 (5 minutes, 15 backtracks: central differences start its root at 1.04 m/s
    sideways) to frame 72 in 89 s, but the noisy sub8_plasticbox_001 of that draw from 82 to 43
    frames and the clean sub8_largebox_000 (seed 0) from its end to frame 100, where the fit's end
    frames extrapolate the clip's first frames (its root starts at -1.02 m/s vertically for the
    one-sided -0.48). With the halved carried plan (``control.warm_decay`` 0.5), 5 kept the noisy
    large box's first 24 frames within 10 cm in 6 of 6 seeds (1: 3 of 6) but gave the benchmark's
    draw 0 baseline SR-F 55.3 against 61.2 (docs/tracking.md, "A 5-frame fit with the halved
    carried plan, tried")."""
    torch_threads: int = 1
    """Torch intra-op threads while the env steps or resets (restored afterwards; 0 = leave torch's
    setting alone). 1 because the env's tensors are small (E x 52 x 3) and on 2 cores extra torch
    threads fight the physics worker threads: measured at 256 envs on a busy 2-core machine, env /
    raw-physics throughput 0.71 with 1 thread, 0.21 with 2."""

    def __post_init__(self) -> None:
        if self.state_velocity_window < 1:
            raise RephoError(f"task config: state_velocity_window: {self.state_velocity_window} must be >= 1 "
                             "(1: central differences)")

    @classmethod
    def paper(cls) -> TaskConfig:
        """Tables S.2 / S.3 and S.6 exactly; absolute PD targets as InterMimic."""
        return cls()

    @classmethod
    def cpu(cls) -> TaskConfig:
        """Same rewards and rules; actions as residuals to the reference (``relative``, scale 0.25 rad):
        on 2 cores a policy sees ~100x fewer samples than on the paper's GPU, and a residual policy
        starts from the reference pose instead of having to learn it."""
        return cls(action=ActionConfig(mode="relative", scale=0.25))
