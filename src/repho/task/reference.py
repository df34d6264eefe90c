"""The tracking reference: per-frame targets of one HOISequence for both rollout directions.

Directions: ``+1`` forward, ``-1`` backward. The backward reference is the time-reversed sequence:
at reference frame t it holds the same pose, but velocities are negated (a backward rollout moves
from frame t to t - 1 while physics runs forward). Frame indices always index the original sequence.

Each direction holds its own copy of the targets, because the recovery's tracking-target buffer
B_track (Alg. 3) replaces frames of one direction with simulated states (:meth:`Reference.replace_targets`)
and sets its contact points (Eq. 10, :meth:`Reference.set_contact_points`). The kinematic reset
states (for reference state initialisation) and the contact labels are never replaced.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
import torch
import trimesh

from repho.assets.scene import Scene

from repho.data.rotations import matrix_to_quat
from repho.data.sequence import HOISequence
from repho.data.skeleton import LEFT_HAND, RIGHT_HAND
from repho.errors import RephoError
from repho.sim.state import STATE_SPEC, StateLayout, reference_states
from repho.task.config import TaskConfig
from repho.task.observations import RefFrames
from repho.task.distance_field import DistanceField, build_distance_field
from repho.task.torch_rotations import quat_to_matrix

HAND_JOINTS: tuple[int, ...] = tuple(LEFT_HAND) + tuple(RIGHT_HAND)
"""(32,) SMPL-H joints that hold contact points: left wrist + 15 fingers, then the right ones."""

NO_CONTACT_POINT = -1
"""Contact-point entry of a hand joint without a paired object point."""


_PACKED = ("body_pos", "body_quat", "body_rot", "hinge", "object_pos", "object_quat", "object_rot",
           "object_linvel", "distance")
"""Per-frame target fields of a Reference (names shared with :class:`RefFrames`)."""


def direction_index(direction: int | np.ndarray | torch.Tensor) -> np.ndarray | torch.Tensor:
    """+1 -> 0, -1 -> 1 (index of the direction axis of the stored targets)."""
    return (1 - direction) // 2


def _check_direction(direction) -> None:
    values = torch.as_tensor(direction).flatten().tolist()
    if any(v not in (1, -1) for v in values):
        raise RephoError(f"reference: direction: must be +1 (forward) or -1 (backward), got {sorted(set(values))}")


@dataclass(frozen=True)
class Targets:
    """Targets of n frames in one direction (numpy or torch), e.g. taken from simulated states."""

    body_pos: np.ndarray
    """(n, 52, 3) world body positions, SMPL-H order."""
    body_quat: np.ndarray
    """(n, 52, 4) world body orientations, wxyz."""
    hinge: np.ndarray
    """(n, 51, 3) hinge angles."""
    object_pos: np.ndarray
    """(n, 3)."""
    object_quat: np.ndarray
    """(n, 4) wxyz."""
    object_linvel: np.ndarray
    """(n, 3) object linear velocity in the time of the rollout they came from."""


class Reference:
    """Per-frame targets for both directions, as torch tensors on one device.

    Stored tensors have a leading direction axis of 2 (0 forward, 1 backward) and a frame axis T.
    """

    def __init__(
        self,
        fps: float,
        targets: Targets,
        contact: np.ndarray,
        object_points: np.ndarray,
        kinematic_states: np.ndarray,
        velocity_columns: slice,
        field: DistanceField,
        device: str | torch.device = "cpu",
        notes: tuple[str, ...] = (),
    ) -> None:
        """Build from forward-time targets (T frames); see :func:`build_reference` for a sequence.

        Args:
            fps: frames per second of the sequence.
            targets: forward targets of all T frames.
            contact: (T, 2) bool reference hand contact labels (left, right).
            object_points: (P, 3) object surface points in the object frame.
            kinematic_states: (T, S) float64 simulator states of the reference frames, forward time.
            velocity_columns: the state columns holding velocities (negated for the backward direction).
            field: the object's distance field (per-joint distances d, Eq. 11), on ``device``.
            device: where the tensors live.
            notes: messages for the user about how the reference was made (e.g. label source).
        """
        self.fps = float(fps)
        self.device = torch.device(device)
        self.notes = notes
        f32 = self._tensor

        def both(a):
            return torch.stack([f32(a), f32(a)]).contiguous()

        self.field = field
        self.object_points = f32(object_points)
        self.contact = torch.as_tensor(np.asarray(contact, dtype=bool), device=self.device)
        self.body_pos = both(targets.body_pos)
        self.body_quat = both(targets.body_quat)
        self.hinge = both(targets.hinge)
        self.object_pos = both(targets.object_pos)
        self.object_quat = both(targets.object_quat)
        self.object_linvel = both(targets.object_linvel)
        self.object_linvel[1] *= -1.0
        self.body_rot = quat_to_matrix(self.body_quat)
        self.object_rot = quat_to_matrix(self.object_quat)
        self.distance = self._distance(self.body_pos, self.object_pos, self.object_rot)
        self._pack()
        t = self.num_frames
        self.contact_points = torch.full((2, t, len(HAND_JOINTS)), NO_CONTACT_POINT, dtype=torch.long, device=self.device)
        self.replaced = np.zeros((2, t), dtype=bool)
        """Per direction (:func:`direction_index`) and frame, whether a B_track update
        (:meth:`replace_targets`) wrote a simulated state there (the sampling tracker's reach
        feed-forward, made on the input's hands and object, does not apply to such a frame)."""
        states = np.asarray(kinematic_states, dtype=np.float64)
        if states.shape[0] != t:
            raise RephoError(f"reference: kinematic_states: {states.shape[0]} frames, expected {t}")
        self._kinematic_states = states
        self._velocity_columns = velocity_columns

    def _pack(self) -> None:
        """Store every per-frame field in one (2, T, F) tensor and make the attributes views into it,
        so :meth:`frames` gathers once per call instead of once per field (a hot path of the env)."""
        parts = [getattr(self, name) for name in _PACKED]
        self._packed = torch.cat([p.reshape(2, p.shape[1], -1) for p in parts], dim=-1).contiguous()
        self._slices = {}
        start = 0
        for name, p in zip(_PACKED, parts):
            width = int(np.prod(p.shape[2:]))
            self._slices[name] = (start, start + width, p.shape[2:])
            setattr(self, name, self._packed[..., start : start + width].view(p.shape))
            start += width

    def _tensor(self, a) -> torch.Tensor:
        return torch.as_tensor(np.asarray(a), dtype=torch.float32, device=self.device)

    @property
    def num_frames(self) -> int:
        """T."""
        return int(self.body_pos.shape[1])

    @property
    def num_points(self) -> int:
        """P, object points used for the S.6 (i) rule, Eq. 10 and Eq. 11."""
        return int(self.object_points.shape[0])

    def _distance(self, body_pos: torch.Tensor, object_pos: torch.Tensor, object_rot: torch.Tensor) -> torch.Tensor:
        """(..., 52) per-joint distance to the object surface (d_hat of Eq. 11), by the field."""
        lead = body_pos.shape[:-2]
        d = self.field.world(body_pos.reshape(-1, body_pos.shape[-2], 3), object_pos.reshape(-1, 3),
                             object_rot.reshape(-1, 3, 3))
        return d.reshape(lead + (body_pos.shape[-2],))

    def world_points(self, object_pos: torch.Tensor, object_rot: torch.Tensor, count: int | None = None) -> torch.Tensor:
        """(E, 3) positions and (E, 3, 3) rotations -> (E, count, 3) object points in world (the
        first ``count`` of the P points; all by default). The points are area-uniform random
        samples, so any prefix is an area-uniform sample too."""
        return torch.matmul(self.object_points[:count], object_rot.transpose(1, 2)) + object_pos[:, None]

    def paired_points(self, contact_points: torch.Tensor, object_pos: torch.Tensor, object_rot: torch.Tensor) -> torch.Tensor:
        """(E, 32) point indices (-1 none), (E, 3), (E, 3, 3) object poses -> (E, 32, 3) world points
        (point 0 where there is no pair; Eq. 10 masks those)."""
        local = self.object_points[contact_points.clamp_min(0)]
        return torch.matmul(local, object_rot.transpose(1, 2)) + object_pos[:, None]

    def clamp(self, frames: torch.Tensor) -> torch.Tensor:
        """Frame indices clamped to [0, T - 1]."""
        return frames.clamp(0, self.num_frames - 1)

    def frames(self, frames: torch.Tensor, direction: torch.Tensor) -> RefFrames:
        """Targets at ``frames (E,)`` (long, clamped) for per-env ``direction (E,)`` (+1 / -1)."""
        d = direction_index(direction.long())
        f = self.clamp(frames.long())
        g = self._packed[d, f]
        e = g.shape[0]
        fields = {name: g[:, a:b].reshape((e,) + shape) for name, (a, b, shape) in self._slices.items()}
        return RefFrames(contact=self.contact[f], **fields)

    def hinge_at(self, frames: torch.Tensor, direction: torch.Tensor) -> torch.Tensor:
        """(E, 51, 3) hinge targets only (what :meth:`frames` gives as ``hinge``, one gather)."""
        return self.hinge[direction_index(direction.long()), self.clamp(frames.long())]

    def reference_points(self, frames: torch.Tensor, direction: torch.Tensor, count: int | None = None) -> torch.Tensor:
        """(E, count, 3) the first ``count`` (default all P) reference object points at ``frames``."""
        d = direction_index(direction.long())
        f = self.clamp(frames.long())
        return self.world_points(self.object_pos[d, f], self.object_rot[d, f], count)

    def contact_points_at(self, frames: torch.Tensor, direction: torch.Tensor) -> torch.Tensor:
        """(E, 32) contact points (object point index per hand joint, -1 none) for Eq. 10."""
        return self.contact_points[direction_index(direction.long()), self.clamp(frames.long())]

    def kinematic_states(self, frames: np.ndarray, direction: int) -> np.ndarray:
        """(n, S) float64 simulator states of the reference at ``frames`` (reference state init).

        Backward states have their velocities negated (the time-reversed reference).
        """
        _check_direction(direction)
        states = self._kinematic_states[np.asarray(frames, dtype=np.int64)].copy()
        if direction == -1:
            states[:, self._velocity_columns] *= -1.0
        return states

    def replace_targets(self, direction: int, frames: np.ndarray, targets: Targets, source_direction: int | None = None) -> None:
        """Overwrite the targets of ``frames (n,)`` in ``direction`` (B_track update, Alg. 3).

        ``source_direction`` is the direction of the rollout the targets came from (default: the
        same); the object velocity is negated when it differs. Per-joint distances are recomputed.
        """
        _check_direction(direction)
        src = direction if source_direction is None else source_direction
        _check_direction(src)
        d = int(direction_index(direction))
        f = torch.as_tensor(np.asarray(frames, dtype=np.int64), device=self.device)
        t32 = self._tensor
        self.body_pos[d, f] = t32(targets.body_pos)
        self.body_quat[d, f] = t32(targets.body_quat)
        self.body_rot[d, f] = quat_to_matrix(self.body_quat[d, f])
        self.hinge[d, f] = t32(targets.hinge)
        self.object_pos[d, f] = t32(targets.object_pos)
        self.object_quat[d, f] = t32(targets.object_quat)
        self.object_rot[d, f] = quat_to_matrix(self.object_quat[d, f])
        self.object_linvel[d, f] = t32(targets.object_linvel) * (1.0 if src == direction else -1.0)
        self.distance[d, f] = self._distance(self.body_pos[d, f], self.object_pos[d, f], self.object_rot[d, f])
        self.replaced[d, np.asarray(frames, dtype=np.int64)] = True

    def target_rows(self, direction: int, frames: np.ndarray) -> np.ndarray:
        """(n, F) float32: every per-frame target field of ``frames`` in ``direction``, packed as
        stored (a checkpoint keeps the targets a B_track update wrote this way, bit for bit)."""
        _check_direction(direction)
        f = torch.as_tensor(np.asarray(frames, dtype=np.int64), device=self.device)
        return self._packed[int(direction_index(direction)), f].cpu().numpy().copy()

    def restore_target_rows(self, direction: int, frames: np.ndarray, rows: np.ndarray,
                            replaced: np.ndarray | None = None) -> None:
        """Inverse of :meth:`target_rows`: write ``rows (n, F)`` back at ``frames``; ``replaced``
        (n,) bool, which of them a B_track update had written (:attr:`replaced`), None for none."""
        _check_direction(direction)
        rows = torch.as_tensor(np.asarray(rows), dtype=self._packed.dtype, device=self.device)
        if rows.shape != (len(frames), self._packed.shape[2]):
            raise RephoError(f"reference: target rows: shape {tuple(rows.shape)}, expected "
                             f"({len(frames)}, {self._packed.shape[2]})")
        f = torch.as_tensor(np.asarray(frames, dtype=np.int64), device=self.device)
        self._packed[int(direction_index(direction)), f] = rows
        if replaced is not None:
            self.replaced[int(direction_index(direction)), np.asarray(frames, dtype=np.int64)] = np.asarray(replaced, dtype=bool)

    def set_contact_points(self, direction: int, table: np.ndarray) -> None:
        """Set the (T, 32) contact-point table of ``direction`` (-1 = none; Eq. 10 uses it)."""
        _check_direction(direction)
        table = torch.as_tensor(np.asarray(table, dtype=np.int64), device=self.device)
        if table.shape != (self.num_frames, len(HAND_JOINTS)):
            raise RephoError(f"reference: contact points: shape {tuple(table.shape)}, expected ({self.num_frames}, 32)")
        if (table >= self.num_points).any() or (table < NO_CONTACT_POINT).any():
            raise RephoError(f"reference: contact points: index out of range [-1, {self.num_points})")
        self.contact_points[int(direction_index(direction))] = table


def sample_object_points(seq: HOISequence, count: int, seed: int) -> np.ndarray:
    """(count, 3) points on the object's surface (object frame), area-uniform, seeded."""
    mesh = trimesh.Trimesh(seq.object_vertices, seq.object_faces, process=False)
    if mesh.area <= 0:
        raise RephoError(f"{seq.source or '<sequence>'}: object_faces: the object mesh has no surface area")
    points, _ = trimesh.sample.sample_surface(mesh, count, seed=seed)
    return np.asarray(points, dtype=np.float64)


def finite_difference(x: np.ndarray, fps: float) -> np.ndarray:
    """(T, ...) -> (T, ...) time derivative: central differences inside, one-sided at the ends."""
    return np.gradient(np.asarray(x, dtype=np.float64), 1.0 / fps, axis=0)


def reference_contact(seq: HOISequence, joint_pos: np.ndarray) -> tuple[np.ndarray, tuple[str, ...]]:
    """(T, 2) reference hand labels: the sequence's own, else from the hand joints (< 1 cm, S.2)."""
    if seq.contact is not None:
        return seq.contact, ()
    from repho.data.contact import hand_contact_from_joints

    labels, warning = hand_contact_from_joints(
        joint_pos, seq.object_rot, seq.object_pos, seq.object_vertices, seq.object_faces
    )
    return labels, (warning,)


def forward_targets(seq: HOISequence, hinge: np.ndarray) -> tuple[Targets, np.ndarray]:
    """Forward targets of a sequence (FK positions/orientations) and its (T, 52, 3) joint positions."""
    from repho.data.kinematics import forward_kinematics

    pos, rot = forward_kinematics(seq.root_pos, seq.joint_rot, seq.skeleton_offsets)
    targets = Targets(
        body_pos=pos,
        body_quat=matrix_to_quat(rot),
        hinge=hinge,
        object_pos=seq.object_pos,
        object_quat=matrix_to_quat(seq.object_rot),
        object_linvel=finite_difference(seq.object_pos, seq.fps),
    )
    return targets, pos


def build_reference(seq: HOISequence, scene: Scene, cfg: TaskConfig, device: str | torch.device = "cpu") -> Reference:
    """The Reference of ``seq`` in ``scene`` (built from ``seq``): targets, labels, points, field.

    Hinge targets and kinematic reset states come from :func:`repho.sim.state.reference_states`
    (S.1); body positions / orientations from forward kinematics of the sequence; hand labels from
    the sequence or, when absent, from its hand joints (:func:`reference_contact`).
    """
    layout = StateLayout.from_scene(scene)
    ref_states = reference_states(seq, layout, velocity_window=cfg.state_velocity_window)
    targets, joints = forward_targets(seq, ref_states.hinges)
    contact, notes = reference_contact(seq, joints)
    points = sample_object_points(seq, cfg.num_object_points, cfg.object_points_seed)
    field = build_distance_field(seq.object_vertices, seq.object_faces, cfg.distance_field, device)
    return Reference(seq.fps, targets, contact, points, ref_states.states, layout.qvel, field, device, notes)


class StateTargets:
    """Callable: (n, S) simulator states -> their :class:`Targets` (for B_track updates, Alg. 3).

    Runs MuJoCo's forward kinematics of ``scene`` on one CPU ``MjData`` per state, so the targets
    are exactly what the simulator reports for that state (body frames = SMPL-H joints).
    """

    def __init__(self, scene: Scene) -> None:
        self.scene = scene
        self.layout = StateLayout.from_scene(scene)
        self._data = mujoco.MjData(scene.model)
        self._bodies = np.asarray(scene.joint_body, dtype=np.int64)

    def __call__(self, states: np.ndarray) -> Targets:
        states = np.asarray(states, dtype=np.float64)
        n, lay = states.shape[0], self.layout
        body_pos = np.empty((n, len(self._bodies), 3))
        body_quat = np.empty((n, len(self._bodies), 4))
        model, data = self.scene.model, self._data
        for i in range(n):
            mujoco.mj_setState(model, data, states[i], STATE_SPEC)
            mujoco.mj_kinematics(model, data)
            body_pos[i] = data.xpos[self._bodies]
            body_quat[i] = data.xquat[self._bodies]
        qpos, qvel = states[:, lay.qpos], states[:, lay.qvel]
        o, od = lay.object_qpos, lay.object_dof
        obj_quat = qpos[:, o + 3 : o + 7]
        return Targets(
            body_pos=body_pos,
            body_quat=body_quat,
            hinge=qpos[:, lay.hinge_qpos],
            object_pos=qpos[:, o : o + 3].copy(),
            object_quat=obj_quat / np.linalg.norm(obj_quat, axis=1, keepdims=True),
            object_linvel=qvel[:, od : od + 3].copy(),
        )
