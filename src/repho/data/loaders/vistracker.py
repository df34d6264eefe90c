"""VisTracker outputs (github.com/xiexh20/VisTracker), packed and per-frame.

Packed (``recon_<name>/<seq>_k<cam>.pkl``, written with ``joblib``; ``recon/eval/evalvideo_packed.py``;
the ground-truth packs ``<seq>_GT-packed.pkl`` store ``obj_angles`` as (T, 3) axis-angles with
vertices ``template @ R^T + obj_trans`` and no scale, and are read too):
``poses`` (T, 156) SMPL-H axis-angle, ``betas`` (T, 10), ``trans`` (T, 3), optional
``root_joints`` (T, 3), ``obj_angles`` (T, 3, 3) **transposed** rotations, ``obj_trans`` (T, 3),
``obj_scales`` (T,), ``frames`` (folder names ``t0003.000``), optional ``gender`` and ``recon_exist``.
Object vertices = ``(template_centred @ obj_angles + obj_trans) * obj_scales``, so the
input-from-object rotation is ``obj_angles^T``, the origin ``obj_scales * obj_trans`` and the template
is scaled by ``obj_scales`` (one median scale is used for simulation, S.4).

Per frame (``<seq>/<frame>/<save_name>/k<cam>.smpl.pkl`` with ``pose``, ``betas``, ``trans`` and
``k<cam>.object.pkl`` with ``rot`` (3, 3), ``trans``, optional ``scale``; plain pickles,
``recon/recon_data.py``): ``rot`` is taken in the packed convention (vertices ``@ rot``) and
orthonormalised as VisTracker does (unverified: the packed file is built from these). A frame folder
without both files is a frame without reconstruction. With several ``<save_name>`` folders the one
present in most frames is used (named in a warning).

Coordinates: the test Kinect colour camera (k1 BEHAVE, k0 InterCap), 30 fps. The object template
is ``--object-mesh`` or the BEHAVE / InterCap template found above the input by the object name in
the sequence name, centred on its vertex mean.
"""

from __future__ import annotations

import re
from collections import Counter
from pathlib import Path

import numpy as np

from repho.data.loaders.object_template import find_template, object_name_from_sequence
from repho.data.loaders.registry import FormatSpec, Loaded, LoadOptions, register
from repho.data.loaders.smplh_common import HumanTrack, ObjectTrack, build_loaded
from repho.data.rotations import axis_angle_to_matrix, orthonormalize
from repho.errors import input_error
from repho.utils.safe_pickle import load_pickle

FPS = 30.0
"""VisTracker runs on the 30 fps BEHAVE / InterCap videos."""

PACKED_KEYS = ("poses", "betas", "trans", "obj_angles", "obj_trans")
"""Keys a packed file must hold (``obj_scales`` too unless ``obj_angles`` are axis-angles)."""

_PACKED_NAME = re.compile(r"^(?P<seq>.+?)(_k(?P<cam>\d)|_GT-packed)\.pkl$")
_FRAME_FILE = re.compile(r"^k(?P<cam>\d)\.smpl\.pkl$")


def sequence_name(path: Path) -> str:
    """``Date03_Sub03_boxtiny_k1.pkl`` -> ``Date03_Sub03_boxtiny``; a folder -> its name."""
    m = _PACKED_NAME.match(path.name)
    return m.group("seq") if m else path.stem if path.is_file() else path.name


def _require(path: Path, data, keys) -> None:
    if not isinstance(data, dict):
        raise input_error(path, None, f"holds a {type(data).__name__}, expected a dict")
    for k in keys:
        if k not in data:
            raise input_error(path, k, "missing")


def _array(path: Path, data: dict, key: str, shape_tail: tuple[int, ...]) -> np.ndarray:
    try:
        arr = np.asarray(data[key], dtype=np.float64)
    except (TypeError, ValueError):
        raise input_error(path, key, "is not a numeric array") from None
    if arr.ndim != 1 + len(shape_tail) or arr.shape[1:] != shape_tail:
        raise input_error(path, key, f"shape {arr.shape}, expected (T, {', '.join(map(str, shape_tail))})"
                          if shape_tail else f"shape {arr.shape}, expected (T,)")
    return arr


