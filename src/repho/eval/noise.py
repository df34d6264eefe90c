"""A noise model that turns a clean HOI sequence into a monocular-reconstruction-like one.

Each term and its magnitude per level is documented (with the reason it resembles VisTracker's
output) in ``docs/noise.md``. All randomness comes from one ``numpy`` generator seeded by ``seed``,
so ``add_noise(seq, level, seed)`` is reproducible.

Terms, applied in this order on a copy of the sequence:
 1. depth error along a virtual camera ray (smooth; shared by human and object, plus an extra
    object-only part),
 2. feet floating / sinking (smooth vertical offset of the human),
 3. per-frame pelvis translation jitter,
 4. per-joint rotation error: smooth (systematic) + per-frame jitter, fingers jitter separately,
 5. object pose jitter (per-frame translation + rotation),
 6. hand-object gaps and penetrations (smooth object offset relative to the human),
 7. occlusion jumps: short intervals where the object pose jumps to a wrong pose.
Contact labels and validity flags are kept from the clean sequence.
"""

from __future__ import annotations

import numpy as np
from scipy.signal import fftconvolve

from repho.data.rotations import axis_angle_to_matrix, matrix_to_axis_angle
from repho.data.sequence import HOISequence
from repho.errors import RephoError
from repho.eval.config import NoiseConfig

NUM_BODY_JOINTS = 22
"""SMPL-H joints 0..21 are the body; 22..51 the fingers."""

NOISE_LEVELS: dict[str, NoiseConfig] = {
    "low": NoiseConfig(
        smooth_time=1.0, camera_distance=3.0, camera_height=1.2,
        depth_std=0.03, object_depth_std=0.02, root_jitter_std=0.005,
        joint_jitter_deg=0.5, hand_jitter_deg=2.0, smooth_pose_deg=1.5,
        object_jitter_std=0.005, object_jitter_deg=1.0, contact_offset_std=0.01,
        jump_rate=0.05, jump_frames=(3, 8), jump_translation=0.05, jump_rotation_deg=10.0,
        foot_height_std=0.01,
    ),
    "medium": NoiseConfig(
        smooth_time=1.0, camera_distance=3.0, camera_height=1.2,
        depth_std=0.08, object_depth_std=0.04, root_jitter_std=0.01,
        joint_jitter_deg=1.0, hand_jitter_deg=4.0, smooth_pose_deg=3.0,
        object_jitter_std=0.01, object_jitter_deg=3.0, contact_offset_std=0.02,
        jump_rate=0.15, jump_frames=(5, 15), jump_translation=0.10, jump_rotation_deg=20.0,
        foot_height_std=0.03,
    ),
    "high": NoiseConfig(
        smooth_time=1.0, camera_distance=3.0, camera_height=1.2,
        depth_std=0.15, object_depth_std=0.08, root_jitter_std=0.02,
        joint_jitter_deg=2.0, hand_jitter_deg=8.0, smooth_pose_deg=5.0,
        object_jitter_std=0.02, object_jitter_deg=6.0, contact_offset_std=0.04,
        jump_rate=0.30, jump_frames=(8, 25), jump_translation=0.20, jump_rotation_deg=40.0,
        foot_height_std=0.05,
    ),
}
"""The named levels of ``--noise`` (docs/noise.md gives the reasons)."""


NO_NOISE = "none"
"""The level that leaves the clip clean (``repho benchmark --noise none``: methods on the clean clips)."""


def check_level(level: str) -> None:
    """An unknown level name raises RephoError listing the known ones."""
    if level != NO_NOISE and level not in NOISE_LEVELS:
        raise RephoError(f"--noise: unknown level {level!r}; choose one of {', '.join([NO_NOISE, *NOISE_LEVELS])}")


def level_config(level: str) -> NoiseConfig:
    """The config of a named noise level (not :data:`NO_NOISE`); an unknown name raises RephoError."""
    if level not in NOISE_LEVELS:
        raise RephoError(f"--noise: unknown level {level!r}; choose one of {', '.join(NOISE_LEVELS)}")
    return NOISE_LEVELS[level]


def add_noise(seq: HOISequence, level: str, seed: int) -> HOISequence:
    """A noisy copy of ``seq`` at a named level (``low``, ``medium``, ``high``), reproducible by seed;
    ``none`` gives the clean clip unchanged (only its ``source`` says so)."""
    if level == NO_NOISE:
        return seq.replace(source=f"{seq.source or '<sequence>'} (clean)")
    noisy = apply_noise(seq, level_config(level), np.random.default_rng(seed))
    return noisy.replace(source=f"{seq.source or '<sequence>'} (noise {level}, seed {seed})")


