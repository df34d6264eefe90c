"""Shared conversion of an SMPL-H human + rigid object in a camera frame into a HOISequence.

Every camera-frame loader (VisTracker, BEHAVE, InterCap, InterTrack) reads its files into a
:class:`HumanTrack` and an :class:`ObjectTrack` (input frame, metres) and calls
:func:`build_loaded`, which: checks shapes and NaNs, fills frames without reconstruction,
resolves the object mesh and one fixed object scale, loads the SMPL-H model (or falls back to the
default skeleton), converts poses to repho's z-up convention (:mod:`repho.data.body_model`), fits
the ground (:mod:`repho.data.ground`), moves everything to the world and labels hand contact.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from repho.data import body_model as bm
from repho.data.config import RealWorldConfig
from repho.data.contact import hand_contact_from_joints, hand_contact_labels
from repho.data.default_skeleton import DEFAULT_SKELETON_OFFSETS
from repho.data.fill_gaps import check_valid_mask, fill_axis_angles, fill_positions, fill_rotations
from repho.data.ground import estimate_ground
from repho.data.kinematics import forward_kinematics
from repho.data.loaders.object_template import read_template
from repho.data.loaders.registry import Loaded, LoadOptions
from repho.data.rotations import matrix_to_axis_angle, orthonormalize
from repho.data.sequence import HOISequence
from repho.errors import input_error

GROUND_VERTEX_SUBSAMPLE = 2000
"""Object vertices used per frame for the object's support points (every k-th vertex)."""


@dataclass
class HumanTrack:
    """SMPL-H parameters of T frames in the input (camera) frame."""

    poses: np.ndarray
    """(T, 156) axis-angle (root, 21 body joints, 15 + 15 hand joints)."""
    betas: np.ndarray
    """(T, 10) or (10,) shape coefficients."""
    trans: np.ndarray
    """(T, 3) SMPL translation (added to vertices; not the pelvis)."""
    gender: str | None
    """Gender of the model, None when the input does not say."""
    pelvis: np.ndarray | None = None
    """(T, 3) pelvis position when the file stores it (VisTracker ``root_joints``); used only
    without a body model."""
    scale: np.ndarray | None = None
    """(T,) per-frame human scale about the input origin (InterTrack); None = 1."""
    offset: np.ndarray | None = None
    """(T, 3) translation applied after ``scale`` (InterTrack); None = 0."""
    rest_joints: np.ndarray | None = None
    """(52, 3) rest joints (SMPL canonical frame) of the body model the input was fitted with when
    that is not SMPL-H (InterCap's SMPL-X); they then give the skeleton and the pelvis."""


@dataclass
class ObjectTrack:
    """Rigid object of T frames in the input frame: ``vertex = scale * (rot @ template) + pos``."""

    name: str
    """Object name."""
    rot: np.ndarray
    """(T, 3, 3) input-from-object rotation."""
    pos: np.ndarray
    """(T, 3) object origin in the input frame (already including any scale)."""
    scale: np.ndarray | None = None
    """(T,) per-frame template scale; one fixed median is used (S.4)."""
    vertices: np.ndarray | None = None
    """(V, 3) template in the object frame when the input carries one."""
    faces: np.ndarray | None = None
    """(F, 3) template faces."""
    centre_template: bool = True
    """Whether a template read from a file (``--object-mesh`` or found) is centred on its vertex mean."""
    template_path: Path | None = None
    """Template found beside the data (used when ``--object-mesh`` is not given)."""


def _check_frames(path: Path, arrays: dict[str, np.ndarray], t: int) -> None:
    for key, arr in arrays.items():
        if arr.shape[0] != t:
            raise input_error(path, key, f"has {arr.shape[0]} frames but poses has {t}")


def _check_finite(path: Path, arrays: dict[str, np.ndarray], valid: np.ndarray) -> None:
    for key, arr in arrays.items():
        bad = ~np.isfinite(arr.reshape(arr.shape[0], -1)).all(1) & valid
        if bad.any():
            raise input_error(path, key, f"NaN or Inf at frame {int(np.flatnonzero(bad)[0])} "
                                         "(mark the frame missing or fix the file)")


def _fixed_scale(values: np.ndarray | None, what: str, cfg: RealWorldConfig, warnings: list[str]) -> float:
    if values is None:
        return 1.0
    med = float(np.median(values))
    if not (np.isfinite(med) and med > 0):
        raise ValueError(what)
    spread = float((values.max() - values.min()) / med)
    if spread > cfg.scale_spread_warn:
        warnings.append(f"{what} varies per frame ({values.min():.3f}..{values.max():.3f}, spread "
                        f"{100 * spread:.1f}%); using the median {med:.3f} for every frame (S.4)")
    return med