def _floats(path: Path, data: dict, key: str) -> np.ndarray:
    try:
        return np.asarray(data[key], dtype=np.float64)
    except (TypeError, ValueError):
        raise input_error(path, key, "is not a numeric array") from None


def gender_text(value) -> str | None:
    """A stored gender (str, bytes, 0-d array) -> lower-case str, None when absent."""
    if value is None:
        return None
    value = value.item() if isinstance(value, np.ndarray) else value
    value = value.decode() if isinstance(value, bytes) else value
    return str(value).strip().lower()


def _template(path: Path, name: str | None, options: LoadOptions) -> tuple[str, Path | None]:
    if name is None:
        if options.object_mesh is None:
            raise input_error(path, None, "cannot tell the object from the sequence name; give --object-mesh FILE")
        return Path(options.object_mesh).stem, None
    return name, find_template(name, path)


def load_packed(path: Path, options: LoadOptions) -> Loaded:
    """Read a packed VisTracker ``.pkl``."""
    if not path.is_file():
        raise input_error(path, None, "expected a packed VisTracker .pkl file")
    data = load_pickle(path)
    _require(path, data, PACKED_KEYS)
    try:
        poses = np.asarray(data["poses"], dtype=np.float64)
    except (TypeError, ValueError):
        raise input_error(path, "poses", "is not a numeric array") from None
    if poses.ndim not in (2, 3):
        raise input_error(path, "poses", f"shape {poses.shape}, expected (T, 156)")
    poses = poses.reshape(poses.shape[0], -1)
    t = poses.shape[0]
    obj_trans = _array(path, data, "obj_trans", (3,))
    if np.ndim(data["obj_angles"]) == 2:  # GT packs: axis-angle, vertices = template @ R^T + t
        rot = axis_angle_to_matrix(_array(path, data, "obj_angles", (3,)))
        angles = np.swapaxes(rot, 1, 2)
        scales = np.ones(rot.shape[0])
    else:
        angles = _array(path, data, "obj_angles", (3, 3))
        if "obj_scales" not in data:
            raise input_error(path, "obj_scales", "missing")
        scales = np.asarray(data["obj_scales"], dtype=np.float64).reshape(-1)
    for key, arr in (("obj_angles", angles), ("obj_trans", obj_trans), ("obj_scales", scales)):
        if arr.shape[0] != t:
            raise input_error(path, key, f"has {arr.shape[0]} frames but poses has {t}")
    valid = np.asarray(data["recon_exist"], dtype=bool).reshape(-1) if "recon_exist" in data else np.ones(t, bool)
    if valid.shape[0] != t:
        raise input_error(path, "recon_exist", f"has {valid.shape[0]} frames but poses has {t}")
    human = HumanTrack(
        poses=poses, betas=_floats(path, data, "betas"), trans=_floats(path, data, "trans"),
        gender=gender_text(data["gender"]) if "gender" in data else None,
        pelvis=_floats(path, data, "root_joints") if "root_joints" in data else None,
    )
    name, tpl = _template(path, object_name_from_sequence(sequence_name(path)), options)
    obj = ObjectTrack(
        name=name, rot=np.swapaxes(angles, 1, 2), pos=obj_trans * scales[:, None], scale=scales,
        template_path=tpl,
    )
    return build_loaded(path, "vistracker", human, obj, valid, FPS, options)


def _frame_folders(path: Path) -> list[Path]:
    return sorted(p for p in path.iterdir() if p.is_dir() and re.match(r"^t\d+\.\d+$", p.name))


def _frame_time(p: Path) -> float:
    return float(p.name[1:])


