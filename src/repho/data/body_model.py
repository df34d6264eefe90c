"""SMPL-H body models through ``smplx``: skeleton offsets from beta, posed vertices, hand vertices.

Model files (licence forbids redistribution) are found in ``--body-models DIR`` or the folder named by
the environment variable ``REPHO_BODY_MODELS``, as ``SMPLH_<GENDER>.pkl`` / ``.npz`` directly in it,
in its ``smplh/`` sub-folder, or as ``<gender>/model.npz`` (the layout of the MANO website's
"extended SMPL+H" download). Models are built with ``smplx.SMPLH(use_pca=False,
flat_hand_mean=True, num_betas=10)``, which reproduces BEHAVE / VisTracker poses (FORMATS.md).

Axis convention (the one place it is defined). SMPL's canonical frame is y-up, facing +z, body
left = +x. repho's rest frame is z-up, facing +x, body left = +y (``repho.data.default_skeleton``).
The constant rotation :data:`SMPL_TO_REPHO` (``C``) maps SMPL canonical axes to repho axes. With
SMPL world rotations ``R_j`` (input frame) and rest joints ``J_j``:

* skeleton offsets: ``o_j = C (J_j - J_parent)``;
* local joint rotations: ``C exp(a_j) C^T = exp(C a_j)``, i.e. local axis-angles are rotated by ``C``
  (conjugation), so the same physical pose results;
* root orientation in the input frame: ``R_0 C^T`` (maps repho rest axes to input axes);
* root position: the pelvis ``J_0(beta) + trans`` (SMPL's ``trans`` is added to vertices).

Forward kinematics of repho (:mod:`repho.data.kinematics`) with these values gives exactly SMPL's
joint positions in the input frame.
"""

from __future__ import annotations

import contextlib
import functools
import io
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from repho.data.skeleton import LEFT_HAND, NUM_JOINTS, PARENTS, RIGHT_HAND
from repho.errors import input_error
from repho.utils.inert import Inert, InertSparse
from repho.utils.safe_pickle import load_npz, load_pickle

ENV_VAR = "REPHO_BODY_MODELS"
"""Environment variable naming the folder of SMPL-H model files."""

SMPL_TO_REPHO = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
"""(3, 3) rotation C: repho x = SMPL z (forward), repho y = SMPL x (left), repho z = SMPL y (up)."""

NUM_BETAS = 10
"""Shape coefficients used (BEHAVE / VisTracker fit 10)."""

POSE_DIM = 156
"""SMPL-H axis-angle pose: [0:3] root, [3:66] 21 body joints, [66:111] left hand, [111:156] right."""

REQUIRED_MODEL_KEYS = (
    "v_template", "shapedirs", "J_regressor", "posedirs", "kintree_table", "weights", "f",
    "hands_componentsl", "hands_componentsr", "hands_meanl", "hands_meanr",
)
"""Keys smplx.SMPLH reads from a model file."""

MERGE_HINT = (
    "make a loadable SMPL-H file with smplx's tools/merge_smplh_mano.py "
    "(merges the MANO v1.2 SMPLH_*.pkl with the MANO hand models and removes chumpy objects)"
)

APPROX_PELVIS_REST = np.array([0.0, -0.22, 0.03])
"""SMPL canonical-frame rest pelvis J_0 of an average adult, used only without a body model to turn
SMPL ``trans`` into a pelvis position (approximate to a few cm; the ground fit then re-levels)."""


