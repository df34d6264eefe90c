"""Configs of the evaluation stage: the noise model levels and the metric thresholds.

Magnitudes and their reasons are documented in ``docs/noise.md`` and ``docs/metrics.md``.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class NoiseConfig:
    """Magnitudes of each term of the monocular-reconstruction noise model (``eval/noise.py``).

    "Smooth" terms are Gaussian-filtered white noise with unit marginal standard deviation scaled by
    the given magnitude; their correlation time is ``smooth_time``.
    """

    smooth_time: float
    """Standard deviation (s) of the Gaussian kernel that makes the slowly varying terms smooth."""
    camera_distance: float
    """Horizontal distance (m) of the virtual camera from the mean pelvis position."""
    camera_height: float
    """Height (m) of the virtual camera above the ground."""
    depth_std: float
    """Smooth error (m) along the camera ray shared by human and object (monocular scale/depth ambiguity)."""
    object_depth_std: float
    """Extra smooth error (m) of the object along its own camera ray (relative human-object depth)."""
    root_jitter_std: float
    """Per-frame white noise (m) on the pelvis position."""
    joint_jitter_deg: float
    """Per-frame white rotation noise (degrees, per axis) on each body joint's local rotation."""
    hand_jitter_deg: float
    """Per-frame white rotation noise (degrees, per axis) on each finger joint's local rotation."""
    smooth_pose_deg: float
    """Smooth rotation error (degrees, per axis) on each body joint (systematic pose error)."""
    object_jitter_std: float
    """Per-frame white noise (m) on the object position."""
    object_jitter_deg: float
    """Per-frame white rotation noise (degrees, per axis) on the object orientation."""
    contact_offset_std: float
    """Smooth object offset (m) relative to the human: hand-object gaps and penetrations."""
    jump_rate: float
    """Occlusion events per second; during one the object pose jumps to a wrong pose and back."""
    jump_frames: tuple[int, int]
    """Range (inclusive) of the number of frames an occlusion event lasts."""
    jump_translation: float
    """Translation (m) of the object during an occlusion event (direction uniform)."""
    jump_rotation_deg: float
    """Rotation (degrees, axis uniform) of the object during an occlusion event."""
    foot_height_std: float
    """Smooth vertical offset (m) of the human: feet floating above or sinking into the ground."""


@dataclass(frozen=True)
class MetricConfig:
    """Thresholds and sampling of the 3D and plausibility metrics (``docs/metrics.md``)."""

    surface_samples: int
    """Points sampled on each surface for Chamfer distances (VisTracker protocol: 10,000)."""
    align_window: int
    """Frames per similarity alignment window (VisTracker protocol: 300)."""
    align_samples: int
    """Corresponding points per part (human, object) and frame used to fit each window's similarity."""
    failure_object_points: int
    """Object surface points for S.6 rule (i) (the task's ``TaskConfig.num_object_points``)."""
    contact_distance: float
    """A hand is in contact when its surface comes within this distance (m) of the object (1 cm, FORMATS.md)."""
    ground_contact_height: float
    """A foot (ankle or toe body) is in ground contact when its lowest surface point is below this (m)."""
    support_distance: float
    """The object is supported when any human surface point is within this distance (m) of it."""
    float_height: float
    """The object floats when unsupported and its lowest point is higher than this (m) above ground."""
    near_object: float
    """Human samples farther than this (m) outside the object's bounding box skip the signed-distance
    search (they are counted as far outside; must exceed contact_distance and support_distance)."""
    seed: int
    """Seed of the surface sampling (metrics are deterministic)."""


METRICS = MetricConfig(
    surface_samples=10_000,
    align_window=300,
    align_samples=500,
    failure_object_points=512,
    contact_distance=0.01,
    ground_contact_height=0.02,
    support_distance=0.02,
    float_height=0.02,
    near_object=0.05,
    seed=0,
)
"""The metric settings used by ``repho evaluate`` and ``repho benchmark``."""
