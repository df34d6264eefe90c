"""Small synthetic HOI sequences for the eval tests (built here, no shared data needed)."""

from __future__ import annotations

import numpy as np
import trimesh

from repho.data.default_skeleton import DEFAULT_SKELETON_OFFSETS, standing_pelvis_height
from repho.data.sequence import HOISequence


def box_sequence(num_frames: int = 60, fps: float = 30.0, box_size: float = 0.3) -> HOISequence:
    """A standing human walking slowly along x, a box floating in front of the chest, both moving."""
    t = np.arange(num_frames) / fps
    height = standing_pelvis_height(DEFAULT_SKELETON_OFFSETS)
    root = np.stack([0.3 * t, 0.02 * np.sin(2 * t), np.full_like(t, height)], axis=1)
    joint_rot = np.zeros((num_frames, 52, 3))
    joint_rot[:, 0, 2] = 0.2 * np.sin(t)
    joint_rot[:, 16, 2] = 0.3 * np.sin(3 * t)
    joint_rot[:, 17, 2] = -0.3 * np.sin(3 * t)
    joint_rot[:, 18, 0] = 0.5 * np.sin(2 * t)
    box = trimesh.creation.box(extents=(box_size,) * 3)
    obj_pos = root + np.array([0.45, 0.0, 0.2])
    angle = 0.5 * t
    c, s = np.cos(angle), np.sin(angle)
    obj_rot = np.zeros((num_frames, 3, 3))
    obj_rot[:, 0, 0], obj_rot[:, 0, 1], obj_rot[:, 1, 0], obj_rot[:, 1, 1] = c, -s, s, c
    obj_rot[:, 2, 2] = 1.0
    contact = np.zeros((num_frames, 2), dtype=bool)
    contact[num_frames // 4:, 0] = True
    return HOISequence(
        fps=fps, skeleton_offsets=DEFAULT_SKELETON_OFFSETS.copy(), root_pos=root, joint_rot=joint_rot,
        object_name="box", object_pos=obj_pos, object_rot=obj_rot,
        object_vertices=np.asarray(box.vertices, dtype=np.float64),
        object_faces=np.asarray(box.faces, dtype=np.int64), contact=contact, source="synthetic",
    )
