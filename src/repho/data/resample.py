"""Resample a HOISequence to another frame rate (the simulator's control rate is 30 Hz, Table S.1).

Positions are interpolated linearly, rotations by spherical linear interpolation (per joint and for
the object), boolean per-frame flags (``contact``, ``valid``, ``simulated``, ``simulated_contact``)
take the nearest original frame. The new frames
cover the same time span: ``t = 0, 1/fps, ...`` up to the last original frame.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from repho.data.sequence import PER_FRAME_FLAGS, HOISequence
from repho.errors import RephoError


def resample(seq: HOISequence, fps: float) -> HOISequence:
    """``seq`` at ``fps`` frames per second (returned unchanged when the rate already matches)."""
    if not fps > 0:
        raise RephoError(f"resample: fps must be positive, got {fps}")
    if abs(seq.fps - fps) < 1e-9:
        return seq
    t_old = np.arange(seq.num_frames) / seq.fps
    n_new = int(np.floor(t_old[-1] * fps + 1e-9)) + 1
    if n_new < 2:
        raise RephoError(f"{seq.source or 'sequence'}: too short ({seq.duration:.3f} s) to resample to {fps:g} fps")
    t_new = np.arange(n_new) / fps

    def lerp(x: np.ndarray) -> np.ndarray:
        flat = x.reshape(x.shape[0], -1)
        out = np.stack([np.interp(t_new, t_old, flat[:, i]) for i in range(flat.shape[1])], axis=1)
        return out.reshape((n_new,) + x.shape[1:])

    def slerp(rots: Rotation) -> Rotation:
        return Slerp(t_old, rots)(t_new)

    joint_rot = np.stack(
        [slerp(Rotation.from_rotvec(seq.joint_rot[:, j])).as_rotvec() for j in range(seq.joint_rot.shape[1])], axis=1
    )
    object_rot = slerp(Rotation.from_matrix(seq.object_rot)).as_matrix()
    nearest = np.clip(np.rint(t_new * seq.fps).astype(int), 0, seq.num_frames - 1)
    return seq.replace(
        fps=float(fps),
        root_pos=lerp(seq.root_pos),
        joint_rot=joint_rot,
        object_pos=lerp(seq.object_pos),
        object_rot=object_rot,
        **{k: None if getattr(seq, k) is None else getattr(seq, k)[nearest] for k in PER_FRAME_FLAGS},
    )
