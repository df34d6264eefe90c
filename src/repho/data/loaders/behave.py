"""BEHAVE sequence folders (github.com/xiexh20/behave-dataset).

Layout: ``sequences/<Date0X_SubYY_obj_action>/info.json`` (``cat`` object name, ``gender``) and frame
folders ``t*.000/`` holding ``person/fit02/person_fit.pkl`` (``pose`` 156, ``betas`` 10, ``trans`` 3)
and ``<obj>/fit01/<obj>_fit.pkl`` (``angle`` axis-angle, ``trans``). Object vertices =
``(template - template.mean(0)) @ R(angle)^T + trans`` (``tools/parse_obj_pose.py``), so the
input-from-object rotation is ``R(angle)``. Coordinates: the k1 colour camera (y down).

30 fps fits (``behave-30fps-params-v1/<seq>/``, as read by several public BEHAVE pipelines):
``smpl_fit_all.npz`` (``poses``, ``betas``, ``trans``, ``frame_times``, optional ``gender``) and
``object_fit_all.npz`` (``angles``, ``trans``, ``frame_times``) in the sequence folder take
precedence over the keyframe fits. Human and object fits are matched by frame time; a time with only
one of them is a frame without reconstruction.

InterCap repackaged by VisTracker / InterTrack in this layout (``ICapS0x_subYY_objZZ_Seg_k``, SMPL-H
fits, camera k0; ``info.json`` optional) is read the same way; gender then follows the subject id.

Frame rate: from the frame times (``t0003.000`` = 3.000 s); original keyframes are ~1 fps. Times
missing from the regular grid are frames without reconstruction (marked invalid, interpolated).
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np

from repho.data.loaders.intercap import intercap_gender
from repho.data.loaders.object_template import find_template, object_name_from_sequence
from repho.data.loaders.registry import FormatSpec, Loaded, LoadOptions, register
from repho.data.loaders.smplh_common import HumanTrack, ObjectTrack, build_loaded
from repho.data.loaders.vistracker import gender_text
from repho.data.rotations import axis_angle_to_matrix
from repho.errors import input_error
from repho.utils.safe_pickle import load_npz, load_pickle

_FRAME = re.compile(r"^t(\d+\.\d+)$")
SMPL_NPZ, OBJECT_NPZ = "smpl_fit_all.npz", "object_fit_all.npz"
MIN_TRACKING_FPS = 10.0
"""Below this frame rate a warning says the fits are too sparse for the tracking policy."""


def read_info(path: Path) -> dict:
    """``info.json`` as a dict (RephoError when unreadable)."""
    f = path / "info.json"
    if not f.is_file():
        return {}
    try:
        info = json.loads(f.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise input_error(f, None, f"not valid JSON ({exc})") from None
    if not isinstance(info, dict):
        raise input_error(f, None, "expected a JSON object")
    return info


def time_grid(times: np.ndarray, where: Path) -> tuple[np.ndarray, float]:
    """Frame times (seconds) -> grid index of each time and the frame rate (1 / median step)."""
    order = np.sort(times)
    dt = np.diff(order)
    if dt.size == 0 or np.median(dt) <= 0:
        raise input_error(where, "frame_times", "needs at least 2 distinct frame times")
    step = float(np.median(dt))
    idx = np.round((times - order[0]) / step).astype(np.int64)
    if np.unique(idx).size != idx.size:
        raise input_error(where, "frame_times", "duplicate frame times")
    return idx, 1.0 / step


def _parse_times(values, where: Path) -> np.ndarray:
    out = []
    for v in np.asarray(values).reshape(-1):
        s = str(v.decode() if isinstance(v, bytes) else v)
        m = re.search(r"t?(\d+\.\d+)", s)
        if not m:
            raise input_error(where, "frame_times", f"cannot read a time from {s!r}")
        out.append(float(m.group(1)))
    return np.array(out)


def _gridded(idx: np.ndarray, arrays: dict[str, np.ndarray]) -> tuple[dict[str, np.ndarray], np.ndarray]:
    n = int(idx.max()) + 1
    out = {}
    for k, a in arrays.items():
        g = np.full((n,) + a.shape[1:], np.nan)
        g[idx] = a
        out[k] = g
    valid = np.zeros(n, dtype=bool)
    valid[idx] = True
    return out, valid


def _object_name(path: Path, info: dict, options: LoadOptions) -> str:
    name = str(info["cat"]) if "cat" in info else object_name_from_sequence(path.name)
    if name is None:
        if options.object_mesh is None:
            raise input_error(path / "info.json", "cat", "missing and the sequence name names no object; give --object-mesh")
        name = Path(options.object_mesh).stem
    return str(name)


def _keyframes(path: Path, frames: list[Path]) -> tuple[dict[str, np.ndarray], np.ndarray]:
    poses, betas, trans, angle, otrans, times = [], [], [], [], [], []
    for f in frames:
        pf = f / "person" / "fit02" / "person_fit.pkl"
        of = next(iter(sorted(f.glob("*/fit01/*_fit.pkl"))), None)
        if not pf.is_file() or of is None:
            continue
        p, o = load_pickle(pf), load_pickle(of)
        for file, d, keys in ((pf, p, ("pose", "betas", "trans")), (of, o, ("angle", "trans"))):
            if not isinstance(d, dict):
                raise input_error(file, None, f"holds a {type(d).__name__}, expected a dict")
            for k in keys:
                if k not in d:
                    raise input_error(file, k, "missing")
        try:
            poses.append(np.asarray(p["pose"], float).reshape(156))
            betas.append(np.asarray(p["betas"], float).reshape(-1)[:10])
            trans.append(np.asarray(p["trans"], float).reshape(3))
        except ValueError:
            raise input_error(pf, "pose", "expected pose (156,), betas (10,), trans (3,)") from None
        try:
            angle.append(np.asarray(o["angle"], float).reshape(3))
            otrans.append(np.asarray(o["trans"], float).reshape(3))
        except ValueError:
            raise input_error(of, "angle", "expected angle (3,) axis-angle and trans (3,)") from None
        times.append(float(_FRAME.match(f.name).group(1)))
    if len(times) < 2:
        raise input_error(path, None, "fewer than 2 frames with both person/fit02 and <obj>/fit01 fits")
    arrays = {"poses": np.array(poses), "betas": np.array(betas), "trans": np.array(trans),
              "angles": np.array(angle), "obj_trans": np.array(otrans)}
    return arrays, np.array(times)


def _npz(path: Path) -> tuple[dict[str, np.ndarray], np.ndarray, str | None, int]:
    """30 fps fits -> arrays on the union of human and object frame times (NaN where one is missing),
    the times, the gender stored in the SMPL file, and how many times only one of the two has."""
    s, o = load_npz(path / SMPL_NPZ), load_npz(path / OBJECT_NPZ)
    for name, d, keys in ((SMPL_NPZ, s, ("poses", "betas", "trans", "frame_times")),
                          (OBJECT_NPZ, o, ("angles", "trans", "frame_times"))):
        for k in keys:
            if k not in d:
                raise input_error(path / name, k, "missing")
    ts, to = _parse_times(s["frame_times"], path / SMPL_NPZ), _parse_times(o["frame_times"], path / OBJECT_NPZ)
    betas = np.asarray(s["betas"], float)
    betas = np.broadcast_to(betas, (ts.size, betas.shape[-1])) if betas.ndim == 1 else betas
    for name, key, arr, n, tail in ((SMPL_NPZ, "poses", s["poses"], ts.size, 156), (SMPL_NPZ, "trans", s["trans"], ts.size, 3),
                                    (SMPL_NPZ, "betas", betas, ts.size, betas.shape[-1]),
                                    (OBJECT_NPZ, "angles", o["angles"], to.size, 3), (OBJECT_NPZ, "trans", o["trans"], to.size, 3)):
        if arr.ndim != 2 or arr.shape != (n, tail):
            raise input_error(path / name, key, f"shape {arr.shape}, expected ({n}, {tail}) (one row per frame_times entry)")
    times = np.union1d(np.round(ts, 4), np.round(to, 4))
    hi, oi = np.searchsorted(times, np.round(ts, 4)), np.searchsorted(times, np.round(to, 4))
    n = times.size
    arrays = {k: np.full((n, w), np.nan) for k, w in (("poses", 156), ("betas", betas.shape[-1]), ("trans", 3),
                                                       ("angles", 3), ("obj_trans", 3))}
    arrays["poses"][hi], arrays["betas"][hi], arrays["trans"][hi] = s["poses"], betas, s["trans"]
    arrays["angles"][oi], arrays["obj_trans"][oi] = o["angles"], o["trans"]
    arrays["paired"] = np.full((n, 1), np.nan)
    arrays["paired"][np.intersect1d(hi, oi)] = 1.0
    gender = gender_text(s["gender"]) if "gender" in s else None
    return arrays, times, gender, int(n - np.intersect1d(hi, oi).size)


def load_behave(path: Path, options: LoadOptions) -> Loaded:
    """Read a BEHAVE sequence folder (30 fps npz fits when present, else keyframe fits)."""
    if not path.is_dir():
        raise input_error(path, None, "expected a BEHAVE sequence folder (info.json, t*.000/ frames)")
    info = read_info(path)
    notes, npz_gender = [], None
    if (path / SMPL_NPZ).is_file() or (path / OBJECT_NPZ).is_file():
        arrays, times, npz_gender, unpaired = _npz(path)
        notes.append("BEHAVE 30 fps npz fits")
        if unpaired:
            notes.append(f"{unpaired} frame times have a human or an object fit but not both (treated as missing)")
    else:
        frames = sorted(p for p in path.iterdir() if p.is_dir() and _FRAME.match(p.name))
        arrays, times = _keyframes(path, frames)
        notes.append("BEHAVE keyframe fits")
    idx, fps = time_grid(times, path)
    g, valid = _gridded(idx, arrays)
    if "paired" in g:
        valid &= np.isfinite(g["paired"][:, 0])
    angles = np.nan_to_num(g["angles"])
    rot = axis_angle_to_matrix(angles)
    rot[~valid] = np.nan
    gender = gender_text(info["gender"]) if "gender" in info else npz_gender or intercap_gender(path.name)
    name = _object_name(path, info, options)
    human = HumanTrack(poses=g["poses"], betas=g["betas"], trans=g["trans"], gender=gender)
    obj = ObjectTrack(name=name, rot=rot, pos=g["obj_trans"], template_path=find_template(name, path))
    notes[0] += f" at {fps:.3g} fps"
    if fps < MIN_TRACKING_FPS:
        notes.append(f"{fps:.3g} fps is too sparse to track physically; use the 30 fps fits "
                     f"({SMPL_NPZ} / {OBJECT_NPZ} from behave-30fps-params-v1) in this folder")
    return build_loaded(path, "behave", human, obj, valid, fps, options, notes)


def _detect(path: Path) -> bool:
    if not path.is_dir():
        return False
    if (path / SMPL_NPZ).is_file():
        return True
    if not (path / "info.json").is_file() and not path.name.startswith("ICap"):
        return False
    try:
        return any(p.is_dir() and _FRAME.match(p.name) and (p / "person").is_dir() for p in path.iterdir())
    except OSError:
        return False


register(FormatSpec("behave", "BEHAVE sequence folder (info.json, t*.000 fits or 30 fps npz fits)", _detect, load_behave))