@dataclass(frozen=True)
class BodyModel:
    """A loaded SMPL-H model. Arrays are numpy float64 unless said otherwise; V = 6890 vertices."""

    path: Path
    """The model file."""
    gender: str
    """``male``, ``female`` or ``neutral``."""
    v_template: np.ndarray
    """(V, 3) template vertices, SMPL canonical frame."""
    shapedirs: np.ndarray
    """(V, 3, 10) shape blend directions."""
    j_regressor: np.ndarray
    """(52, V) dense joint regressor."""
    weights: np.ndarray
    """(V, 52) skinning weights."""
    faces: np.ndarray
    """(F, 3) int64 triangles."""
    layer: object
    """The ``smplx.SMPLH`` module used for posed vertices."""

    def rest_joints(self, betas: np.ndarray) -> np.ndarray:
        """(52, 3) rest joints J = J_regressor (v_template + shapedirs beta), SMPL canonical frame."""
        v = self.v_template + np.einsum("vck,k->vc", self.shapedirs, _betas10(betas))
        return self.j_regressor @ v

    def skeleton_offsets(self, betas: np.ndarray) -> np.ndarray:
        """(52, 3) repho skeleton offsets (z-up rest frame) of the subject with shape ``betas``."""
        return smpl_offsets_to_repho(self.rest_joints(betas))

    def vertices(self, poses: np.ndarray, betas: np.ndarray, trans: np.ndarray, chunk: int = 64) -> np.ndarray:
        """(T, V, 3) posed vertices in the input frame for poses (T, 156), betas (10,), trans (T, 3)."""
        import torch

        b = torch.as_tensor(_betas10(betas), dtype=torch.float32)[None]
        out = []
        with torch.no_grad():
            for s in range(0, poses.shape[0], chunk):
                p = torch.as_tensor(poses[s:s + chunk], dtype=torch.float32)
                n = p.shape[0]
                res = self.layer(
                    betas=b.expand(n, -1), global_orient=p[:, 0:3], body_pose=p[:, 3:66],
                    left_hand_pose=p[:, 66:111], right_hand_pose=p[:, 111:156],
                    transl=torch.as_tensor(trans[s:s + chunk], dtype=torch.float32),
                )
                out.append(res.vertices.numpy().astype(np.float64))
        return np.concatenate(out, 0)

    def vertices_subset(self, ids: np.ndarray, poses: np.ndarray, betas: np.ndarray, trans: np.ndarray,
                        chunk: int = 256) -> np.ndarray:
        """(T, len(ids), 3) posed vertices ``ids`` only: smplx's LBS (shape and pose blend shapes,
        rigid joint transforms, skinning) evaluated on a subset of vertices, much cheaper than
        :meth:`vertices` when only the hands are needed."""
        import torch
        from smplx.lbs import batch_rigid_transform, batch_rodrigues

        lay = self.layer
        ids_t = torch.as_tensor(np.asarray(ids, dtype=np.int64))
        b = torch.as_tensor(_betas10(betas), dtype=torch.float32)
        with torch.no_grad():
            v_shaped = lay.v_template + torch.einsum("l,vcl->vc", b, lay.shapedirs)
            joints = lay.J_regressor @ v_shaped
            cols = (ids_t[:, None] * 3 + torch.arange(3)).reshape(-1)
            posedirs = lay.posedirs[:, cols]
            weights = lay.lbs_weights[ids_t]
            out = []
            for s in range(0, poses.shape[0], chunk):
                p = torch.as_tensor(poses[s:s + chunk], dtype=torch.float32) + lay.pose_mean
                n = p.shape[0]
                rot = batch_rodrigues(p.reshape(-1, 3)).reshape(n, -1, 3, 3)
                feat = (rot[:, 1:] - torch.eye(3)).reshape(n, -1)
                v_posed = v_shaped[ids_t] + (feat @ posedirs).reshape(n, -1, 3)
                _, a = batch_rigid_transform(rot, joints.expand(n, -1, -1), lay.parents)
                tr = torch.einsum("vj,njab->nvab", weights, a)
                v = torch.einsum("nvab,nvb->nva", tr[..., :3, :3], v_posed) + tr[..., :3, 3]
                out.append((v + torch.as_tensor(trans[s:s + chunk], dtype=torch.float32)[:, None]).numpy())
        return np.concatenate(out, 0).astype(np.float64)

    def hand_vertex_ids(self) -> tuple[np.ndarray, np.ndarray]:
        """Left and right hand vertex indices: skinning-weight argmax on joints 20, 22-36 / 21, 37-51 (S.2)."""
        return hand_vertices_from_weights(self.weights)


def _betas10(betas: np.ndarray) -> np.ndarray:
    b = np.zeros(NUM_BETAS)
    flat = np.asarray(betas, dtype=np.float64).reshape(-1)[:NUM_BETAS]
    b[: flat.size] = flat
    return b


