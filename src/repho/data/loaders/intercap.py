"""InterCap fits ``Res/<sub>/<obj>/Seg_<k>/res.pkl`` or ``Res_tuned/.../res_tuned.pkl`` (format from
the StackFLOW loader ``stackflow/datasets/intercap_metadata.py``; the official repository is empty, so
key names are read tolerantly).

``res.pkl`` is a per-frame list of dicts with SMPL-X parameters (``global_orient`` 3, ``body_pose``
63, ``left_hand_pose`` / ``right_hand_pose`` 45 axis-angle or 12 PCA components, ``betas``,
``transl``; ``jaw_pose``, ``leye_pose``, ``reye_pose``, ``expression`` ignored) plus ``ob_pose``
(axis-angle) and ``ob_trans``; object vertices = ``centred_template @ R(ob_pose)^T + ob_trans``
(as StackFLOW applies it). Templates ``objs/<ZZ>.ply`` (centred on their vertex mean), about 30 fps
(unverified). Subject genders: StackFLOW's table (01, 02, 04, 05, 09, 10 male).

SMPL-X -> SMPL-H joint set: joints 0-21 are the same; SMPL-X's jaw and eyes (22-24) and the face
expression are dropped; SMPL-X hand joints 25-54 become SMPL-H 22-51 (same finger order). PCA hand
poses (StackFLOW builds SMPL-X with 12 components) are decoded with the hand basis of
``SMPLX_<GENDER>.npz/.pkl`` when it is in the ``--body-models`` folder (``full = pca @ components +
mean``, smplx's default ``flat_hand_mean=False``), else dropped (flat hands, warned). The skeleton
comes from that SMPL-X model's rest joints (jaw and eyes dropped) when it is there; otherwise SMPL-X
``betas`` are applied to the SMPL-H model (a different shape space: bone lengths approximate, warned).
Hand contact uses the SMPL-H hand vertices (or joints), an approximation for SMPL-X fits.
The fits are in InterCap's capture frame; camera k0 sees it through
``Data/calibration_third/Color.json`` (``R`` rotation vector, ``T``: ``p_cam = R p + T``). When that
file is found above the input, the ground fit uses that camera's -y as the prior up direction
(otherwise the capture frame's -y; give ``--up-axis`` if the fit fails).

The BEHAVE-style repackaging (``ICapS0x_subYY_objZZ_Seg_k`` sequence folders with SMPL-H fits, camera
k0) that VisTracker and InterTrack use is read by the ``behave`` loader.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from repho.data import body_model as bm
from repho.data.loaders.object_template import INTERCAP_OBJECTS, SEARCH_LEVELS, find_template
from repho.data.loaders.registry import FormatSpec, Loaded, LoadOptions, register
from repho.data.loaders.smplh_common import HumanTrack, ObjectTrack, build_loaded
from repho.data.rotations import axis_angle_to_matrix
from repho.errors import input_error
from repho.utils.safe_pickle import load_pickle

FPS = 30.0
"""InterCap Kinect frame rate (unverified; about 30 fps)."""

MALE_SUBJECTS = ("01", "02", "04", "05", "09", "10")
"""InterCap subjects who are male; 03, 06, 07, 08 are female (StackFLOW ``SUBID_GENDER``)."""

CALIBRATION = Path("Data") / "calibration_third" / "Color.json"
"""Extrinsics of InterCap camera k0 relative to the capture frame."""


def intercap_gender(text: str) -> str | None:
    """Gender from a path or sequence name holding ``sub<NN>`` or ``/<NN>/`` subject ids."""
    m = re.search(r"sub(\d{1,2})", text, flags=re.IGNORECASE)
    if not m:
        return None
    sid = f"{int(m.group(1)):02d}"
    return "male" if sid in MALE_SUBJECTS else "female"


def _vec(frame: dict, key: str, n: int | tuple[int, ...], where: str) -> np.ndarray:
    if key not in frame:
        raise input_error(where, key, "missing")
    try:
        v = np.asarray(frame[key].detach().cpu().numpy() if hasattr(frame[key], "detach") else frame[key],
                       dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise input_error(where, key, "is not numeric") from None
    sizes = (n,) if isinstance(n, int) else n
    if v.size not in sizes:
        raise input_error(where, key, f"has {v.size} values, expected {' or '.join(map(str, sizes))}")
    return v


def camera_prior_up(path: Path) -> tuple[np.ndarray | None, str | None]:
    """Prior up direction in the capture frame from camera k0's calibration (its -y), if found."""
    import json

    for base in list(path.parents)[:SEARCH_LEVELS + 1]:
        f = base / CALIBRATION
        if f.is_file():
            try:
                cal = json.loads(f.read_text())
                r = axis_angle_to_matrix(np.asarray(cal["R"], dtype=np.float64).reshape(3))
            except (json.JSONDecodeError, KeyError, TypeError, ValueError):
                raise input_error(f, "R", "expected a JSON object with a rotation vector R (3,)") from None
            return r.T @ np.array([0.0, -1.0, 0.0]), str(f)
    return None, None


