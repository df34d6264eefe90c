"""Loader for InterAct / InterMimic motion files: one float32 torch tensor ``[T, 591]`` per clip.

Layout (``data/README.md`` of the reference data; InterMimic's ``InterAct`` packaging), world z-up,
metres, 30 fps, joint/body columns in the MJCF body (nesting) order of the humanoid ``omomo.xml``:

==========  =================================================================================
0:3         root (pelvis) position
3:7         root quaternion **xyzw** (converted here; repho is wxyz / axis-angle inside)
9:162       bodies 1..51: local rotation as an axis-angle vector (exponential map), NOT three
            sequential hinge angles
162:318     52 stored body positions (used only to check the skeleton, see below)
318:321     object position; 321:325 object quaternion xyzw (normalised here)
330         object in contact with the human (0/1)
331:383     per-body contact label: 1 must touch, -1 must not touch, 0 don't care
383:591     52 body quaternions xyzw (not needed: forward kinematics reproduces them)
==========  =================================================================================

Skeleton offsets come from the humanoid MJCF (``--humanoid``, else ``omomo.xml`` in the clip's
folder or the one above, i.e. the InterAct root next to the ``OMOMO*/`` folders). The object mesh
comes from ``--object-mesh`` or ``<root>/objects/<name>/<name>.obj``, the name taken from the clip
name ``sub<k>_<name>_<nnn>``.

Checked on the reference clips: with ``R_local = exp(values)`` and the ``omomo.xml`` offsets,
forward kinematics reproduces the stored body positions of ``OMOMO_retarget/`` clips to ~1e-5 m
(float32) and the stored body rotations to 1e-6. ``OMOMO/`` and ``OMOMO_new/`` positions come from
each subject's own skeleton (bone lengths up to ~5 cm different, fingers unusable); rotations match
exactly, so repho uses the rotations with the MJCF skeleton and reports the position gap as a
warning. ``OMOMO_retarget/`` frame 0 holds an all-zero state (columns 0:330; its labels are filled): leading such frames are
dropped (warning).

Hand contact (``HOISequence.contact``): a hand is in contact on frame t when column 330 says the
object touches the human AND some body of that hand (wrist + 15 finger bodies, the SMPL-H hand
groups) has per-body label 1 ("must touch"). On the reference clips column 330 equals "any body
has label 1" on every frame, so column 330 only vetoes hand labels on frames it marks as no
contact; such frames are counted in a warning.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from repho.data.kinematics import forward_kinematics
from repho.data.loaders.pt_tensor import (
    check_finite, drop_zero_frames, find_beside, read_tensor, tensor_columns, unit_quat_xyzw,
)
from repho.data.loaders.registry import FormatSpec, Loaded, LoadOptions, register
from repho.data.mesh import load_mesh
from repho.data.mjcf_skeleton import MjcfSkeleton, load_mjcf_skeleton
from repho.data.sequence import HOISequence
from repho.data.skeleton import LEFT_HAND, NUM_JOINTS, RIGHT_HAND
from repho.errors import input_error

COLUMNS = 591
"""Columns of an InterAct tensor."""
FPS = 30.0
"""Frame rate of the InterAct OMOMO clips."""
HUMANOID_FILE = "omomo.xml"
"""Humanoid MJCF the clips were made for, looked up beside the data."""
BODY_JOINTS = 22
"""SMPL-H joints 0..21 (no fingers) used for the stored-position check."""
POSITION_WARN = 0.01
"""Metres: a stored-vs-FK body position gap above this is reported."""

COL_STATE = slice(0, 330)
COL_ROOT_POS = slice(0, 3)
COL_ROOT_QUAT = slice(3, 7)
COL_JOINTS = slice(9, 162)
COL_BODY_POS = slice(162, 318)
COL_OBJ_POS = slice(318, 321)
COL_OBJ_QUAT = slice(321, 325)
COL_CONTACT = 330
COL_BODY_LABEL = slice(331, 383)


def object_name_from_clip(stem: str) -> str:
    """``sub8_largebox_000`` -> ``largebox``; other names lose only a trailing ``_<digits>``."""
    match = re.fullmatch(r"sub\d+_(.+?)_\d+", stem)
    if match:
        return match.group(1)
    return re.sub(r"_\d+$", "", stem)


def find_humanoid(path: Path, options: LoadOptions, filename: str) -> MjcfSkeleton:
    """The skeleton of ``--humanoid`` or of ``filename`` found beside the clip."""
    xml = options.humanoid_xml or find_beside(path, filename)
    if xml is None:
        raise input_error(path, "humanoid", f"{filename} not found beside the data; give --humanoid PATH")
    return load_mjcf_skeleton(xml)


def _joint_rot(data: np.ndarray, root_quat_xyzw: np.ndarray, skel: MjcfSkeleton) -> np.ndarray:
    """(T, 52, 3) local axis-angle in SMPL-H order from the MJCF-ordered columns."""
    t = data.shape[0]
    mjcf = np.zeros((t, NUM_JOINTS, 3))
    mjcf[:, 0] = Rotation.from_quat(root_quat_xyzw).as_rotvec()  # scipy quaternions are xyzw
    mjcf[:, 1:] = data[:, COL_JOINTS].reshape(t, NUM_JOINTS - 1, 3)
    return skel.to_smplh(mjcf)


def hand_contact(data: np.ndarray, skel: MjcfSkeleton) -> tuple[np.ndarray, int]:
    """((T, 2) bool left/right hand contact, frames where column 330 vetoed a hand label)."""
    labels = skel.to_smplh(data[:, COL_BODY_LABEL, None])[..., 0]
    hands = np.stack([(labels[:, list(h)] == 1).any(axis=1) for h in (LEFT_HAND, RIGHT_HAND)], axis=1)
    touching = data[:, COL_CONTACT] > 0.5
    vetoed = int((hands.any(axis=1) & ~touching).sum())
    return hands & touching[:, None], vetoed


def _load(path: Path, options: LoadOptions) -> Loaded:
    warnings: list[str] = []
    data = read_tensor(path)
    if data.shape[1] != COLUMNS:
        raise input_error(path, None, f"expected an InterAct tensor [T, {COLUMNS}], got {list(data.shape)}")
    check_finite(path, data, {"root": slice(0, 9), "joints": COL_JOINTS, "body_pos": COL_BODY_POS,
                              "object": slice(318, 331), "contact_labels": COL_BODY_LABEL})
    data = drop_zero_frames(data, COL_STATE, warnings, path)
    if data.shape[0] < 2:
        raise input_error(path, None, f"needs at least 2 non-zero frames, got {data.shape[0]}")
    skel = find_humanoid(path, options, HUMANOID_FILE)
    root_q = unit_quat_xyzw(path, "root_quat", data[:, COL_ROOT_QUAT], warnings)
    obj_q = unit_quat_xyzw(path, "object_quat", data[:, COL_OBJ_QUAT], warnings)
    name = object_name_from_clip(path.stem)
    mesh_path = options.object_mesh or find_beside(path, f"objects/{name}/{name}.obj")
    if mesh_path is None:
        raise input_error(path, "object_mesh", f"objects/{name}/{name}.obj not found beside the data; give --object-mesh PATH")
    vertices, faces = load_mesh(mesh_path, warnings)
    contact, vetoed = hand_contact(data, skel)
    if vetoed:
        warnings.append(f"{path}: {vetoed} frame(s) have hand labels 'must touch' but column 330 says no contact: treated as no contact")
    seq = HOISequence(
        fps=FPS,
        skeleton_offsets=skel.offsets,
        root_pos=data[:, COL_ROOT_POS].copy(),
        joint_rot=_joint_rot(data, root_q, skel),
        object_name=name,
        object_pos=data[:, COL_OBJ_POS].copy(),
        object_rot=Rotation.from_quat(obj_q).as_matrix(),
        object_vertices=vertices,
        object_faces=faces,
        contact=contact,
        source=str(path),
    )
    stored = skel.to_smplh(data[:, COL_BODY_POS].reshape(-1, NUM_JOINTS, 3))
    gap = np.linalg.norm(forward_kinematics(seq.root_pos, seq.joint_rot, seq.skeleton_offsets)[0] - stored, axis=-1)
    body_gap = float(gap[:, :BODY_JOINTS].max())
    if body_gap > POSITION_WARN:
        warnings.append(
            f"{path}: stored body positions differ from forward kinematics with {skel.path.name} by up to "
            f"{body_gap * 100:.1f} cm (the clip's own skeleton); repho uses the stored rotations on the {skel.path.name} skeleton"
        )
    return Loaded(sequence=seq, format="interact", warnings=warnings, object_mesh_source=mesh_path)


def _detect(path: Path) -> bool:
    return tensor_columns(path) == COLUMNS


register(FormatSpec("interact", "InterAct/InterMimic .pt tensor [T, 591] (OMOMO clips)", _detect, _load))