def _resolve_mesh(path: Path, obj: ObjectTrack, options: LoadOptions, warnings: list[str]) -> tuple[np.ndarray, np.ndarray]:
    if options.object_mesh is not None:
        return read_template(Path(options.object_mesh), obj.centre_template, warnings)
    if obj.vertices is not None:
        return obj.vertices, obj.faces
    if obj.template_path is not None:
        return read_template(obj.template_path, obj.centre_template, warnings)
    raise input_error(path, None, f"no mesh for object {obj.name!r}: give --object-mesh FILE, or keep the "
                                  "dataset's objects/ (BEHAVE) or objs/ (InterCap) folder above the input")


@dataclass
class _Frames:
    """Checked per-frame arrays of one input (input frame; invalid frames filled)."""

    poses: np.ndarray
    trans: np.ndarray
    betas: np.ndarray
    rot: np.ndarray
    pos: np.ndarray
    valid: np.ndarray
    scale: np.ndarray
    offset: np.ndarray
    pelvis: np.ndarray | None


def _checked_frames(path: Path, human: HumanTrack, obj: ObjectTrack, valid: np.ndarray,
                    warnings: list[str]) -> _Frames:
    """Shapes, frame counts and finiteness (valid frames) checked; invalid frames interpolated."""
    poses = bm.require_pose_shapes(path, human.poses)
    t = poses.shape[0]
    if t < 2:
        raise input_error(path, "poses", f"needs at least 2 frames, got {t}")
    trans = np.asarray(human.trans, dtype=np.float64)
    if trans.shape != (t, 3):
        raise input_error(path, "trans", f"shape {trans.shape}, expected ({t}, 3)")
    betas = np.asarray(human.betas, dtype=np.float64)
    betas = np.broadcast_to(betas, (t,) + betas.shape[-1:]) if betas.ndim == 1 else betas
    if betas.ndim != 2 or betas.shape[1] < 1 or betas.shape[0] != t:
        raise input_error(path, "betas", f"shape {np.shape(human.betas)}, expected ({t}, 10) or (10,)")
    rot = np.asarray(obj.rot, dtype=np.float64)
    pos = np.asarray(obj.pos, dtype=np.float64)
    if rot.shape[1:] != (3, 3) or pos.shape[1:] != (3,):
        raise input_error(path, "object", f"rotation shape {rot.shape} / translation shape {pos.shape}, "
                                          "expected (T, 3, 3) / (T, 3)")
    valid = check_valid_mask(valid, str(path))
    per_frame = {"trans": trans, "betas": betas, "object rotation": rot, "object translation": pos,
                 "valid": valid}
    for key in ("pelvis", "scale", "offset"):
        if getattr(human, key) is not None:
            per_frame[f"human {key}"] = np.asarray(getattr(human, key), dtype=np.float64)
    if obj.scale is not None:
        per_frame["object scale"] = np.asarray(obj.scale, dtype=np.float64).reshape(-1)
    _check_frames(path, per_frame, t)
    _check_finite(path, {"poses": poses, **{k: v for k, v in per_frame.items() if k != "valid"}}, valid)
    n_missing = int((~valid).sum())
    if n_missing:
        warnings.append(f"{n_missing} of {t} frames have no reconstruction (first: frame "
                        f"{int(np.flatnonzero(~valid)[0])}); filled by interpolation and marked invalid")
        poses = fill_axis_angles(np.nan_to_num(poses.reshape(t, 52, 3)), valid).reshape(t, 156)
        trans = fill_positions(np.nan_to_num(trans), valid)
        rot = fill_rotations(np.where(np.isfinite(rot), rot, np.eye(3)), valid)
        pos = fill_positions(np.nan_to_num(pos), valid)

    def filled(x, shape):
        return np.zeros(shape) if x is None else fill_positions(np.nan_to_num(np.asarray(x, float).reshape(shape)), valid)

    return _Frames(
        poses=poses, trans=trans, betas=betas, rot=orthonormalize(rot), pos=pos, valid=valid,
        scale=np.ones(t) if human.scale is None else filled(human.scale, (t,)), offset=filled(human.offset, (t, 3)),
        pelvis=None if human.pelvis is None else filled(human.pelvis, (t, 3)),
    )