def load_intercap(path: Path, options: LoadOptions) -> Loaded:
    """Read an InterCap ``res.pkl``."""
    if not path.is_file():
        raise input_error(path, None, "expected an InterCap res.pkl file")
    data = load_pickle(path)
    if not isinstance(data, (list, tuple)) or len(data) < 2:
        raise input_error(path, None, "expected a list of at least 2 per-frame dicts")
    t = len(data)
    poses, betas, trans = np.zeros((t, 156)), np.zeros((t, 10)), np.zeros((t, 3))
    rot, otr = np.zeros((t, 3, 3)), np.zeros((t, 3))
    pca: dict[str, dict[int, np.ndarray]] = {"left_hand_pose": {}, "right_hand_pose": {}}
    for i, fr in enumerate(data):
        where = f"{path}: frame {i}"
        if not isinstance(fr, dict):
            raise input_error(where, None, f"is a {type(fr).__name__}, expected a dict")
        poses[i, 0:3] = _vec(fr, "global_orient", 3, where)
        poses[i, 3:66] = _vec(fr, "body_pose", (63, 69), where)[:63]
        for side, sl in (("left_hand_pose", slice(66, 111)), ("right_hand_pose", slice(111, 156))):
            if side in fr:
                h = _vec(fr, side, (45, 6, 12, 24), where)
                if h.size == 45:
                    poses[i, sl] = h
                else:
                    pca[side][i] = h
        b = _vec(fr, "betas", (10, 11, 16, 20, 300), where)
        betas[i] = b[:10]
        trans[i] = _vec(fr, "transl", 3, where)
        rot[i] = axis_angle_to_matrix(_vec(fr, "ob_pose", 3, where))
        otr[i] = _vec(fr, "ob_trans", 3, where)
    warnings = ["InterCap SMPL-X mapped to SMPL-H: jaw, eye and expression parameters dropped; SMPL-X "
                "betas used with the SMPL-H model (bone lengths approximate)"]
    parts = path.parts
    obj_id = parts[-3] if len(parts) >= 3 and parts[-3] in INTERCAP_OBJECTS else None
    if obj_id is None and options.object_mesh is None:
        raise input_error(path, None, "cannot tell the object (expected Res/<sub>/<01..10>/Seg_<k>/res.pkl); "
                                      "give --object-mesh FILE")
    name = INTERCAP_OBJECTS[obj_id] if obj_id else Path(options.object_mesh).stem
    gender = None
    if len(parts) >= 4 and re.fullmatch(r"\d{1,2}", parts[-4]):
        gender = "male" if f"{int(parts[-4]):02d}" in MALE_SUBJECTS else "female"
    if pca["left_hand_pose"] or pca["right_hand_pose"]:
        basis = bm.smplx_hand_basis(gender or "male", options.body_models)
        if basis is None:
            warnings.append("hand poses are PCA components and no SMPLX_<GENDER> model is in --body-models: "
                            "hands set flat")
        else:  # full = pca @ components[:K] + mean, as smplx.SMPLX(use_pca=True, flat_hand_mean=False)
            for side, sl, comps, mean in (("left_hand_pose", slice(66, 111), basis[0], basis[1]),
                                          ("right_hand_pose", slice(111, 156), basis[2], basis[3])):
                for i, h in pca[side].items():
                    if h.size > comps.shape[0]:
                        raise input_error(f"{path}: frame {i}", side, f"{h.size} PCA components but the SMPL-X "
                                                                      f"model has {comps.shape[0]}")
                    poses[i, sl] = h @ comps[: h.size] + mean
            warnings.append("PCA hand poses decoded with the SMPL-X hand basis")
    up, cal = camera_prior_up(path)
    if cal is not None:
        warnings.append(f"prior up direction from camera k0 ({cal})")
    rest = None
    folder = bm.model_folder(options.body_models)
    smplx_file = None if folder is None else bm.find_smplx_file(gender or "male", folder)
    if smplx_file is not None:
        rest = bm.smplx_rest_joints(smplx_file, betas.mean(0))
        warnings[0] = ("InterCap SMPL-X mapped to SMPL-H: jaw, eye and expression parameters dropped; skeleton "
                       f"from the SMPL-X model {smplx_file.name}")
    human = HumanTrack(poses=poses, betas=betas, trans=trans, gender=gender, rest_joints=rest)
    obj = ObjectTrack(name=name, rot=rot, pos=otr, template_path=find_template(name, path))
    return build_loaded(path, "intercap", human, obj, np.ones(t, dtype=bool), FPS, options, warnings, prior_up=up)


def _detect(path: Path) -> bool:
    return path.is_file() and path.name in ("res.pkl", "res_tuned.pkl")


register(FormatSpec("intercap", "InterCap fits Res/<sub>/<obj>/Seg_<k>/res.pkl or res_tuned.pkl (SMPL-X -> SMPL-H)",
                    _detect, load_intercap))
