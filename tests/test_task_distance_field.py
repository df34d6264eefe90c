"""The object distance field against exact mesh distances."""

import numpy as np
import torch
import trimesh

from repho.task.config import DistanceFieldConfig
from repho.task.distance_field import build_distance_field


def _box_surface_distance(pts: np.ndarray, half: np.ndarray) -> np.ndarray:
    """Exact distance from points to the surface of an axis-aligned box centred at the origin."""
    q = np.abs(pts) - half
    outside = np.linalg.norm(np.maximum(q, 0.0), axis=1)
    inside = -q.max(axis=1)  # distance to the nearest face from inside
    return np.where(q.max(axis=1) > 0, outside, inside)


def test_box_distances_near_and_far():
    box = trimesh.creation.box(extents=(0.4, 0.3, 0.2))
    field = build_distance_field(box.vertices, box.faces, DistanceFieldConfig(samples=20_000))
    rng = np.random.default_rng(0)
    pts = rng.uniform(-0.6, 0.6, (4000, 3))
    exact = _box_surface_distance(pts, np.array([0.2, 0.15, 0.1]))
    got = field(torch.tensor(pts, dtype=torch.float32)).numpy()
    near = exact < 0.1
    assert np.abs(got - exact)[near].max() < 0.006  # within ~half the sample spacing + voxel
    far = torch.tensor([[3.2, 0.0, 0.0]])  # outside the grid: distance to the face x = 0.2
    assert abs(field(far).item() - 3.0) < 0.01


def test_world_lookup_follows_the_object_pose():
    box = trimesh.creation.box(extents=(0.2, 0.2, 0.2))
    field = build_distance_field(box.vertices, box.faces, DistanceFieldConfig(samples=20_000))
    rot = torch.tensor([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])[None]  # 90 deg about z
    pos = torch.tensor([[5.0, 1.0, 0.5]])
    joint = pos[:, None] + torch.tensor([[[0.0, 0.4, 0.0]]])  # 0.3 m beyond the face
    assert abs(field.world(joint, pos, rot).item() - 0.3) < 0.01
