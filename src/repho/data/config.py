"""Configs of the data stage (frozen dataclasses, one docstring per field).

Other data engineers: add your own config classes here beside these.
"""

from __future__ import annotations

from dataclasses import dataclass

from repho.errors import RephoError


@dataclass(frozen=True)
class GroundConfig:
    """How :mod:`repho.data.ground` finds the ground plane of a camera-frame input."""

    inlier_threshold: float = 0.03
    """Metres: a support point within this distance of a candidate plane counts as on it (foot
    joints jitter by 1-2 cm in monocular reconstructions)."""
    below_penalty: float = 4.0
    """Score cost of one support point lying more than ``inlier_threshold`` below a candidate
    plane (the ground supports everything, so points under it are evidence against it)."""
    max_tilt_deg: float = 50.0
    """Largest angle between a candidate plane normal and the prior up direction (Kinects in
    BEHAVE / InterCap look down at 10-40 degrees)."""
    min_head_clearance: float = 0.05
    """Metres: a candidate plane must have the head joint, in the median frame, at least this far
    above it (it rejects e.g. a steep plane through moving feet; a person lying on a mat still has
    the head joint ~0.09 m, a head radius, up)."""
    iterations: int = 400
    """RANSAC draws of three support points."""
    min_spread: float = 0.5
    """Metres: if the inlier support points span less than this (4 standard deviations) in their
    second principal direction, the plane tilt is unobservable and the body's own up direction
    (mean feet-to-body-centre, :func:`repho.data.ground.body_up`) is used instead."""
    seed: int = 0
    """Random seed of the RANSAC draws (the fit is deterministic)."""


@dataclass(frozen=True)
class RealWorldConfig:
    """Conversion of SMPL-H based reconstructions (VisTracker, BEHAVE, InterCap, InterTrack)."""

    contact_threshold: float = 0.01
    """Metres: a hand is in contact when its nearest hand vertex is closer than this to the object
    mesh (S.2, "minimum distance ... smaller than 1cm")."""
    default_gender: str = "male"
    """Body model gender used when the input names none (VisTracker's own evaluation uses the
    male SMPL-H model for every sequence)."""
    beta_spread_warn: float = 1e-3
    """Largest per-frame deviation of ``betas`` from their mean before a warning that one fixed
    shape is used."""
    scale_spread_warn: float = 0.01
    """Relative spread (max-min)/median of per-frame object or human scales above which a warning
    is given (S.4: one fixed scale is used)."""
    ground: GroundConfig = GroundConfig()
    """Ground plane estimation."""


@dataclass(frozen=True)
class InputConfig:
    """How an input is prepared for simulation once it is at the control rate
    (:func:`repho.pipeline.inputs.for_simulation`): a temporal low-pass (:mod:`repho.data.low_pass`),
    then levelling on the standing feet (:mod:`repho.data.level`). The run folder's ``input.npz`` is
    the prepared sequence, and everything downstream (tracking targets, the S.6 rules, errors
    "against the input", kinematic fallback) uses it. Both presets leave the input as it is (the
    paper prepares nothing; ``cpu()`` says why it does not either)."""

    low_pass_frames: float = 0.0
    """Gaussian sigma, in frames, of the low-pass of the human (root position and every joint's
    rotation, as quaternions); 0: off."""
    object_low_pass_frames: float = 0.0
    """Gaussian sigma, in frames, of the low-pass of the object pose; 0: off."""
    level_fraction: float = 0.0
    """Fraction of the standing feet's tilt taken out of the whole body (0: off, 1: the standing
    soles made level). The estimate also carries every leg joint's error, so 1 overcorrects."""
    level_smoothing_frames: float = 5.0
    """Gaussian sigma, in frames, over which the tilt estimate, its pivot and the hold weight of
    the object are smoothed."""
    max_level_deg: float = 10.0
    """Largest correction, degrees, of the body (and of a foot by ``flatten_feet``) in any frame."""
    stance_band: tuple[float, float] = (0.03, 0.08)
    """Metres above the lower ankle: a foot counts as standing fully up to the first, not at all
    from the second (linear between)."""
    max_stance_height: float = 0.2
    """Metres: frames whose lower ankle is higher than this have no foot standing (no correction)."""
    flatten_feet: bool = False
    """After levelling, turn each standing foot level at its ankle alone (by its stance weight)."""

    def __post_init__(self) -> None:
        for name in ("low_pass_frames", "object_low_pass_frames", "level_smoothing_frames", "max_level_deg"):
            if not getattr(self, name) >= 0:
                raise RephoError(f"input config: {name}: must be >= 0, got {getattr(self, name)}")
        if not 0.0 <= self.level_fraction <= 1.0:
            raise RephoError(f"input config: level_fraction: must be in [0, 1], got {self.level_fraction}")
        lo, hi = self.stance_band
        if not 0.0 <= lo < hi:
            raise RephoError(f"input config: stance_band: needs 0 <= first < second, got {self.stance_band}")

    @classmethod
    def paper(cls) -> InputConfig:
        """The input as it is (the paper prepares nothing before tracking)."""
        return cls()

    @classmethod
    def cpu(cls) -> InputConfig:
        """The input as it is, too: the preparation let the search walk the noisy example 6-33
        frames further, did not make a real clip's noisy version reach its end more often with
        ``repho track`` and halved what ``repho recover`` simulated of it, and its levelling moves
        a real clip away from its clean version (docs/tracking.md, "Preparing a noisy input"); so
        it is opt-in (``--set input.low_pass_frames=2 --set input.level_fraction=0.5``)."""
        return cls()
