"""Temporal low-pass of a sequence: a Gaussian over frames of positions and of rotations.

Monocular reconstructions jitter from frame to frame (the ``medium`` noise model: 1 cm of pelvis
and 1 degree per joint, per frame), and a physical body cannot follow a reference whose
velocities are that noise: docs/tracking.md, "The noisy example's walk-in", measured the per-frame
jitter alone making the simulated body fall, and a 2-frame Gaussian making the same input walk.

Rotations are filtered as unit quaternions: each frame's quaternion is put on the hemisphere of the
previous frame's (q and -q are one rotation), the four components are Gaussian-filtered and the
result normalised. That is the weighted quaternion mean to first order in the spread of the
rotations under the kernel (a few degrees here), and it has no trouble where an axis-angle
vector would flip (angles near pi). Ends are handled by repeating the first / last frame.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter1d

from repho.data.rotations import axis_angle_to_quat, matrix_to_quat, quat_to_axis_angle, quat_to_matrix
from repho.data.sequence import HOISequence
from repho.errors import RephoError


def low_pass_positions(x: np.ndarray, sigma: float) -> np.ndarray:
    """(T, ...) positions Gaussian-filtered along axis 0 (``sigma`` frames; 0 returns a copy)."""
    _check_sigma(sigma)
    x = np.asarray(x, dtype=np.float64)
    return x.copy() if sigma == 0 else gaussian_filter1d(x, sigma, axis=0, mode="nearest")


def continuous_quaternions(q: np.ndarray) -> np.ndarray:
    """(T, ..., 4) quaternions with signs flipped so that each frame's has a non-negative dot
    product with the previous frame's (the same rotations, a continuous path in R^4)."""
    out = np.array(q, dtype=np.float64, copy=True)
    for t in range(1, out.shape[0]):
        flip = np.sum(out[t] * out[t - 1], axis=-1) < 0
        out[t][flip] *= -1.0
    return out


def low_pass_quaternions(q: np.ndarray, sigma: float) -> np.ndarray:
    """(T, ..., 4) unit quaternions low-passed along axis 0: sign-continuous, Gaussian-filtered
    per component (``sigma`` frames), normalised."""
    _check_sigma(sigma)
    q = continuous_quaternions(q)
    if sigma == 0:
        return q
    smooth = gaussian_filter1d(q, sigma, axis=0, mode="nearest")
    return smooth / np.linalg.norm(smooth, axis=-1, keepdims=True)


def low_pass_sequence(seq: HOISequence, human_sigma: float, object_sigma: float) -> HOISequence:
    """``seq`` with the human (root position, every joint rotation) low-passed over
    ``human_sigma`` frames and the object pose over ``object_sigma`` frames (0: left as is).
    Per-frame flags (contact, valid) are kept."""
    _check_sigma(human_sigma)
    _check_sigma(object_sigma)
    changes: dict[str, np.ndarray] = {}
    if human_sigma > 0:
        quats = low_pass_quaternions(axis_angle_to_quat(seq.joint_rot), human_sigma)
        changes["joint_rot"] = quat_to_axis_angle(quats).astype(seq.joint_rot.dtype)
        changes["root_pos"] = low_pass_positions(seq.root_pos, human_sigma).astype(seq.root_pos.dtype)
    if object_sigma > 0:
        quats = low_pass_quaternions(matrix_to_quat(seq.object_rot), object_sigma)
        changes["object_rot"] = quat_to_matrix(quats).astype(seq.object_rot.dtype)
        changes["object_pos"] = low_pass_positions(seq.object_pos, object_sigma).astype(seq.object_pos.dtype)
    return seq.replace(**changes) if changes else seq


def _check_sigma(sigma: float) -> None:
    if not sigma >= 0:
        raise RephoError(f"low-pass: sigma must be >= 0 frames, got {sigma}")
