"""Surface samples of the human and the object, for Chamfer distances and plausibility metrics.

Human (no body model): the simulated humanoid's collision geoms
(:func:`repho.assets.humanoid_geoms.body_geoms`: capsules, spheres and boxes in each body's frame,
sized from the skeleton). Body j's frame is joint j's FK frame (:mod:`repho.data.kinematics`), so
a sample at ``local`` in body j sits at ``pos[j] + R[j] @ local`` in the world. Samples are drawn
once as skeleton-independent parameters (which geom, where on it), so the same ``HumanSurface``
placed on two skeletons or two poses gives corresponding points (the similarity alignment needs
correspondences). Object: area-weighted samples on the mesh faces with their face normals.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from repho.assets.humanoid_geoms import GeomSpec, body_geoms
from repho.data.kinematics import forward_kinematics
from repho.data.sequence import HOISequence
from repho.data.skeleton import LEFT_HAND, NUM_JOINTS, RIGHT_HAND

MIN_SAMPLES_PER_GEOM = 8
"""Every geom gets at least this many samples, so small finger geoms are represented."""


def geom_area(g: GeomSpec) -> float:
    """Surface area of a geom (m^2)."""
    if g.type == "sphere":
        return 4 * np.pi * g.size[0] ** 2
    if g.type == "capsule":
        r = g.size[0]
        length = float(np.linalg.norm(np.subtract(g.fromto[3:], g.fromto[:3])))
        return 2 * np.pi * r * length + 4 * np.pi * r**2
    hx, hy, hz = g.size
    return 8 * (hx * hy + hy * hz + hx * hz)


def _perpendicular_basis(axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    a = axis / np.linalg.norm(axis)
    helper = np.array([1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(a, helper)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(a, e1)


def geom_points(g: GeomSpec, choice: np.ndarray, u: np.ndarray, direction: np.ndarray) -> np.ndarray:
    """(n, 3) points on geom ``g`` (its body's frame) from uniform parameters.

    ``choice`` (n,) and ``u`` (n, 2) are uniform in [0, 1), ``direction`` (n, 3) uniform unit vectors.
    Sphere: ``pos + r d``. Capsule (ends a, b, length L): on the cylinder when ``choice < L/(L+2r)``
    at ``a + u0 (b - a) + r (cos 2pi u1 e1 + sin 2pi u1 e2)``, else on the hemispherical cap facing
    ``d``. Box: the face picked by ``choice`` with probability proportional to its area, point
    ``(2u - 1)`` times the half extents in the face plane. Each rule samples the surface uniformly.
    """
    if g.type == "sphere":
        return np.asarray(g.pos) + g.size[0] * direction
    if g.type == "capsule":
        r = g.size[0]
        a, b = np.asarray(g.fromto[:3]), np.asarray(g.fromto[3:])
        axis = b - a
        length = float(np.linalg.norm(axis))
        e1, e2 = _perpendicular_basis(axis)
        phi = 2 * np.pi * u[:, 1]
        cylinder = a + u[:, :1] * axis + r * (np.cos(phi)[:, None] * e1 + np.sin(phi)[:, None] * e2)
        cap = np.where((direction @ axis > 0)[:, None], b, a) + r * direction
        return np.where((choice < length / (length + 2 * r))[:, None], cylinder, cap)
    half = np.asarray(g.size)
    face_area = np.array([half[1] * half[2], half[0] * half[2], half[0] * half[1]]).repeat(2)
    face = np.searchsorted(np.cumsum(face_area) / face_area.sum(), choice, side="right").clip(0, 5)
    axis, sign = face // 2, np.where(face % 2 == 0, 1.0, -1.0)
    out = np.zeros((choice.size, 3))
    for k in range(3):
        others = [i for i in range(3) if i != k]
        sel = axis == k
        out[sel, k] = sign[sel] * half[k]
        out[np.ix_(sel, others)] = (2 * u[sel] - 1) * half[others]
    return np.asarray(g.pos) + out


@dataclass(frozen=True)
class HumanSurface:
    """Fixed sample parameters on the humanoid's collision geoms; N = number of samples."""

    body: np.ndarray
    """(N,) int SMPL-H joint (body) index of each sample."""
    geom: np.ndarray
    """(N,) int index of the sample's geom in ``body_geoms(offsets, body)``."""
    choice: np.ndarray
    """(N,) uniform [0, 1): which part of the geom (cylinder / cap, box face)."""
    u: np.ndarray
    """(N, 2) uniform [0, 1): position on that part."""
    direction: np.ndarray
    """(N, 3) uniform unit vectors (sphere and cap samples)."""
    hand: np.ndarray
    """(N,) int: 0 body, 1 left hand, 2 right hand (palm and finger geoms)."""
    kind: str = "collision-geoms"
    """Name reported as ``human_surface`` by the metrics."""

    def sequence_points(self, seq: HOISequence) -> np.ndarray:
        """(T, N, 3) world samples of a sequence's pose on its own skeleton."""
        return human_points(seq.root_pos, seq.joint_rot, seq.skeleton_offsets, self)

    def local(self, skeleton_offsets: np.ndarray) -> np.ndarray:
        """(N, 3) samples in their body's frame, for a skeleton (52, 3)."""
        out = np.zeros((self.body.size, 3))
        for j in np.unique(self.body):
            geoms = body_geoms(skeleton_offsets, int(j))
            for k, g in enumerate(geoms):
                sel = (self.body == j) & (self.geom == k)
                if sel.any():
                    out[sel] = geom_points(g, self.choice[sel], self.u[sel], self.direction[sel])
        return out

    def points(self, joint_pos: np.ndarray, joint_rotmat: np.ndarray, skeleton_offsets: np.ndarray) -> np.ndarray:
        """(T, N, 3) world samples from FK joint positions (T, 52, 3) and rotations (T, 52, 3, 3)."""
        local = self.local(skeleton_offsets)
        out = np.empty((joint_pos.shape[0], self.body.size, 3))
        for j in np.unique(self.body):
            sel = np.flatnonzero(self.body == j)
            out[:, sel] = joint_pos[:, j, None] + local[sel] @ np.swapaxes(joint_rotmat[:, j], -1, -2)
        return out


def human_surface(skeleton_offsets: np.ndarray, num_samples: int, seed: int) -> HumanSurface:
    """About ``num_samples`` uniform samples on the humanoid's geoms, allocated by geom area
    (at least MIN_SAMPLES_PER_GEOM per geom)."""
    rng = np.random.default_rng(seed)
    keys, areas = [], []
    for j in range(NUM_JOINTS):
        for k, g in enumerate(body_geoms(skeleton_offsets, j)):
            keys.append((j, k))
            areas.append(geom_area(g))
    area = np.array(areas)
    counts = np.maximum(MIN_SAMPLES_PER_GEOM, np.round(num_samples * area / area.sum()).astype(int))
    body = np.repeat([j for j, _ in keys], counts)
    geom = np.repeat([k for _, k in keys], counts)
    n = body.size
    direction = rng.standard_normal((n, 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    hand = np.where(np.isin(body, LEFT_HAND), 1, np.where(np.isin(body, RIGHT_HAND), 2, 0))
    return HumanSurface(body=body, geom=geom, choice=rng.uniform(size=n), u=rng.uniform(size=(n, 2)),
                        direction=direction, hand=hand)


def human_points(root_pos: np.ndarray, joint_rot: np.ndarray, skeleton_offsets: np.ndarray,
                 surface: HumanSurface) -> np.ndarray:
    """(T, N, 3) world human surface samples of a pose sequence (root (T, 3), joint_rot (T, 52, 3))."""
    pos, rot = forward_kinematics(root_pos, joint_rot, skeleton_offsets)
    return surface.points(pos, rot, skeleton_offsets)


@dataclass(frozen=True)
class MeshSamples:
    """Area-weighted samples on a triangle mesh, in the mesh's frame; N = number of samples."""

    points: np.ndarray
    """(N, 3) sample positions."""
    normals: np.ndarray
    """(N, 3) unit outward normal of each sample's face (face winding counter-clockwise)."""


def sample_mesh(vertices: np.ndarray, faces: np.ndarray, num_samples: int, seed: int) -> MeshSamples:
    """Uniform samples on the mesh surface (face chosen by area, uniform barycentric coordinates)."""
    rng = np.random.default_rng(seed)
    tri = np.asarray(vertices, dtype=np.float64)[np.asarray(faces)]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area = 0.5 * np.linalg.norm(cross, axis=1)
    face = rng.choice(len(faces), size=num_samples, p=area / area.sum())
    r1, r2 = rng.uniform(size=num_samples), rng.uniform(size=num_samples)
    s = np.sqrt(r1)
    w = np.stack([1 - s, s * (1 - r2), s * r2], axis=1)
    points = np.einsum("nk,nki->ni", w, tri[face])
    normals = cross[face] / np.maximum(np.linalg.norm(cross[face], axis=1, keepdims=True), 1e-12)
    return MeshSamples(points=points, normals=normals)
