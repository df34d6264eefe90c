"""Exact point-to-mesh-surface distances, fast enough for every hand vertex of a 300-frame clip.

The mesh is subdivided until no edge exceeds ``max_edge``; a KD-tree over the subdivided vertices
then gives, for any point, an upper bound ``d_s`` of its distance that is at most ``max_edge``
too large (every surface point lies within ``max_edge`` of a vertex of its small triangle). The
exact distance is the minimum point-to-triangle distance over the faces whose centroid lies
within ``d_s + max_edge`` (no other face can be closer), computed by Ericson's closest point on a
triangle ("Real-Time Collision Detection", 5.1.5), vectorised.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def point_triangle_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """(N, 3) points and triangles (a, b, c each (N, 3)) -> (N,) exact distance point-to-triangle."""
    ab, ac, ap = b - a, c - a, p - a
    d1 = np.einsum("ij,ij->i", ab, ap)
    d2 = np.einsum("ij,ij->i", ac, ap)
    bp = p - b
    d3 = np.einsum("ij,ij->i", ab, bp)
    d4 = np.einsum("ij,ij->i", ac, bp)
    cp = p - c
    d5 = np.einsum("ij,ij->i", ab, cp)
    d6 = np.einsum("ij,ij->i", ac, cp)
    va = d3 * d6 - d5 * d4
    vb = d5 * d2 - d1 * d6
    vc = d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        # interior of the face (barycentric v, w)
        denom = va + vb + vc
        v = vb / denom
        w = vc / denom
        q = a + ab * v[:, None] + ac * w[:, None]
        # edge regions
        t_ab = d1 / (d1 - d3)
        t_ac = d2 / (d2 - d6)
        t_bc = (d4 - d3) / ((d4 - d3) + (d5 - d6))
    e_ab = (vc <= 0) & (d1 >= 0) & (d3 <= 0)
    e_ac = (vb <= 0) & (d2 >= 0) & (d6 <= 0)
    e_bc = (va <= 0) & ((d4 - d3) >= 0) & ((d5 - d6) >= 0)
    q = np.where(e_bc[:, None], b + (c - b) * t_bc[:, None], q)
    q = np.where(e_ac[:, None], a + ac * t_ac[:, None], q)
    q = np.where(e_ab[:, None], a + ab * t_ab[:, None], q)
    # vertex regions (checked last so they win, as in Ericson's early returns)
    q = np.where(((d6 >= 0) & (d5 <= d6))[:, None], c, q)
    q = np.where(((d3 >= 0) & (d4 <= d3))[:, None], b, q)
    q = np.where(((d1 <= 0) & (d2 <= 0))[:, None], a, q)
    dist = np.linalg.norm(p - q, axis=1)
    return np.where(np.isfinite(dist), dist, np.inf)  # a degenerate (zero-area) face


@dataclass(frozen=True, eq=False)
class SurfaceIndex:
    """A mesh prepared for distance queries (build once with :func:`build_surface_index`)."""

    vertices: np.ndarray
    """(V', 3) vertices of the subdivided mesh."""
    faces: np.ndarray
    """(F', 3) faces of the subdivided mesh."""
    normals: np.ndarray
    """(V', 3) unit vertex normals of the subdivided mesh (for the inside test)."""
    max_edge: float
    """Longest edge of the subdivided mesh (metres): the KD-tree bound's largest error."""
    watertight: bool
    """Whether the original mesh is closed with consistent winding (inside test meaningful)."""
    vertex_tree: object
    """scipy cKDTree over ``vertices``."""
    centroid_tree: object
    """scipy cKDTree over face centroids."""

    def upper_bound(self, points: np.ndarray, limit: float = np.inf) -> tuple[np.ndarray, np.ndarray]:
        """(N, 3) -> ((N,) distance to the nearest subdivided vertex (inf beyond ``limit``), (N,) its index)."""
        return self.vertex_tree.query(points, distance_upper_bound=limit)

    def distance(self, points: np.ndarray) -> np.ndarray:
        """(N, 3) points (mesh frame) -> (N,) exact unsigned distance to the surface."""
        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        bound, _ = self.upper_bound(points)
        out = bound.copy()
        lists = self.centroid_tree.query_ball_point(points, bound + self.max_edge)
        counts = np.array([len(x) for x in lists])
        if counts.sum() == 0:
            return out
        owner = np.repeat(np.arange(len(points)), counts)
        face = np.concatenate([np.asarray(x, dtype=np.int64) for x in lists if len(x)])
        tri = self.vertices[self.faces[face]]
        d = point_triangle_distance(points[owner], tri[:, 0], tri[:, 1], tri[:, 2])
        np.minimum.at(out, owner, d)
        return out

    def inside(self, points: np.ndarray, nearest: np.ndarray) -> np.ndarray:
        """(N, 3) points and the index of their nearest vertex -> (N,) bool, True behind the surface.

        Sign of ``(p - v) . n_v`` at the nearest subdivided vertex; only meaningful for watertight
        meshes (returns all False otherwise).
        """
        if not self.watertight:
            return np.zeros(len(points), dtype=bool)
        rel = points - self.vertices[nearest]
        return np.einsum("ij,ij->i", rel, self.normals[nearest]) < 0


def build_surface_index(vertices: np.ndarray, faces: np.ndarray, max_edge: float = 0.01) -> SurfaceIndex:
    """Subdivide the mesh to ``max_edge`` (metres) and build the KD-trees.

    1 cm keeps a 4 m^2 object under ~100k subdivided vertices; the exact stage makes the result
    independent of it (a larger edge only widens the band that gets the exact query).
    """
    import trimesh
    from scipy.spatial import cKDTree

    mesh = trimesh.Trimesh(vertices=np.asarray(vertices, dtype=np.float64), faces=np.asarray(faces), process=False)
    watertight = bool(mesh.is_watertight and mesh.is_winding_consistent)
    v, f = trimesh.remesh.subdivide_to_size(mesh.vertices, mesh.faces, max_edge=max_edge, max_iter=30)
    sub = trimesh.Trimesh(vertices=v, faces=f, process=False)
    edge = float(np.linalg.norm(v[sub.edges[:, 0]] - v[sub.edges[:, 1]], axis=1).max())
    return SurfaceIndex(
        vertices=np.asarray(v),
        faces=np.asarray(f),
        normals=np.asarray(sub.vertex_normals),
        max_edge=edge,
        watertight=watertight,
        vertex_tree=cKDTree(v),
        centroid_tree=cKDTree(v[f].mean(axis=1)),
    )