def build_loaded(
    path: Path, fmt: str, human: HumanTrack, obj: ObjectTrack, valid: np.ndarray, fps: float,
    options: LoadOptions, warnings: list[str] | None = None, cfg: RealWorldConfig = RealWorldConfig(),
    prior_up: np.ndarray | None = None,
) -> Loaded:
    """Convert one camera-frame sequence to a validated HOISequence (see the module docstring).

    ``prior_up`` is the expected up direction of the input frame (default: camera -y).
    """
    warnings = list(warnings or [])
    fr = _checked_frames(path, human, obj, valid, warnings)
    valid, s, c = fr.valid, fr.scale, fr.offset

    verts, faces = _resolve_mesh(path, obj, options, warnings)
    try:
        o_scale = _fixed_scale(None if obj.scale is None else np.asarray(obj.scale, float)[valid],
                               "object scale", cfg, warnings)
        hs = _fixed_scale(None if human.scale is None else s[valid], "human scale", cfg, warnings)
    except ValueError as exc:
        raise input_error(path, str(exc), "non-positive scale") from None
    verts = verts * o_scale

    beta = fr.betas[valid].mean(0)
    if np.abs(fr.betas[valid] - beta).max() > cfg.beta_spread_warn:
        warnings.append("betas vary per frame; the skeleton uses their mean over valid frames")
    gender = human.gender
    if gender is None:
        gender = cfg.default_gender
        warnings.append(f"the input names no gender; using the {gender} SMPL-H model")
    model = bm.load_body_model(gender, options.body_models)
    root_in, local = bm.smpl_pose_to_repho(fr.poses)
    if human.rest_joints is not None:  # the fitting model's own skeleton (SMPL-X for InterCap)
        offsets = bm.smpl_offsets_to_repho(human.rest_joints)
        pelvis = s[:, None] * (human.rest_joints[0] + fr.trans) + c
    elif model is not None:  # S.1: the humanoid skeleton is instantiated from the SMPL-H shape beta
        offsets = model.skeleton_offsets(beta)
        pelvis = s[:, None] * (model.rest_joints(beta)[0] + fr.trans) + c
    else:
        offsets = DEFAULT_SKELETON_OFFSETS.copy()
        pelvis = fr.pelvis if fr.pelvis is not None else s[:, None] * (bm.APPROX_PELVIS_REST + fr.trans) + c
        warnings.append(f"no SMPL-H model (--body-models / ${bm.ENV_VAR}): using the built-in default "
                        "skeleton, bone lengths are approximate")
    offsets = offsets * hs
    local_in = local.copy()
    local_in[:, 0] = matrix_to_axis_angle(root_in)
    joints_in, _ = forward_kinematics(pelvis, local_in, offsets)
    step = max(1, verts.shape[0] // GROUND_VERTEX_SUBSAMPLE)
    obj_in = np.einsum("tij,vj->tvi", fr.rot, verts[::step]) + fr.pos[:, None]
    ground = estimate_ground(joints_in, obj_in, cfg.ground, options.up_axis, options.ground_height, prior_up)
    warnings.append(ground.summary())

    if model is not None:  # S.2: hand vertices (skinning argmax) within 1 cm of the object mesh
        left, right = model.hand_vertex_ids()
        v = model.vertices_subset(np.concatenate([left, right]), fr.poses, beta, fr.trans)
        v = v * s[:, None, None] + c[:, None]
        contact = hand_contact_labels(v[:, :left.size], v[:, left.size:], fr.rot, fr.pos, verts, faces,
                                      cfg.contact_threshold)
    else:
        contact, note = hand_contact_from_joints(joints_in, fr.rot, fr.pos, verts, faces, cfg.contact_threshold)
        warnings.append(note)

    local[:, 0] = matrix_to_axis_angle(ground.apply_rotations(root_in))
    seq = HOISequence(
        fps=float(fps), skeleton_offsets=offsets, root_pos=ground.apply_points(pelvis), joint_rot=local,
        object_name=obj.name, object_pos=ground.apply_points(fr.pos), object_rot=ground.apply_rotations(fr.rot),
        object_vertices=verts, object_faces=np.asarray(faces, dtype=np.int64), betas=beta, gender=gender,
        contact=contact, valid=valid.copy(), source=str(path),
    )
    return Loaded(sequence=seq, format=fmt, warnings=warnings, object_mesh_source=options.object_mesh)
