"""Test helpers: a tiny standing-next-to-a-box sequence, and a kinematic stand-in for a SimBackend.

The stand-in plays the reference back exactly (state = [frame index, step]; each step moves the
index by ``step``), so an env on it tracks perfectly. It tests the env's wiring without MuJoCo.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import torch
import trimesh

from repho.data.default_skeleton import DEFAULT_PELVIS_HEIGHT, DEFAULT_SKELETON_OFFSETS
from repho.data.sequence import HOISequence
from repho.task.config import TaskConfig
from repho.task.distance_field import build_distance_field
from repho.task.reference import Reference, forward_targets, reference_contact, sample_object_points


def standing_sequence(frames: int = 40, fps: float = 30.0) -> HOISequence:
    """Default skeleton standing still (rest pose) with a 0.4 m box 0.5 m in front of it."""
    box = trimesh.creation.box(extents=(0.4, 0.4, 0.4))
    contact = np.zeros((frames, 2), dtype=bool)
    contact[frames // 2 :, 0] = True
    return HOISequence(
        fps=fps,
        skeleton_offsets=np.array(DEFAULT_SKELETON_OFFSETS),
        root_pos=np.tile([0.0, 0.0, DEFAULT_PELVIS_HEIGHT], (frames, 1)),
        joint_rot=np.zeros((frames, 52, 3)),
        object_name="box",
        object_pos=np.tile([0.5, 0.0, 0.2], (frames, 1)),
        object_rot=np.tile(np.eye(3), (frames, 1, 1)),
        object_vertices=np.asarray(box.vertices, dtype=np.float64),
        object_faces=np.asarray(box.faces, dtype=np.int64),
        contact=contact,
    )


def kinematic_reference(seq: HOISequence, cfg: TaskConfig) -> Reference:
    """A Reference whose 'simulator states' are [frame index, +1] (for the stand-in backend)."""
    targets, joints = forward_targets(seq, np.zeros((seq.num_frames, 51, 3)))
    contact, notes = reference_contact(seq, joints)
    states = np.stack([np.arange(seq.num_frames, dtype=np.float64), np.ones(seq.num_frames)], axis=1)
    points = sample_object_points(seq, cfg.num_object_points, cfg.object_points_seed)
    field = build_distance_field(seq.object_vertices, seq.object_faces, cfg.distance_field)
    return Reference(seq.fps, targets, contact, points, states, slice(1, 2), field, notes=notes)


@dataclass
class Frame:
    body_pos: torch.Tensor
    body_quat: torch.Tensor
    body_linvel: torch.Tensor
    body_angvel: torch.Tensor
    object_pos: torch.Tensor
    object_quat: torch.Tensor
    object_linvel: torch.Tensor
    object_angvel: torch.Tensor
    hinge_pos: torch.Tensor
    hinge_vel: torch.Tensor
    hand_force: torch.Tensor
    max_contact_force: torch.Tensor
    finite: torch.Tensor


class KinematicBackend:
    """SimBackend stand-in replaying the forward reference; ``hand_force`` is settable."""

    def __init__(self, reference: Reference, num_envs: int) -> None:
        self.reference = reference
        self.num_envs = num_envs
        self.state_dim = 2
        self.state = np.zeros((num_envs, 2))
        self.state[:, 1] = 1.0
        self.hand_force = torch.zeros((num_envs, 2))
        self.last_targets = None

    def set_state(self, env_ids, states, contact_forces=True):
        self.state[np.asarray(env_ids)] = states

    def get_state(self, env_ids=None):
        return self.state.copy() if env_ids is None else self.state[np.asarray(env_ids)].copy()

    def step(self, targets, env_ids=None):
        self.last_targets = targets
        ids = slice(None) if env_ids is None else np.asarray(env_ids, dtype=np.int64)
        self.state[ids, 0] = self.state[ids, 0] + self.state[ids, 1]

    def frame(self, env_ids=None) -> Frame:
        if env_ids is not None:
            full = self.frame()
            idx = torch.as_tensor(np.asarray(env_ids, dtype=np.int64))
            return Frame(**{f.name: getattr(full, f.name)[idx] for f in dataclasses.fields(full)})
        ref = self.reference
        raw = torch.as_tensor(self.state[:, 0])
        finite = torch.isfinite(raw)
        f = torch.nan_to_num(raw).long().clamp(0, ref.num_frames - 1)
        e = self.num_envs
        body_pos = ref.body_pos[0, f].clone()
        body_pos[~finite] = float("nan")
        return Frame(
            body_pos=body_pos, body_quat=ref.body_quat[0, f], body_linvel=torch.zeros((e, 52, 3)),
            body_angvel=torch.zeros((e, 52, 3)), object_pos=ref.object_pos[0, f], object_quat=ref.object_quat[0, f],
            object_linvel=ref.object_linvel[0, f] * torch.as_tensor(self.state[:, 1:2], dtype=torch.float32),
            object_angvel=torch.zeros((e, 3)), hinge_pos=ref.hinge[0, f], hinge_vel=torch.zeros((e, 51, 3)),
            hand_force=self.hand_force.clone(), max_contact_force=torch.zeros(e), finite=finite,
        )
