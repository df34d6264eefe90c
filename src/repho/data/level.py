"""Levelling a reconstruction on its feet: the body's tilt estimated where a foot stands on the ground.

A monocular reconstruction gets the whole body's orientation wrong by a few degrees, smoothly over
seconds (the ``medium`` noise model: 3 degrees per axis on the root, correlated over a second). A
physical body tilted like that stands on the edge of its soles with its centre of mass off the
support, and docs/tracking.md measured that error alone making the simulated body fall on the
example's walk-in. The ground says which way is up: a foot standing on it has its sole level.

So, per frame: the feet standing (:func:`stance_weights`: near the ground and not far above the
lower foot), the rotation that makes each standing sole level (:func:`tilt_to_vertical` of the
sole normal, the ankle frame's z axis: the skeleton's rest pose stands upright with every joint
frame aligned with the world, :mod:`repho.data.kinematics`), averaged over the standing
feet, smoothed over time, scaled by a fraction and bounded; the whole body is turned by it about
the standing feet, the object along with it while a hand holds it (the contact labels, smoothed).

The estimate is not the truth: a standing sole's normal also carries the error of every leg joint
between pelvis and foot, which is why only a fraction of it is taken out (docs/tracking.md gives
what each fraction did to the noisy example's walk-in and to its distance from the clean clip).
Optionally each standing foot is then turned level at the ankle alone (:func:`flatten_feet`).
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter1d
from scipy.spatial.transform import Rotation

from repho.data.config import InputConfig
from repho.data.kinematics import forward_kinematics
from repho.data.position_fit import align_vectors_batch
from repho.data.rotations import axis_angle_to_matrix, matrix_to_axis_angle
from repho.data.sequence import HOISequence
from repho.data.skeleton import PARENTS

ANKLES = (7, 8)
"""SMPL-H left / right ankle: the joint whose frame carries the foot (its z axis is the sole normal)."""
TOES = (10, 11)
"""SMPL-H left / right toe joint."""


def foot_heights(positions: np.ndarray) -> np.ndarray:
    """(T, 2) height of each foot (left, right) from (T, 52, 3) world joint positions: its ankle
    joint's (the heel rises before the toes leave the ground, so a foot pushing off already counts
    as lifting)."""
    return positions[:, list(ANKLES), 2]


def stance_weights(heights: np.ndarray, band: tuple[float, float], max_height: float) -> np.ndarray:
    """(T, 2) weight in [0, 1] of each foot standing on the ground, from (T, 2) :func:`foot_heights`:
    1 up to ``band[0]`` above the lower foot, falling linearly to 0 at ``band[1]``; both 0 where
    the lower foot is higher than ``max_height`` (a jump, the feet off the floor)."""
    lo, hi = band
    above = heights - heights.min(axis=1, keepdims=True)
    w = np.clip((hi - above) / (hi - lo), 0.0, 1.0)
    return w * (heights.min(axis=1, keepdims=True) <= max_height)


def tilt_to_vertical(normals: np.ndarray) -> np.ndarray:
    """(..., 3) axis-angle of the smallest rotation that turns each ``normal`` onto +z (zero for
    +z itself; -z gives a half turn), from :func:`repho.data.position_fit.align_vectors_batch`."""
    n = np.asarray(normals, dtype=np.float64)
    flat = n.reshape(-1, 3)
    up = np.tile(np.array([0.0, 0.0, 1.0]), (flat.shape[0], 1))
    return Rotation.from_matrix(align_vectors_batch(flat, up)).as_rotvec().reshape(n.shape)


def bounded(rotvec: np.ndarray, max_angle: float) -> np.ndarray:
    """(..., 3) rotation vectors with their angle clipped to ``max_angle`` radians."""
    size = np.linalg.norm(rotvec, axis=-1, keepdims=True)
    return rotvec * np.minimum(1.0, max_angle / np.maximum(size, 1e-12))


def ground_tilt(seq: HOISequence, cfg: InputConfig) -> tuple[np.ndarray, np.ndarray]:
    """The correction of ``seq``'s tilt: (T, 3) axis-angle rotation (already scaled by
    ``cfg.level_fraction``, smoothed and bounded) and (T, 3) pivot (the standing feet)."""
    positions, rotations = forward_kinematics(seq.root_pos, seq.joint_rot, seq.skeleton_offsets)
    weights = stance_weights(foot_heights(positions), cfg.stance_band, cfg.max_stance_height)
    sole_normals = np.stack([rotations[:, a, :, 2] for a in ANKLES], axis=1)
    feet = np.stack([(positions[:, a] + positions[:, t]) / 2 for a, t in zip(ANKLES, TOES)], axis=1)
    total = weights.sum(axis=1, keepdims=True)
    share = weights / np.maximum(total, 1e-12)
    tilt = np.einsum("tk,tki->ti", share, tilt_to_vertical(sole_normals))
    pivot = np.einsum("tk,tki->ti", share, feet)
    pivot = np.where(total > 0, pivot, positions[:, 0])
    sigma = cfg.level_smoothing_frames
    if sigma > 0:
        tilt = gaussian_filter1d(tilt, sigma, axis=0, mode="nearest")
        pivot = gaussian_filter1d(pivot, sigma, axis=0, mode="nearest")
    return bounded(cfg.level_fraction * tilt, np.radians(cfg.max_level_deg)), pivot


def turn_about(points: np.ndarray, rot: np.ndarray, pivot: np.ndarray) -> np.ndarray:
    """(T, 3) points turned by (T, 3, 3) rotations about (T, 3) pivots."""
    return pivot + np.einsum("tij,tj->ti", rot, points - pivot)


def held_weight(seq: HOISequence, sigma: float) -> np.ndarray:
    """(T,) how much the object moves with the body: 1 while a hand holds it (either contact
    label), smoothed over ``sigma`` frames; 0 everywhere without contact labels."""
    if seq.contact is None:
        return np.zeros(seq.num_frames)
    held = np.asarray(seq.contact, dtype=np.float64).max(axis=1)
    return gaussian_filter1d(held, sigma, mode="nearest") if sigma > 0 else held


def level_sequence(seq: HOISequence, cfg: InputConfig) -> tuple[HOISequence, np.ndarray]:
    """``seq`` levelled on its standing feet, and the (T,) angle taken out, in degrees."""
    tilt, pivot = ground_tilt(seq, cfg)
    rot = axis_angle_to_matrix(tilt)
    joint_rot = seq.joint_rot.astype(np.float64)
    joint_rot[:, 0] = matrix_to_axis_angle(rot @ axis_angle_to_matrix(joint_rot[:, 0]))
    held = held_weight(seq, cfg.level_smoothing_frames)[:, None]
    moved = turn_about(seq.object_pos.astype(np.float64), rot, pivot)
    object_pos = seq.object_pos + held * (moved - seq.object_pos)
    object_turn = Rotation.from_rotvec(held * tilt)
    object_rot = (object_turn * Rotation.from_matrix(seq.object_rot)).as_matrix()
    out = seq.replace(
        joint_rot=joint_rot.astype(seq.joint_rot.dtype),
        root_pos=turn_about(seq.root_pos.astype(np.float64), rot, pivot).astype(seq.root_pos.dtype),
        object_pos=object_pos.astype(seq.object_pos.dtype),
        object_rot=object_rot.astype(seq.object_rot.dtype),
    )
    if cfg.flatten_feet:
        out = flatten_feet(out, cfg)
    return out, np.degrees(np.linalg.norm(tilt, axis=1))


def flatten_feet(seq: HOISequence, cfg: InputConfig) -> HOISequence:
    """``seq`` with each standing foot turned level at its ankle (by its stance weight, smoothed
    over ``cfg.level_smoothing_frames``); nothing above the ankles changes."""
    positions, rotations = forward_kinematics(seq.root_pos, seq.joint_rot, seq.skeleton_offsets)
    weights = stance_weights(foot_heights(positions), cfg.stance_band, cfg.max_stance_height)
    sigma = cfg.level_smoothing_frames
    joint_rot = seq.joint_rot.astype(np.float64)
    for k, ankle in enumerate(ANKLES):
        tilt = tilt_to_vertical(rotations[:, ankle, :, 2])
        w = weights[:, k]
        if sigma > 0:
            tilt, w = gaussian_filter1d(tilt, sigma, axis=0, mode="nearest"), gaussian_filter1d(w, sigma, mode="nearest")
        turn = axis_angle_to_matrix(bounded(w[:, None] * tilt, np.radians(cfg.max_level_deg)))
        parent = rotations[:, PARENTS[ankle]]
        local = np.einsum("tji,tjk,tkl,tlm->tim", parent, turn, parent, axis_angle_to_matrix(joint_rot[:, ankle]))
        joint_rot[:, ankle] = matrix_to_axis_angle(local)
    return seq.replace(joint_rot=joint_rot.astype(seq.joint_rot.dtype))
