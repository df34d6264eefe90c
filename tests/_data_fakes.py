"""Writers of small fake InterAct / PhysHOI files for the test_data_* tests (no real data): a tiny
SMPL-H humanoid MJCF, a [T, 591] or [T, 331] tensor whose stored body positions are the forward
kinematics of its rotations, and a box mesh."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
import trimesh
from scipy.spatial.transform import Rotation

from repho.data.body_model import SMPL_TO_REPHO
from repho.data.default_skeleton import DEFAULT_SKELETON_OFFSETS
from repho.data.kinematics import forward_kinematics
from repho.data.rest_pose import rotate_rest_frame
from repho.data.skeleton import JOINT_NAMES, PARENTS, depth_first_order

MJCF_ORDER = depth_first_order()
"""SMPL-H index of each MJCF body (bodies nested depth-first, children in index order)."""


def write_mjcf(path: Path, offsets: np.ndarray = DEFAULT_SKELETON_OFFSETS, rotate_body: str | None = None) -> Path:
    """A minimal humanoid MJCF with the SMPL-H tree; ``rotate_body`` gets a quat (unsupported)."""
    children = {j: [c for c, p in enumerate(PARENTS) if p == j] for j in range(52)}

    def body(j: int, indent: str) -> str:
        x, y, z = offsets[j] if j else (0.0, 0.0, 1.0)
        quat = ' quat="0.7071 0.7071 0 0"' if JOINT_NAMES[j] == rotate_body else ""
        joints = "" if j == 0 else "".join(
            f'{indent}  <joint name="{JOINT_NAMES[j]}_{a}" type="hinge" axis="{ax}"/>\n'
            for a, ax in (("x", "1 0 0"), ("y", "0 1 0"), ("z", "0 0 1"))
        )
        free = f'{indent}  <freejoint name="Pelvis"/>\n' if j == 0 else ""
        inner = "".join(body(c, indent + "  ") for c in children[j])
        return (f'{indent}<body name="{JOINT_NAMES[j]}" pos="{x:.6f} {y:.6f} {z:.6f}"{quat}>\n{free}{joints}'
                f'{indent}  <geom type="sphere" size="0.02"/>\n{inner}{indent}</body>\n')

    path.write_text(f'<mujoco model="humanoid">\n  <compiler coordinate="local"/>\n  <worldbody>\n'
                    f'    <geom name="floor" type="plane" size="10 10 0.1"/>\n{body(0, "    ")}  </worldbody>\n</mujoco>\n')
    return path


def fake_motion(t: int = 12, seed: int = 0, offsets: np.ndarray = DEFAULT_SKELETON_OFFSETS) -> dict:
    """Random but smooth poses; returns SMPL-H-ordered ground truth and MJCF-ordered arrays."""
    rng = np.random.default_rng(seed)
    phase = np.linspace(0, 1, t)[:, None, None]
    joint_rot = rng.normal(0, 0.3, (1, 52, 3)) + phase * rng.normal(0, 0.3, (1, 52, 3))
    joint_rot[:, 0] = Rotation.from_euler("z", np.linspace(0, 1.0, t)[:, None]).as_rotvec()
    root_pos = np.stack([np.linspace(0, 0.5, t), np.zeros(t), np.full(t, 0.95)], axis=1)
    pos, rot = forward_kinematics(root_pos, joint_rot, offsets)
    return {"joint_rot": joint_rot, "root_pos": root_pos, "body_pos": pos, "body_rot": rot,
            "obj_pos": root_pos + np.array([0.4, 0.0, -0.1]),
            "obj_rot": Rotation.from_euler("x", np.linspace(0, 0.5, t)[:, None]).as_matrix()}


def interact_tensor(m: dict, left_frames: slice = slice(2, 6), right_frames: slice = slice(4, 9)) -> np.ndarray:
    """[T, 591] float32 in the InterAct layout (MJCF body order, xyzw quaternions)."""
    t = m["root_pos"].shape[0]
    x = np.zeros((t, 591))
    x[:, 0:3] = m["root_pos"]
    x[:, 3:7] = Rotation.from_rotvec(m["joint_rot"][:, 0]).as_quat() * 1.0005  # slightly off unit norm
    x[:, 9:162] = m["joint_rot"][:, MJCF_ORDER[1:]].reshape(t, -1)
    x[:, 162:318] = m["body_pos"][:, MJCF_ORDER].reshape(t, -1)
    x[:, 318:321] = m["obj_pos"]
    x[:, 321:325] = Rotation.from_matrix(m["obj_rot"]).as_quat()
    labels = -np.ones((t, 52))
    mjcf_index = {j: k for k, j in enumerate(MJCF_ORDER)}
    labels[left_frames, mjcf_index[22]] = 1  # L_Index1
    labels[right_frames, mjcf_index[21]] = 1  # R_Wrist
    labels[:, mjcf_index[18]] = 0  # L_Elbow: don't care
    x[:, 331:383] = labels
    x[:, 330] = (labels == 1).any(axis=1)
    x[:, 383:591] = Rotation.from_matrix(m["body_rot"][:, MJCF_ORDER].reshape(-1, 3, 3)).as_quat().reshape(t, -1)
    return x.astype(np.float32)


def save_tensor(path: Path, x: np.ndarray) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.save(torch.from_numpy(np.asarray(x, dtype=np.float32)), path)
    return path


def write_box(path: Path, extents=(0.4, 0.3, 0.2)) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    trimesh.creation.box(extents=extents).export(path)
    return path


def interact_root(root: Path, name: str = "smallbox", clip: str = "sub1_smallbox_000", t: int = 12) -> tuple[Path, dict]:
    """``root/omomo.xml``, ``root/objects/<name>/<name>.obj``, ``root/OMOMO/<clip>.pt``."""
    write_mjcf(root / "omomo.xml")
    write_box(root / "objects" / name / f"{name}.obj")
    m = fake_motion(t)
    return save_tensor(root / "OMOMO" / f"{clip}.pt", interact_tensor(m)), m


def physhoi_tensor(m: dict, contact_frames: slice = slice(3, 7)) -> np.ndarray:
    """[T, 331] float32 in the PhysHOI layout; the ball sits 2 cm from the right index tip."""
    t = m["root_pos"].shape[0]
    x = np.zeros((t, 331))
    x[:, 0:3] = m["root_pos"]
    x[:, 3:6] = m["joint_rot"][:, 0]
    x[:, 6:9] = m["joint_rot"][:, 0]
    x[:, 9:162] = m["joint_rot"][:, MJCF_ORDER[1:]].reshape(t, -1)
    x[:, 162:318] = m["body_pos"][:, MJCF_ORDER].reshape(t, -1)
    tip = m["body_pos"][:, 39]  # R_Index3
    x[:, 318:321] = tip + np.array([0.0, 0.0, 0.12 + 0.02])
    x[contact_frames, 330] = 1
    return x.astype(np.float32)


BALL_URDF = """<?xml version="1.0"?>
<robot name="object"><link name="object"><collision><origin xyz="0 0 0"/>
<geometry><sphere radius="0.12"/></geometry></collision></link></robot>
"""


PHYSHOI_OFFSETS = rotate_rest_frame(DEFAULT_SKELETON_OFFSETS, np.zeros((1, 52, 3)), SMPL_TO_REPHO.T)[0]
"""The default skeleton in the SMPL-X body frame (y up, facing +z), as PhysHOI's humanoid is written."""


def y_up_motion(m: dict) -> dict:
    """``m`` with its rotations posing :data:`PHYSHOI_OFFSETS` (same body positions)."""
    return dict(m, joint_rot=rotate_rest_frame(DEFAULT_SKELETON_OFFSETS, m["joint_rot"], SMPL_TO_REPHO.T)[1])


def physhoi_root(root: Path, clip: str = "toss", t: int = 12) -> tuple[Path, dict]:
    """``root/smplx_capsule.xml``, ``root/ball.urdf``, ``root/<clip>.pt``, written like PhysHOI's in
    the SMPL-X body frame; the returned motion ``m`` is the z-up one whose body positions they store."""
    root.mkdir(parents=True, exist_ok=True)
    write_mjcf(root / "smplx_capsule.xml", PHYSHOI_OFFSETS)
    (root / "ball.urdf").write_text(BALL_URDF)
    m = fake_motion(t)
    return save_tensor(root / f"{clip}.pt", physhoi_tensor(y_up_motion(m))), m