def load_frames(path: Path, options: LoadOptions) -> Loaded:
    """Read a per-frame VisTracker sequence folder."""
    if not path.is_dir():
        raise input_error(path, None, "expected a VisTracker sequence folder <seq>/<frame>/<save_name>/")
    frames = _frame_folders(path)
    if len(frames) < 2:
        raise input_error(path, None, "needs at least 2 frame folders t*.* with VisTracker results")
    found = Counter()
    for f in frames:
        for sub in f.iterdir():
            if sub.is_dir():
                for file in sub.iterdir():
                    m = _FRAME_FILE.match(file.name)
                    if m:
                        found[(sub.name, m.group("cam"))] += 1
    if not found:
        raise input_error(path, None, "no <frame>/<save_name>/k<cam>.smpl.pkl files found")
    (save_name, cam), _ = found.most_common(1)[0]
    warnings = [f"using reconstruction {save_name!r}, camera k{cam}"] if len(found) > 1 else []
    t = len(frames)
    poses, betas, trans = np.full((t, 156), np.nan), np.full((t, 10), np.nan), np.full((t, 3), np.nan)
    rot, otrans, scale = np.tile(np.eye(3), (t, 1, 1)), np.full((t, 3), np.nan), np.ones(t)
    valid = np.zeros(t, dtype=bool)
    for i, f in enumerate(frames):
        sp, op = f / save_name / f"k{cam}.smpl.pkl", f / save_name / f"k{cam}.object.pkl"
        if not (sp.is_file() and op.is_file()):
            continue
        s, o = load_pickle(sp), load_pickle(op)
        _require(sp, s, ("pose", "betas", "trans"))
        _require(op, o, ("rot", "trans"))
        try:
            poses[i] = np.asarray(s["pose"], float).reshape(156)
            betas[i] = np.asarray(s["betas"], float).reshape(-1)[:10]
            trans[i] = np.asarray(s["trans"], float).reshape(3)
        except ValueError:
            raise input_error(sp, "pose", "expected pose (156,), betas (10,), trans (3,)") from None
        try:
            r = np.asarray(o["rot"], float).reshape(3, 3)
            otrans[i] = np.asarray(o["trans"], float).reshape(3)
            scale[i] = float(np.asarray(o["scale"], float).reshape(-1)[0]) if "scale" in o else 1.0
        except ValueError:
            raise input_error(op, "rot", "expected rot (3, 3), trans (3,), scale scalar") from None
        if not np.all(np.isfinite(r)):
            raise input_error(op, "rot", "NaN or Inf")
        rot[i] = orthonormalize(r).T
        valid[i] = True
    times = np.array([_frame_time(f) for f in frames])
    dt = np.diff(times)
    fps = float(round(1.0 / np.median(dt), 3)) if dt.size and np.median(dt) > 0 else FPS
    name, tpl = _template(path, object_name_from_sequence(path.name), options)
    human = HumanTrack(poses=poses, betas=betas, trans=trans, gender=None)
    obj = ObjectTrack(name=name, rot=rot, pos=otrans * scale[:, None], scale=scale, template_path=tpl)
    return build_loaded(path, "vistracker-frames", human, obj, valid, fps, options, warnings)


def _detect_packed(path: Path) -> bool:
    if not (path.is_file() and path.suffix == ".pkl"):
        return False
    return bool(_PACKED_NAME.match(path.name)) and not path.name.startswith("checkpoint-")


def _detect_frames(path: Path) -> bool:
    if not path.is_dir() or (path / "info.json").is_file():
        return False
    try:
        for f in _frame_folders(path)[:5]:
            for sub in f.iterdir():
                if sub.is_dir() and any(_FRAME_FILE.match(x.name) for x in sub.iterdir()):
                    return True
    except OSError:
        return False
    return False


register(FormatSpec("vistracker", "VisTracker packed results <seq>_k<cam>.pkl (joblib)", _detect_packed, load_packed))
register(FormatSpec("vistracker-frames", "VisTracker per-frame results <seq>/<frame>/<save_name>/k1.smpl.pkl",
                    _detect_frames, load_frames))
