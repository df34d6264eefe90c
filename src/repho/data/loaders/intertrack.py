"""InterTrack checkpoints ``checkpoint-<seq>_k<cam>.pth`` (github.com/xiexh20/InterTrack; template-free).

Keys read (``main_hoiopt_smplh.py: save_checkpoint_hoi``): ``obj_pts_canonical`` (1, N, 3) object
point cloud, per-frame ``obj_rot_axis`` (>= T, 3) axis-angle (a (T, 3, 3) matrix is also accepted),
``obj_trans`` (>= T, 3), ``obj_scale`` (1,) or per frame; InterTrack allocates the optimised
object parameters for 2500 frames (``init_optimizer``), so the first T rows are used, T being the
rows of ``poses_hum``. SMPL-H ``poses_hum`` (T, 156), ``betas_hum``
(1, 10), ``transl_smpl`` (T, 3); optional normalisation terms ``rot_pred`` (T, 3|4, 3|4),
``cent_obj_pred`` (T, 3), ``radius_obj_pred`` (T,), ``hum_scale``, ``hum_trans``,
``scales_smplh_aligned``, ``centers_smplh_aligned``. Other entries (optimiser states, the OmegaConf
``cfg``, ``train_state``) are skipped; their classes are read as inert data (:mod:`repho.utils.safe_pickle`).

Placement (``canonical2live``; the role of the optional terms is unverified):
object = ``s_t (R(obj_rot_axis) R_pred) p + obj_trans + cent_obj_pred`` with
``s_t = obj_scale * 2 radius_obj_pred`` (``obj_scale`` alone when radius is absent); human =
``smplh(poses, betas, transl) * scales_smplh_aligned * hum_scale + hum_trans + centers_smplh_aligned``.

Simulation needs one mesh and fixed scales (S.4): the object mesh is the **convex hull** of the
canonical point cloud (watertight, what a convex decomposition needs; concavities are lost; give
``--object-mesh`` for a better one, in the canonical frame), object and human scales are fixed to
their medians and the per-frame spread is reported as a warning.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from repho.data.loaders.object_template import object_name_from_sequence
from repho.data.loaders.registry import FormatSpec, Loaded, LoadOptions, register
from repho.data.loaders.smplh_common import HumanTrack, ObjectTrack, build_loaded
from repho.data.rotations import axis_angle_to_matrix
from repho.errors import input_error
from repho.utils.safe_pickle import load_torch

FPS = 30.0
"""InterTrack runs on the 30 fps BEHAVE / InterCap videos."""

REQUIRED = ("obj_pts_canonical", "obj_rot_axis", "obj_trans", "obj_scale", "poses_hum", "betas_hum", "transl_smpl")
"""Keys a checkpoint must hold."""

_NAME = re.compile(r"^checkpoint-(?P<seq>.+)_k(?P<cam>\d)\.pth$")


def _numpy(path: Path, ckpt: dict, key: str) -> np.ndarray:
    v = ckpt[key]
    if hasattr(v, "detach"):
        v = v.detach().cpu().numpy()
    try:
        return np.asarray(v, dtype=np.float64)
    except (TypeError, ValueError):
        raise input_error(path, key, "is not a numeric array") from None


def read_checkpoint(path: Path) -> dict:
    """The checkpoint's dict (read through :mod:`repho.utils.safe_pickle`); RephoError when it is
    unreadable, not a dict, or names a global outside the allow-list."""
    ckpt = load_torch(path, what="torch checkpoint")
    if not isinstance(ckpt, dict):
        raise input_error(path, None, f"holds a {type(ckpt).__name__}, expected a dict")
    return ckpt


def convex_hull_mesh(points: np.ndarray, where: Path) -> tuple[np.ndarray, np.ndarray]:
    """(N, 3) points -> convex hull vertices (V, 3) and faces (F, 3)."""
    import trimesh

    pts = points[np.isfinite(points).all(1)]
    if pts.shape[0] < 4:
        raise input_error(where, "obj_pts_canonical", f"needs at least 4 finite points, got {pts.shape[0]}")
    try:
        hull = trimesh.convex.convex_hull(pts)
    except Exception as exc:  # qhull errors on flat / degenerate clouds
        raise input_error(where, "obj_pts_canonical", f"no convex hull ({type(exc).__name__}); points are flat "
                                                      "or degenerate: give --object-mesh") from None
    return np.asarray(hull.vertices, dtype=np.float64), np.asarray(hull.faces, dtype=np.int64)


def _per_frame(path: Path, ckpt: dict, key: str, rows: np.ndarray, width: int | None) -> np.ndarray | None:
    """Per-frame array ``key`` at the sequence's frames ``rows``: (T,) when ``width`` is None (a
    single value is broadcast), else (T, width). InterTrack allocates its optimised object
    parameters for 2500 frames and indexes them by frame, so longer arrays are indexed by ``rows``."""
    if key not in ckpt:
        return None
    a = _numpy(path, ckpt, key)
    t, need = rows.size, int(rows.max()) + 1
    if width is None:
        a = a.reshape(-1)
        if a.size == 1:
            return np.full(t, float(a[0]))
        if a.size < need:
            raise input_error(path, key, f"has {a.size} values, expected one per frame ({need})")
        return a[rows]
    a = a.reshape(a.shape[0], -1) if a.ndim >= 2 else a
    if a.ndim != 2 or a.shape[1] != width or a.shape[0] < need:
        raise input_error(path, key, f"shape {a.shape}, expected ({need}, {width})")
    return a[rows]


def load_intertrack(path: Path, options: LoadOptions) -> Loaded:
    """Read an InterTrack checkpoint."""
    if not path.is_file():
        raise input_error(path, None, "expected an InterTrack checkpoint .pth file")
    ckpt = read_checkpoint(path)
    for k in REQUIRED:
        if k not in ckpt:
            raise input_error(path, k, "missing")
    poses = _numpy(path, ckpt, "poses_hum")
    if poses.ndim != 2 or poses.shape[1] != 156:
        raise input_error(path, "poses_hum", f"shape {poses.shape}, expected (T, 156)")
    t = poses.shape[0]
    rows = np.arange(t)
    axis = _numpy(path, ckpt, "obj_rot_axis")
    if axis.ndim == 2 and axis.shape[1] == 3 and axis.shape[0] >= t:
        rot = axis_angle_to_matrix(axis[:t])
    elif axis.ndim == 3 and axis.shape[1:] == (3, 3) and axis.shape[0] >= t:
        rot = axis[:t]
    else:
        raise input_error(path, "obj_rot_axis", f"shape {axis.shape}, expected ({t}, 3) axis-angle or ({t}, 3, 3)")
    if "rot_pred" in ckpt:
        rp = _numpy(path, ckpt, "rot_pred")
        if rp.ndim != 3 or rp.shape[0] != t or rp.shape[1] < 3 or rp.shape[2] < 3:
            raise input_error(path, "rot_pred", f"shape {rp.shape}, expected ({t}, 3, 3) or ({t}, 4, 4)")
        rot = rot @ rp[:, :3, :3]
    scale = _per_frame(path, ckpt, "obj_scale", rows, None)
    radius = _per_frame(path, ckpt, "radius_obj_pred", rows, None)
    if radius is not None:
        scale = scale * 2.0 * radius
    pos = _per_frame(path, ckpt, "obj_trans", rows, 3)
    cent = _per_frame(path, ckpt, "cent_obj_pred", rows, 3)
    if cent is not None:
        pos = pos + cent
    hs = np.ones(t)
    for key in ("scales_smplh_aligned", "hum_scale"):
        v = _per_frame(path, ckpt, key, rows, None)
        hs = hs if v is None else hs * v
    off = np.zeros((t, 3))
    for key in ("hum_trans", "centers_smplh_aligned"):
        v = _per_frame(path, ckpt, key, rows, 3)
        off = off if v is None else off + v
    pts = _numpy(path, ckpt, "obj_pts_canonical")
    if pts.shape[-1:] != (3,) or pts.size == 0:
        raise input_error(path, "obj_pts_canonical", f"shape {pts.shape}, expected (N, 3) points")
    pts = pts.reshape(-1, 3)
    m = _NAME.match(path.name)
    seq = m.group("seq") if m else path.stem
    name = object_name_from_sequence(seq) or "object"
    warnings = []
    if options.object_mesh is None:
        verts, faces = convex_hull_mesh(pts, path)
        warnings.append(f"object mesh = convex hull of the {pts.shape[0]} canonical InterTrack points")
    else:
        verts, faces = None, None
    human = HumanTrack(poses=poses, betas=_numpy(path, ckpt, "betas_hum").reshape(-1)[:10],
                       trans=_per_frame(path, ckpt, "transl_smpl", rows, 3), gender=None, scale=hs, offset=off)
    obj = ObjectTrack(name=name, rot=rot, pos=pos, scale=scale, vertices=verts, faces=faces, centre_template=False)
    return build_loaded(path, "intertrack", human, obj, np.ones(t, dtype=bool), FPS, options, warnings)


def _detect(path: Path) -> bool:
    return path.is_file() and path.suffix == ".pth" and path.name.startswith("checkpoint-")


register(FormatSpec("intertrack", "InterTrack checkpoint checkpoint-<seq>_k<cam>.pth (template-free)",
                    _detect, load_intertrack))