def smooth_noise(rng: np.random.Generator, shape: tuple[int, ...], sigma_frames: float) -> np.ndarray:
    """Gaussian-filtered white noise of ``shape`` (T, ...) with unit marginal std along axis 0.

    The kernel is normalised to unit L2 norm, so each sample is a unit-variance Gaussian whose
    correlation with a sample ``k`` frames away is ``exp(-k^2 / (4 sigma^2))``.
    """
    if sigma_frames < 0.5:
        return rng.standard_normal(shape)
    half = int(np.ceil(4 * sigma_frames))
    k = np.arange(-half, half + 1, dtype=np.float64)
    kernel = np.exp(-0.5 * (k / sigma_frames) ** 2)
    kernel /= np.sqrt(np.sum(kernel**2))
    white = rng.standard_normal((shape[0] + 2 * half,) + tuple(shape[1:]))
    kernel = kernel.reshape((-1,) + (1,) * (len(shape) - 1))
    return fftconvolve(white, kernel, mode="valid", axes=0)


def random_unit_vectors(rng: np.random.Generator, n: int) -> np.ndarray:
    """(n, 3) directions uniform on the sphere."""
    v = rng.standard_normal((n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def camera_position(seq: HOISequence, cfg: NoiseConfig, rng: np.random.Generator) -> np.ndarray:
    """(3,) a virtual camera at ``camera_distance`` from the mean pelvis, random azimuth."""
    azimuth = rng.uniform(0.0, 2 * np.pi)
    centre = seq.root_pos.mean(axis=0)
    return np.array([
        centre[0] + cfg.camera_distance * np.cos(azimuth),
        centre[1] + cfg.camera_distance * np.sin(azimuth),
        cfg.camera_height,
    ])


def rays(camera: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(T, 3) unit directions from the camera (3,) to ``points`` (T, 3)."""
    d = points - camera
    return d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-9)


def occlusion_intervals(rng: np.random.Generator, num_frames: int, fps: float, cfg: NoiseConfig) -> list[tuple[int, int]]:
    """Occlusion events as ``[start, stop)`` frame intervals: Poisson count, uniform starts."""
    count = rng.poisson(cfg.jump_rate * num_frames / fps)
    lo, hi = cfg.jump_frames
    out = []
    for _ in range(count):
        start = int(rng.integers(0, num_frames))
        length = int(rng.integers(lo, hi + 1))
        out.append((start, min(num_frames, start + length)))
    return sorted(out)


def apply_noise(seq: HOISequence, cfg: NoiseConfig, rng: np.random.Generator) -> HOISequence:
    """The noisy copy of ``seq`` under ``cfg`` (terms 1-7 of the module docstring)."""
    t = seq.num_frames
    sigma = cfg.smooth_time * seq.fps
    deg = np.pi / 180.0
    root = seq.root_pos.astype(np.float64).copy()
    obj_pos = seq.object_pos.astype(np.float64).copy()
    obj_rot = seq.object_rot.astype(np.float64).copy()

    camera = camera_position(seq, cfg, rng)
    shared_depth = cfg.depth_std * smooth_noise(rng, (t,), sigma)
    object_depth = shared_depth + cfg.object_depth_std * smooth_noise(rng, (t,), sigma)
    human_ray, object_ray = rays(camera, root), rays(camera, obj_pos)
    root += shared_depth[:, None] * human_ray
    obj_pos += object_depth[:, None] * object_ray

    root[:, 2] += cfg.foot_height_std * smooth_noise(rng, (t,), sigma)
    root += cfg.root_jitter_std * rng.standard_normal((t, 3))

    rot_noise = np.zeros(seq.joint_rot.shape)
    body = slice(0, NUM_BODY_JOINTS)
    rot_noise[:, body] += cfg.smooth_pose_deg * deg * smooth_noise(rng, (t, NUM_BODY_JOINTS, 3), sigma)
    rot_noise[:, body] += cfg.joint_jitter_deg * deg * rng.standard_normal((t, NUM_BODY_JOINTS, 3))
    fingers = seq.joint_rot.shape[1] - NUM_BODY_JOINTS
    rot_noise[:, NUM_BODY_JOINTS:] += cfg.hand_jitter_deg * deg * rng.standard_normal((t, fingers, 3))
    joint_rot = matrix_to_axis_angle(axis_angle_to_matrix(seq.joint_rot) @ axis_angle_to_matrix(rot_noise))

    obj_pos += cfg.object_jitter_std * rng.standard_normal((t, 3))
    obj_rot = axis_angle_to_matrix(cfg.object_jitter_deg * deg * rng.standard_normal((t, 3))) @ obj_rot
    obj_pos += cfg.contact_offset_std * smooth_noise(rng, (t, 3), sigma)

    for start, stop in occlusion_intervals(rng, t, seq.fps, cfg):
        offset = cfg.jump_translation * random_unit_vectors(rng, 1)[0]
        turn = axis_angle_to_matrix(cfg.jump_rotation_deg * deg * random_unit_vectors(rng, 1)[0])
        obj_pos[start:stop] += offset
        obj_rot[start:stop] = turn @ obj_rot[start:stop]

    return seq.replace(
        root_pos=root.astype(seq.root_pos.dtype),
        joint_rot=joint_rot.astype(seq.joint_rot.dtype),
        object_pos=obj_pos.astype(seq.object_pos.dtype),
        object_rot=obj_rot.astype(seq.object_rot.dtype),
    )
