"""Configs of the data stage (frozen dataclasses, one docstring per field).

Other data engineers: add your own config classes here beside these.
"""

from __future__ import annotations

from dataclasses import dataclass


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
