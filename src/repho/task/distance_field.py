"""Unsigned distance to the object surface, precomputed once on a grid in the object frame.

The per-joint object distance d of Eq. 11 is needed for 52 joints x E envs every step (reward and
observation). Brute force against P surface points costs an (E, 52, P) pass per step, the most
expensive part of the env; the field instead answers each joint by a trilinear lookup
(``torch.nn.functional.grid_sample``), independent of P.

Grid values are the distances to dense surface samples (``samples`` points, area-uniform, seeded;
a KD-tree query at build time), so they approximate the distance to the mesh surface within about
half the sample spacing. Outside the grid (``margin`` beyond the object's bounding box) a point
gets its distance to the grid box plus the field at the nearest grid point, which keeps far
joints far (their exact value matters little: Eq. 11 compares them with the reference).
"""

from __future__ import annotations

import numpy as np
import torch
import trimesh
from scipy.spatial import cKDTree

from repho.task.config import DistanceFieldConfig


class DistanceField:
    """Distance from object-frame points to the object surface (torch, on one device)."""

    def __init__(self, values: np.ndarray, lo: np.ndarray, hi: np.ndarray, device: str | torch.device = "cpu") -> None:
        """``values (nx, ny, nz)`` distances at grid nodes spanning the box ``lo``..``hi`` (3,)."""
        self.device = torch.device(device)
        # grid_sample wants (N, C, D, H, W) with the last grid coordinate indexing D: store z, y, x.
        self.values = torch.as_tensor(np.ascontiguousarray(values.transpose(2, 1, 0)), dtype=torch.float32,
                                      device=self.device)[None, None]
        self.lo = torch.as_tensor(lo, dtype=torch.float32, device=self.device)
        self.hi = torch.as_tensor(hi, dtype=torch.float32, device=self.device)

    def __call__(self, points: torch.Tensor) -> torch.Tensor:
        """(..., 3) points in the object frame -> (...) distance to the surface."""
        shape = points.shape[:-1]
        flat = points.reshape(-1, 3)
        inside = torch.maximum(torch.minimum(flat, self.hi), self.lo)
        outside = torch.linalg.vector_norm(flat - inside, dim=-1)
        grid = (2.0 * (inside - self.lo) / (self.hi - self.lo) - 1.0).reshape(1, 1, 1, -1, 3)
        sampled = torch.nn.functional.grid_sample(self.values, grid, mode="bilinear", align_corners=True)
        return (sampled.reshape(-1) + outside).reshape(shape)

    def world(self, points: torch.Tensor, object_pos: torch.Tensor, object_rot: torch.Tensor) -> torch.Tensor:
        """(E, J, 3) world points, (E, 3) object positions, (E, 3, 3) rotations -> (E, J) distances."""
        local = torch.matmul(points - object_pos[:, None], object_rot)
        return self(local)


def build_distance_field(
    vertices: np.ndarray, faces: np.ndarray, cfg: DistanceFieldConfig, device: str | torch.device = "cpu"
) -> DistanceField:
    """Sample the mesh surface and tabulate distances on the grid (a second or two per object)."""
    mesh = trimesh.Trimesh(np.asarray(vertices, dtype=np.float64), np.asarray(faces), process=False)
    samples, _ = trimesh.sample.sample_surface(mesh, cfg.samples, seed=cfg.seed)
    samples = np.concatenate([samples, mesh.vertices], axis=0)
    lo = mesh.bounds[0] - cfg.margin
    hi = mesh.bounds[1] + cfg.margin
    extent = hi - lo
    voxel = max(cfg.voxel, float(np.cbrt(np.prod(extent) / cfg.max_voxels)))
    counts = np.maximum(np.ceil(extent / voxel).astype(int) + 1, 2)
    axes = [np.linspace(lo[i], hi[i], counts[i]) for i in range(3)]
    nodes = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    dist, _ = cKDTree(samples).query(nodes, workers=1)
    return DistanceField(dist.reshape(tuple(counts)), lo, hi, device)
