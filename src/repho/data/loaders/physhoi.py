"""Loader for PhysHOI BallPlay motion files: one float32 torch tensor ``[T, 331]`` per clip.

Layout (``data/README.md``; PhysHOI ``physhoi/env/tasks/physhoi.py`` ``_load_motion``), world z-up,
metres, 25 fps (PhysHOI's ``dataFPS: 25``), joint/body columns in the MJCF body order of the
humanoid ``smplx_capsule.xml``:

==========  =================================================================================
0:3         root position;  3:6 root axis-angle (6:9 repeats it)
9:162       bodies 1..51: local rotation as an axis-angle vector (PhysHOI writes these straight
            into IsaacGym's 3-DoF joint positions, which are exponential maps)
162:318     52 stored body positions (what PhysHOI's tracking reward compares against)
318:321     ball position; 321:324 ball rotation (PhysHOI reads exp(-v); zeros in every clip)
330         ball-hand contact (0/1), no side
==========  =================================================================================

What we found about the README's "FK lands 5-10 cm off" (checked on all 8 reference clips):

- ``smplx_capsule.xml`` is right: its body offsets are written in the SMPL-X body frame (y up,
  facing +z, left +x), the root rotation carries the y-up -> z-up turn, and every stored bone
  length equals the file's offset length to 1e-7 m.
- The exponential map is the right reading: every alternative (intrinsic or extrinsic XYZ/ZYX
  hinge angles, permuted or sign-flipped components, world-side composition) fits worse, e.g. on
  ``toss`` the chest->left-wrist chain is 15 deg off with exp-map but 11-33 deg with Euler orders
  and > 60 deg otherwise; on ``backdribble`` the arm chains agree to 0.8 deg with exp-map.
- The gap is in the data: the stored positions are NOT the forward kinematics of the stored
  rotations. At the pelvis, chest and wrists (bodies with several children, whose world rotation
  the positions fully determine) the rotation implied by the positions differs from the stored one
  by a nearly constant rotation per clip (0.6-5 deg at the pelvis, 1-24 deg at the wrists, std
  over time < 0.5 deg), and the root position column is up to 3 cm from the stored pelvis.
- In ``backdribble``, ``pass`` and ``walkpick`` the stored pelvis position (= the root column) does
  not fit its children: the hip and spine bones change length over time (std 4-9 mm, up to 3.6 cm
  off), while a rigid pelvis placed 10 cm (backdribble), 2 cm (pass), 5 cm (walkpick) away fits the
  three children to 5 mm. Every other bone matches the humanoid to 1e-7 m (backdribble's right
  ankle: 1 cm).

So the loader keeps the stored rotations only as an initial guess and corrects them to the stored
positions (:func:`repho.data.position_fit.fit_rotations_to_positions`: smallest swing per bone,
twist kept, Kabsch at multi-child joints), which makes forward kinematics land on the stored body
positions (the quantity PhysHOI tracks) to float precision (1e-6 m; 0.6 cm in ``pass``, 2.7 cm in
``backdribble``, whose bones do not all match); the size of the correction is reported as a
warning. The root position is refitted from the pelvis's children.

Rest frame: ``repho.hoi/1`` wants the rest pose z-up with every joint frame aligned with the world,
so the fitted skeleton is turned by the SMPL y-up -> repho z-up change
(:data:`repho.data.body_model.SMPL_TO_REPHO`, ``C``) with
:func:`repho.data.rest_pose.rotate_rest_frame`: offsets ``C o_j``, local rotations ``C R_j C^T``,
root ``R_0 C^T``; every world joint position stays the same (to 1e-12 m).

Hand contact: column 330 says the ball touches a hand but not which. A hand is labelled in contact
on a frame where column 330 is 1 and some of its joints (wrist + fingers) is within
:data:`SIDE_DISTANCE` of the ball surface; frames of column 330 with neither hand that close get no
hand contact (counted in a warning: in several clips column 330 also marks frames where the ball is
far from both hands, e.g. bouncing on the floor in ``backdribble``).

The ball: radius from ``ball.urdf`` beside the clip (``<sphere radius=...>``), meshed as an
icosphere; ``--object-mesh`` replaces it.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from repho.data.body_model import SMPL_TO_REPHO
from repho.data.contact import hand_contact_labels
from repho.data.kinematics import forward_kinematics
from repho.data.loaders.interact import find_humanoid
from repho.data.loaders.pt_tensor import check_finite, drop_zero_frames, find_beside, read_tensor, tensor_columns
from repho.data.loaders.registry import FormatSpec, Loaded, LoadOptions, register
from repho.data.mesh import icosphere, load_mesh
from repho.data.mjcf_skeleton import MjcfSkeleton
from repho.data.position_fit import fit_rotations_to_positions
from repho.data.rest_pose import rotate_rest_frame
from repho.data.rotations import axis_angle_to_matrix, rotation_angle_between
from repho.data.sequence import HOISequence
from repho.data.skeleton import LEFT_HAND, NUM_JOINTS, PARENTS, RIGHT_HAND
from repho.errors import input_error

COLUMNS = 331
"""Columns of a PhysHOI tensor."""
FPS = 25.0
"""Frame rate of the BallPlay clips (PhysHOI config ``dataFPS: 25``)."""
HUMANOID_FILE = "smplx_capsule.xml"
"""Humanoid MJCF the clips were made for, looked up beside the data."""
BALL_FILE = "ball.urdf"
"""URDF of the ball, looked up beside the data."""
SIDE_DISTANCE = 0.05
"""Metres: on a column-330 contact frame, a hand whose nearest joint is within this of the ball
surface is the touching hand (joints sit ~1 cm inside the skin; PhysHOI's labels are loose)."""
OBJECT_NAME = "ball"
POSITION_WARN = 0.01
"""Metres: a stored-rotation vs stored-position gap above this is reported."""
BONE_TOLERANCE = 0.015
"""Metres: largest stored-vs-MJCF bone length gap accepted below the pelvis (the reference clips
match to 1e-7 m except ``backdribble``'s right ankle, 1 cm)."""

COL_STATE = slice(0, 330)
COL_ROOT_POS = slice(0, 3)
COL_ROOT_AA = slice(3, 6)
COL_JOINTS = slice(9, 162)
COL_BODY_POS = slice(162, 318)
COL_BALL_POS = slice(318, 321)
COL_BALL_AA = slice(321, 324)
COL_CONTACT = 330


def ball_radius(urdf: Path) -> float:
    """The ``<sphere radius>`` of a one-sphere URDF (collision geometry preferred)."""
    try:
        root = ET.parse(urdf).getroot()
    except (ET.ParseError, OSError) as exc:
        raise input_error(urdf, None, f"not a readable URDF ({exc})") from None
    spheres = root.findall(".//collision/geometry/sphere") or root.findall(".//sphere")
    if not spheres:
        raise input_error(urdf, "sphere", "no sphere geometry; give --object-mesh PATH")
    try:
        radius = float(spheres[0].get("radius", "nan"))
    except ValueError:
        radius = float("nan")
    if not (np.isfinite(radius) and radius > 0):
        raise input_error(urdf, "sphere: radius", f"must be a positive number, got {spheres[0].get('radius')!r}")
    return radius


def _object_mesh(path: Path, options: LoadOptions, warnings: list[str]) -> tuple[np.ndarray, np.ndarray, Path | None]:
    if options.object_mesh is not None:
        return (*load_mesh(options.object_mesh, warnings), options.object_mesh)
    urdf = find_beside(path, BALL_FILE)
    if urdf is None:
        raise input_error(path, "object_mesh", f"{BALL_FILE} not found beside the data; give --object-mesh PATH")
    return (*icosphere(ball_radius(urdf)), None)


def pose_in_humanoid_frame(path: Path, data: np.ndarray, skel: MjcfSkeleton,
                           warnings: list[str]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Root positions (T, 3), local axis-angles (T, 52, 3) and stored body positions (T, 52, 3),
    SMPL-H order, posing ``skel.offsets`` in the humanoid file's body frame (SMPL-X, y up); the
    rotations are corrected to the stored positions (module docstring)."""
    t = data.shape[0]
    mjcf = np.zeros((t, NUM_JOINTS, 3))
    mjcf[:, 0] = data[:, COL_ROOT_AA]
    mjcf[:, 1:] = data[:, COL_JOINTS].reshape(t, NUM_JOINTS - 1, 3)
    stored_rot = skel.to_smplh(mjcf)
    stored_pos = skel.to_smplh(data[:, COL_BODY_POS].reshape(t, NUM_JOINTS, 3))
    # bones below the pelvis must match the humanoid (the pelvis itself is refitted, see docstring)
    below = [j for j in range(1, NUM_JOINTS) if PARENTS[j] != 0]
    bone = np.linalg.norm(stored_pos[:, below] - stored_pos[:, [PARENTS[j] for j in below]], axis=-1)
    bone_gap = float(np.abs(bone - np.linalg.norm(skel.offsets[below], axis=-1)).max())
    if bone_gap > BONE_TOLERANCE:
        raise input_error(path, "body_pos", f"bone lengths differ from {skel.path.name} by up to {bone_gap * 100:.1f} cm: wrong humanoid?")
    before = np.linalg.norm(forward_kinematics(data[:, COL_ROOT_POS], stored_rot, skel.offsets)[0] - stored_pos, axis=-1)
    root_pos, joint_rot = fit_rotations_to_positions(stored_rot, stored_pos, skel.offsets)
    turn = np.degrees(rotation_angle_between(axis_angle_to_matrix(stored_rot), axis_angle_to_matrix(joint_rot)))
    after = np.linalg.norm(forward_kinematics(root_pos, joint_rot, skel.offsets)[0][:, 1:] - stored_pos[:, 1:], axis=-1)
    if before.max() > POSITION_WARN:
        moved = np.linalg.norm(root_pos - stored_pos[:, 0], axis=1).max()
        warnings.append(
            f"{path}: stored rotations miss the stored body positions by {before.mean() * 100:.1f} cm mean, "
            f"{before.max() * 100:.1f} cm max; rotations corrected to the positions (mean {turn.mean():.1f} deg, "
            f"max {turn.max():.1f} deg per joint; root moved {moved * 100:.1f} cm max; "
            f"remaining gap {after.max() * 100:.2f} cm max)"
        )
    return root_pos, joint_rot, stored_pos


def _load(path: Path, options: LoadOptions) -> Loaded:
    warnings: list[str] = []
    data = read_tensor(path)
    if data.shape[1] != COLUMNS:
        raise input_error(path, None, f"expected a PhysHOI tensor [T, {COLUMNS}], got {list(data.shape)}")
    check_finite(path, data, {"root": slice(0, 9), "joints": COL_JOINTS, "body_pos": COL_BODY_POS,
                              "object": slice(318, 331)})
    data = drop_zero_frames(data, COL_STATE, warnings, path)
    if data.shape[0] < 2:
        raise input_error(path, None, f"needs at least 2 non-zero frames, got {data.shape[0]}")
    skel = find_humanoid(path, options, HUMANOID_FILE)
    root_pos, humanoid_rot, stored_pos = pose_in_humanoid_frame(path, data, skel, warnings)
    offsets, joint_rot = rotate_rest_frame(skel.offsets, humanoid_rot, SMPL_TO_REPHO)
    vertices, faces, mesh_source = _object_mesh(path, options, warnings)
    object_pos = data[:, COL_BALL_POS].copy()
    object_rot = Rotation.from_rotvec(-data[:, COL_BALL_AA]).as_matrix()  # PhysHOI: exp_map_to_quat(-v)
    near = hand_contact_labels(stored_pos[:, list(LEFT_HAND)], stored_pos[:, list(RIGHT_HAND)], object_rot,
                               object_pos, vertices, faces, threshold=SIDE_DISTANCE)
    touching = data[:, COL_CONTACT] > 0.5
    contact = near & touching[:, None]
    unsided = int((touching & ~near.any(axis=1)).sum())
    if unsided:
        warnings.append(f"{path}: {unsided} frame(s) of column 330 contact have neither hand within "
                        f"{SIDE_DISTANCE * 100:.0f} cm of the ball: no hand contact there")
    seq = HOISequence(
        fps=FPS,
        skeleton_offsets=offsets,
        root_pos=root_pos,
        joint_rot=joint_rot,
        object_name=OBJECT_NAME,
        object_pos=object_pos,
        object_rot=object_rot,
        object_vertices=vertices,
        object_faces=faces,
        contact=contact,
        source=str(path),
    )
    return Loaded(sequence=seq, format="physhoi", warnings=warnings, object_mesh_source=mesh_source)


def _detect(path: Path) -> bool:
    return tensor_columns(path) == COLUMNS


register(FormatSpec("physhoi", "PhysHOI BallPlay .pt tensor [T, 331]", _detect, _load))