def hand_vertices_from_weights(weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(V, 52) skinning weights -> left, right vertex index arrays (argmax joint in the hand sets)."""
    owner = np.argmax(weights, axis=1)
    return np.flatnonzero(np.isin(owner, LEFT_HAND)), np.flatnonzero(np.isin(owner, RIGHT_HAND))


def smpl_offsets_to_repho(rest_joints: np.ndarray) -> np.ndarray:
    """(52, 3) SMPL canonical rest joints -> (52, 3) repho offsets ``C (J_j - J_parent)`` (row 0 = 0)."""
    off = np.zeros((NUM_JOINTS, 3))
    for j in range(1, NUM_JOINTS):
        off[j] = rest_joints[j] - rest_joints[PARENTS[j]]
    return off @ SMPL_TO_REPHO.T


def smpl_pose_to_repho(poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """SMPL-H poses (T, 156) -> (root rotation matrices (T, 3, 3) in the input frame, local axis-angles
    (T, 52, 3) in repho convention with row 0 = 0; the root orientation is returned separately).

    Root: ``R_0 C^T``; joints j >= 1: ``C a_j`` (see module docstring).
    """
    from repho.data.rotations import axis_angle_to_matrix

    aa = np.asarray(poses, dtype=np.float64).reshape(-1, NUM_JOINTS, 3)
    root = axis_angle_to_matrix(aa[:, 0]) @ SMPL_TO_REPHO.T
    local = aa @ SMPL_TO_REPHO.T
    local[:, 0] = 0.0
    return root, local


def find_model_file(gender: str, folder: Path) -> Path | None:
    """The SMPL-H file of ``gender`` in ``folder`` (layouts in the module docstring), or None."""
    g = gender.lower()
    candidates = []
    for base in (folder, folder / "smplh", folder / "SMPLH"):
        candidates += [base / f"SMPLH_{g.upper()}.pkl", base / f"SMPLH_{g.upper()}.npz", base / g / "model.npz"]
    for c in candidates:
        if c.is_file():
            return c
    return None


def model_folder(option: Path | None) -> Path | None:
    """``--body-models`` if given, else ``$REPHO_BODY_MODELS`` if set, else None."""
    if option is not None:
        return Path(option)
    env = os.environ.get(ENV_VAR)
    return Path(env) if env else None


def load_body_model(gender: str, folder: Path | None) -> BodyModel | None:
    """Load the SMPL-H model of ``gender`` from ``folder`` (or the env var); None when no folder is set.

    Raises RephoError when a folder is set but holds no usable file for this gender.
    """
    folder = model_folder(folder)
    if folder is None:
        return None
    if not folder.is_dir():
        raise input_error(folder, None, f"body model folder not found (--body-models / ${ENV_VAR})")
    path = find_model_file(gender, folder)
    if path is None:
        raise input_error(
            folder, None,
            f"no SMPL-H model for gender {gender!r}: expected SMPLH_{gender.upper()}.pkl or .npz "
            f"(or smplh/ or {gender}/model.npz) in this folder",
        )
    return read_body_model(path, gender)


def read_body_model(path: Path, gender: str) -> BodyModel:
    """Read and check one SMPL-H file, then build the smplx layer; RephoError on any problem.

    Models are cached per (file, modification time, gender): a batch over many sequences reads
    each file once.
    """
    path = Path(path)
    return _read_cached(str(path.resolve()), path.stat().st_mtime_ns, gender)


@functools.lru_cache(maxsize=4)
def _read_cached(path_str: str, mtime_ns: int, gender: str) -> BodyModel:
    path = Path(path_str)
    data = _read_model_dict(path)
    missing = [k for k in REQUIRED_MODEL_KEYS if k not in data]
    if missing:
        raise input_error(path, missing[0], f"missing from the SMPL-H model file; {MERGE_HINT}")
    arrays = {}
    for key in ("v_template", "shapedirs", "J_regressor", "weights", "f", "kintree_table"):
        value = data[key]
        try:
            arrays[key] = np.asarray(value, dtype=np.float64)
        except (TypeError, ValueError):
            raise input_error(path, key, f"is not a numeric array ({type(value).__name__}); {MERGE_HINT}") from None
    nv = arrays["v_template"].shape[0]
    expect = {
        "v_template": (nv, 3), "weights": (nv, NUM_JOINTS), "J_regressor": (NUM_JOINTS, nv),
        "kintree_table": (2, NUM_JOINTS),
    }
    for key, shape in expect.items():
        if arrays[key].shape != shape:
            raise input_error(path, key, f"shape {arrays[key].shape}, expected {shape} (an SMPL-H model has 52 joints)")
    sd = arrays["shapedirs"]
    if sd.ndim != 3 or sd.shape[:2] != (nv, 3) or sd.shape[2] < NUM_BETAS:
        raise input_error(path, "shapedirs", f"shape {sd.shape}, expected ({nv}, 3, >= {NUM_BETAS})")
    layer = _build_layer(path, data, gender)
    return BodyModel(
        path=path, gender=gender, v_template=arrays["v_template"], shapedirs=sd[:, :, :NUM_BETAS],
        j_regressor=arrays["J_regressor"], weights=arrays["weights"],
        faces=arrays["f"].astype(np.int64), layer=layer,
    )


def _read_model_dict(path: Path) -> dict:
    """The model file's arrays by key, read without running code (:mod:`repho.utils.safe_pickle`):
    scipy sparse matrices become dense arrays; chumpy objects (MANO v1.2 files) are reported."""
    what = "SMPL-H model file"
    data = load_npz(path, what) if path.suffix == ".npz" else load_pickle(path, what)
    chumpy = f"holds chumpy objects (a MANO v1.2 download?); {MERGE_HINT}"
    if _is_chumpy(data):
        raise input_error(path, None, chumpy)
    if not isinstance(data, dict):
        raise input_error(path, None, f"holds a {type(data).__name__}, expected a dict of model arrays")
    out = {}
    for key, value in data.items():
        if isinstance(value, np.ndarray) and value.dtype.hasobject and value.ndim == 0:
            value = value.item()
        if _is_chumpy(value):
            raise input_error(path, key, chumpy)
        if isinstance(value, InertSparse):
            try:
                value = value.toarray()
            except ValueError as exc:
                raise input_error(path, key, f"not a readable sparse matrix ({exc})") from None
        out[key] = value
    return out


def _is_chumpy(value: object) -> bool:
    return isinstance(value, Inert) and value.name.startswith("chumpy.")


def _build_layer(path: Path, data: dict, gender: str):
    import smplx
    import torch
    from smplx.utils import Struct

    try:
        with contextlib.redirect_stdout(io.StringIO()):  # smplx prints a note about 10 betas
            return smplx.SMPLH(
                model_path=str(path), data_struct=Struct(**data), use_pca=False, flat_hand_mean=True,
                num_betas=NUM_BETAS, gender=gender, dtype=torch.float32,
            )
    except (ValueError, TypeError, IndexError, RuntimeError, AttributeError) as exc:
        raise input_error(path, None, f"smplx could not build SMPL-H from it ({exc}); {MERGE_HINT}") from None


def require_pose_shapes(path: Path | str, poses: np.ndarray, key: str = "poses") -> np.ndarray:
    """(T, 156) float pose array or RephoError naming the key."""
    arr = np.asarray(poses, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != POSE_DIM:
        raise input_error(path, key, f"shape {arr.shape}, expected (T, {POSE_DIM}) SMPL-H axis-angle")
    return arr


def find_smplx_file(gender: str, folder: Path) -> Path | None:
    """``SMPLX_<GENDER>.npz`` / ``.pkl`` in ``folder`` or its ``smplx/`` sub-folder, or None."""
    g = gender.upper()
    for base in (folder, folder / "smplx", folder / "SMPLX"):
        for ext in ("npz", "pkl"):
            if (base / f"SMPLX_{g}.{ext}").is_file():
                return base / f"SMPLX_{g}.{ext}"
    return None


def smplx_hand_basis(gender: str, folder: Path | None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
    """SMPL-X hand PCA bases and means (left components (K, 45), left mean (45,), right, right mean)
    from the SMPL-X model beside the SMPL-H files, or None when there is none."""
    folder = model_folder(folder)
    path = None if folder is None else find_smplx_file(gender, folder)
    if path is None:
        return None
    data = _read_model_dict(path)
    keys = ("hands_componentsl", "hands_meanl", "hands_componentsr", "hands_meanr")
    for k in keys:
        if k not in data:
            raise input_error(path, k, "missing from the SMPL-X model file")
    out = tuple(np.asarray(data[k], dtype=np.float64) for k in keys)
    if out[0].ndim != 2 or out[0].shape[1] != 45 or out[2].shape != out[0].shape or out[1].shape != (45,):
        raise input_error(path, "hands_componentsl", f"shape {out[0].shape}, expected (K, 45)")
    return out


SMPLX_TO_SMPLH_JOINTS = tuple(range(22)) + tuple(range(25, 55))
"""SMPL-X joints kept for SMPL-H's 52 (drops jaw 22, left eye 23, right eye 24)."""


def smplx_rest_joints(path: Path, betas: np.ndarray) -> np.ndarray:
    """(52, 3) SMPL-H-ordered rest joints of an SMPL-X model file for shape ``betas`` (first 10),
    SMPL canonical frame: J = J_regressor (v_template + shapedirs beta), jaw and eyes dropped."""
    data = _read_model_dict(path)
    for k in ("v_template", "shapedirs", "J_regressor"):
        if k not in data:
            raise input_error(path, k, "missing from the SMPL-X model file")
    reg = np.asarray(data["J_regressor"], dtype=np.float64)
    v = np.asarray(data["v_template"], dtype=np.float64)
    sd = np.asarray(data["shapedirs"], dtype=np.float64)
    if reg.shape != (55, v.shape[0]) or sd.ndim != 3 or sd.shape[:2] != v.shape or sd.shape[2] < NUM_BETAS:
        raise input_error(path, "J_regressor", f"shapes {reg.shape} / {sd.shape} do not form an SMPL-X model "
                                               f"(55 joints, {v.shape[0]} vertices)")
    joints = reg @ (v + np.einsum("vck,k->vc", sd[:, :, :NUM_BETAS], _betas10(betas)))
    return joints[list(SMPLX_TO_SMPLH_JOINTS)]

