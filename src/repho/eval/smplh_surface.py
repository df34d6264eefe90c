"""Human surface samples on the SMPL-H mesh, for when the user gives a body model.

A repho pose is turned back into SMPL-H parameters with the inverse of the axis convention of
:mod:`repho.data.body_model` (``C`` = ``SMPL_TO_REPHO``): local axis-angles ``a = C^T a_repho``
(row vectors: ``a_repho @ C``), root ``R_0 = R_root C``, ``trans = root_pos - J_0(beta)``, so
smplx's posed vertices land in repho's world. Samples are fixed (face, barycentric) pairs, so the
prediction's and the ground truth's samples correspond, as with the collision geoms.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from repho.data.body_model import SMPL_TO_REPHO, BodyModel
from repho.data.rotations import axis_angle_to_matrix, matrix_to_axis_angle
from repho.data.sequence import HOISequence
from repho.data.skeleton import LEFT_HAND, NUM_JOINTS, RIGHT_HAND

KIND = "smplh-mesh"
"""``human_surface`` value reported by the metrics for this surface."""


def repho_to_smplh(seq: HOISequence, model: BodyModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """SMPL-H ``poses (T, 156)``, ``betas (10,)`` and ``trans (T, 3)`` of a sequence."""
    betas = np.zeros(10) if seq.betas is None else np.asarray(seq.betas, dtype=np.float64)
    aa = np.asarray(seq.joint_rot, dtype=np.float64) @ SMPL_TO_REPHO
    aa[:, 0] = matrix_to_axis_angle(axis_angle_to_matrix(seq.joint_rot[:, 0]) @ SMPL_TO_REPHO)
    trans = seq.root_pos - model.rest_joints(betas)[0]
    return aa.reshape(seq.num_frames, NUM_JOINTS * 3), betas, trans


@dataclass(frozen=True)
class SmplhSurface:
    """Fixed samples on the SMPL-H mesh of one body model; N = number of samples."""

    model: BodyModel
    """The loaded body model."""
    face: np.ndarray
    """(N,) int triangle of each sample."""
    bary: np.ndarray
    """(N, 3) barycentric weights of each sample."""
    body: np.ndarray
    """(N,) int joint whose skinning weight dominates the sample's first vertex."""
    hand: np.ndarray
    """(N,) int: 0 body, 1 left hand, 2 right hand."""
    kind: str = KIND
    """Name reported as ``human_surface``."""

    def sequence_points(self, seq: HOISequence) -> np.ndarray:
        """(T, N, 3) world samples of a sequence's pose (its betas, zeros when it has none)."""
        poses, betas, trans = repho_to_smplh(seq, self.model)
        verts = self.model.vertices(poses, betas, trans)
        tri = self.model.faces[self.face]
        return np.einsum("nk,tnki->tni", self.bary, verts[:, tri])


def smplh_surface(model: BodyModel, num_samples: int, seed: int) -> SmplhSurface:
    """Uniform samples on the rest mesh (faces chosen by rest-pose area)."""
    rng = np.random.default_rng(seed)
    tri = model.v_template[model.faces]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    face = rng.choice(len(model.faces), size=num_samples, p=area / area.sum())
    s, r2 = np.sqrt(rng.uniform(size=num_samples)), rng.uniform(size=num_samples)
    bary = np.stack([1 - s, s * (1 - r2), s * r2], axis=1)
    body = np.argmax(model.weights, axis=1)[model.faces[face, 0]]
    hand = np.where(np.isin(body, LEFT_HAND), 1, np.where(np.isin(body, RIGHT_HAND), 2, 0))
    return SmplhSurface(model=model, face=face, bary=bary, body=body, hand=hand)
