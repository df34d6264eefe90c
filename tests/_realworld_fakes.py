"""Writers of small fake files in the documented layouts of the real-world formats (for the
test_realworld_* tests). Nothing here is real data: the fake SMPL-H model has the right keys and
shapes, its rest joints are the default skeleton (so a zero pose stands like a person), and its
vertices are jittered copies of the joints."""

from __future__ import annotations

import json
import pickle
from pathlib import Path

import numpy as np
import trimesh

from repho.data.body_model import SMPL_TO_REPHO
from repho.data.default_skeleton import DEFAULT_SKELETON_OFFSETS, rest_joint_positions
from repho.data.skeleton import PARENTS

NV = 6890
"""smplx's SMPL-H vertex-joint selector indexes vertices up to 6889, so the fake has all 6890."""


def fake_model_dict(seed: int = 0) -> dict:
    rng = np.random.default_rng(seed)
    joints_repho = rest_joint_positions(DEFAULT_SKELETON_OFFSETS)
    joints = joints_repho @ SMPL_TO_REPHO  # repho -> SMPL canonical (C^T applied to row vectors)
    joints = joints + np.array([0.0, -0.2, 0.0])  # pelvis of SMPL sits below the canonical origin
    owner = np.arange(NV) % 52
    jitter = rng.normal(0, 0.01, (NV, 3))
    for j in range(52):
        jitter[owner == j] -= jitter[owner == j].mean(0)
    v = joints[owner] + jitter
    reg = np.zeros((52, NV))
    for j in range(52):
        reg[j, owner == j] = 1.0 / (owner == j).sum()
    weights = np.zeros((NV, 52))
    weights[np.arange(NV), owner] = 1.0
    kin = np.array([[4294967295] + list(PARENTS[1:]), list(range(52))], dtype=np.int64)
    return {
        "v_template": v, "shapedirs": rng.normal(0, 1e-3, (NV, 3, 10)), "J_regressor": reg,
        "posedirs": np.zeros((NV, 3, 459), dtype=np.float32), "kintree_table": kin, "weights": weights,
        "f": rng.integers(0, NV, (13776, 3)), "hands_componentsl": np.eye(45), "hands_componentsr": np.eye(45),
        "hands_meanl": np.zeros(45), "hands_meanr": np.zeros(45),
    }


def write_fake_models(folder: Path) -> Path:
    """SMPLH_MALE.npz and SMPLH_FEMALE.npz (compressed: posedirs are zeros)."""
    folder.mkdir(parents=True, exist_ok=True)
    d = fake_model_dict()
    for g in ("MALE", "FEMALE"):
        np.savez_compressed(folder / f"SMPLH_{g}.npz", **d)
    return folder


def write_box_mesh(path: Path, extents=(0.4, 0.3, 0.3), offset=(1.0, 2.0, 3.0)) -> Path:
    """A box template, deliberately not centred (loaders must centre it on its vertex mean)."""
    m = trimesh.creation.box(extents=extents)
    m.apply_translation(offset)
    path.parent.mkdir(parents=True, exist_ok=True)
    m.export(path)
    return path


STAND = np.array([np.pi, 0.0, 0.0])
"""SMPL global orientation of a person standing upright in an OpenCV camera (y down): Rx(180)."""


def standing_params(t: int, tilt_deg: float = 0.0):
    """Poses (T,156), betas (T,10), trans (T,3) of a person standing ~3 m in front of the camera,
    walking diagonally; the camera optionally pitched by ``tilt_deg`` (rotation about camera x).
    The floor is at camera y = 1.037 before the pitch (pelvis y 0.1 + 0.937 to the toes)."""
    from scipy.spatial.transform import Rotation

    cam = Rotation.from_euler("x", tilt_deg, degrees=True)
    poses = np.zeros((t, 156))
    poses[:, :3] = (cam * Rotation.from_rotvec(STAND)).as_rotvec()
    trans = np.stack([np.linspace(-0.5, 0.5, t), np.full(t, 0.3), np.linspace(2.5, 3.5, t)], 1)
    trans = cam.apply(trans)
    return poses, np.zeros((t, 10)), trans, cam


FLOOR_Y = 1.037
"""Camera y of the floor (before the pitch) in :func:`standing_params`."""


def object_track(t: int, cam):
    """Object rotation (T,3,3) and translation (T,3): a 0.3 m high box resting on the floor."""
    rot = np.tile(cam.as_matrix(), (t, 1, 1))
    trans = cam.apply(np.stack([np.full(t, 1.0), np.full(t, 0.887), np.full(t, 3.0)], 1))
    return rot, trans


def write_pickle(path: Path, obj) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "wb") as fh:
        pickle.dump(obj, fh)
    return path


def write_json(path: Path, obj) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(obj))
    return path


def write_fake_smplx(path: Path, scale: float = 1.1, seed: int = 0) -> Path:
    """An SMPL-X-shaped file (55 joints: SMPL-H's 52 plus jaw and eyes at 22-24) whose rest joints
    are the default skeleton scaled by ``scale``, with a random 45-dim hand PCA basis."""
    rng = np.random.default_rng(seed)
    j52 = (rest_joint_positions(DEFAULT_SKELETON_OFFSETS) * scale) @ SMPL_TO_REPHO
    joints = np.concatenate([j52[:22], j52[15:16] + [[0, 0, 0.05], [0.03, 0.03, 0.08], [-0.03, 0.03, 0.08]], j52[22:]])
    nv = 55 * 4
    owner = np.arange(nv) % 55
    v = joints[owner] + rng.normal(0, 0.001, (nv, 3))
    for j in range(55):
        v[owner == j] += joints[j] - v[owner == j].mean(0)
    reg = np.zeros((55, nv))
    for j in range(55):
        reg[j, owner == j] = 1.0 / (owner == j).sum()
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez(path, v_template=v, shapedirs=np.zeros((nv, 3, 20)), J_regressor=reg,
             hands_componentsl=rng.normal(0, 0.1, (45, 45)), hands_meanl=rng.normal(0, 0.1, 45),
             hands_componentsr=rng.normal(0, 0.1, (45, 45)), hands_meanr=rng.normal(0, 0.1, 45))
    return path

