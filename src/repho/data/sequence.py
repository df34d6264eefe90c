"""HOISequence: the one in-memory human-object interaction type, and its native ``.npz`` file.

Conventions: world z-up, gravity -z, ground z = 0, metres, seconds, radians. The human is an SMPL-H
skeleton (52 joints, :mod:`repho.data.skeleton`); its rest pose has all joint frames aligned with
the world (see :mod:`repho.data.kinematics`).

Native file (schema ``repho.hoi/1``): an uncompressed ``.npz`` holding exactly the fields below
plus ``schema``; the optional fields ``betas``, ``gender``, ``contact``, ``valid``, ``simulated``
and ``simulated_contact`` are omitted when absent (files written before the last two existed load
unchanged). ``save`` then ``load`` round-trips bit-exactly (dtypes are kept).
"""

from __future__ import annotations

import dataclasses
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from repho.data.rest_pose import upright_problem
from repho.data.skeleton import JOINT_NAMES, NUM_JOINTS, PARENTS
from repho.errors import RephoError, input_error
from repho.utils.atomic import atomic_path

SCHEMA = "repho.hoi/1"
"""Schema string stored in every native file."""

ORTHONORMAL_TOL = 1e-4
"""Largest |R^T R - I| entry accepted for an object rotation matrix."""

REQUIRED_KEYS = (
    "fps", "joint_names", "parents", "skeleton_offsets", "root_pos", "joint_rot", "object_name",
    "object_pos", "object_rot", "object_vertices", "object_faces",
)
OPTIONAL_KEYS = ("betas", "gender", "contact", "valid", "simulated", "simulated_contact")
PER_FRAME_FLAGS = ("contact", "valid", "simulated", "simulated_contact")
"""Optional per-frame boolean fields (first axis T)."""


@dataclass(frozen=True, eq=False)
class HOISequence:
    """A human-object interaction sequence of T frames.

    Arrays are numpy; shapes are given with T = frames, V = object vertices, F = object faces.
    Construction validates every field and raises :class:`repho.errors.RephoError` on a problem.
    """

    fps: float
    """Frames per second (> 0)."""
    skeleton_offsets: np.ndarray
    """(52, 3) rest-pose offset of each joint from its parent, metres, world axes (row 0 = 0); the
    rest pose must stand upright along +z (:func:`repho.data.rest_pose.upright_problem`)."""
    root_pos: np.ndarray
    """(T, 3) pelvis joint position in world."""
    joint_rot: np.ndarray
    """(T, 52, 3) local axis-angle per joint; index 0 = root orientation in world."""
    object_name: str
    """Object name (e.g. ``largebox``)."""
    object_pos: np.ndarray
    """(T, 3) object frame origin in world."""
    object_rot: np.ndarray
    """(T, 3, 3) world-from-object rotation matrices."""
    object_vertices: np.ndarray
    """(V, 3) object mesh vertices in the object frame."""
    object_faces: np.ndarray
    """(F, 3) integer triangle indices into ``object_vertices``."""
    betas: np.ndarray | None = None
    """(B,) SMPL-H shape coefficients when known."""
    gender: str | None = None
    """``male``, ``female`` or ``neutral`` when known."""
    contact: np.ndarray | None = None
    """(T, 2) bool reference hand contact (left, right) when known."""
    valid: np.ndarray | None = None
    """(T,) bool, False on frames without a reconstruction (filled by interpolation)."""
    simulated: np.ndarray | None = None
    """(T,) bool on a run's output: True on frames produced by simulation, False on kinematic
    fallback frames (the evaluator counts those as failures); None: not a simulated result, every
    frame counts as produced."""
    simulated_contact: np.ndarray | None = None
    """(T, 2) bool hand contact (left, right) measured by the simulation's hand force sensors on a
    run's output (S.6 rule (ii) uses it); only together with ``simulated``."""
    joint_names: tuple[str, ...] = JOINT_NAMES
    """(52,) SMPL-H joint names (must equal :data:`repho.data.skeleton.JOINT_NAMES`)."""
    parents: tuple[int, ...] = PARENTS
    """(52,) parent indices (must equal :data:`repho.data.skeleton.PARENTS`)."""
    source: str | None = dataclasses.field(default=None, compare=False)
    """Where the sequence came from, used in error messages; not stored in the file."""

    def __post_init__(self) -> None:
        validate(self)

    @property
    def num_frames(self) -> int:
        """T."""
        return int(self.root_pos.shape[0])

    @property
    def duration(self) -> float:
        """Seconds from the first to the last frame."""
        return (self.num_frames - 1) / self.fps

    def replace(self, **changes) -> HOISequence:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def slice(self, start: int, stop: int) -> HOISequence:
        """Frames ``start:stop`` as a new sequence."""
        per_frame = {k: getattr(self, k) for k in ("root_pos", "joint_rot", "object_pos", "object_rot")}
        changes = {k: v[start:stop] for k, v in per_frame.items()}
        for k in PER_FRAME_FLAGS:
            v = getattr(self, k)
            if v is not None:
                changes[k] = v[start:stop]
        return self.replace(**changes)

    def joint_positions(self) -> np.ndarray:
        """(T, 52, 3) world joint positions by forward kinematics."""
        from repho.data.kinematics import forward_kinematics

        return forward_kinematics(self.root_pos, self.joint_rot, self.skeleton_offsets)[0]

    def object_vertices_world(self, frames: np.ndarray | slice | None = None) -> np.ndarray:
        """(T, V, 3) object vertices in world for the given frames (all by default)."""
        sel = slice(None) if frames is None else frames
        return np.einsum("tij,vj->tvi", self.object_rot[sel], self.object_vertices) + self.object_pos[sel, None]


def _fail(seq_or_path, key: str, problem: str) -> RephoError:
    where = seq_or_path.source if isinstance(seq_or_path, HOISequence) else seq_or_path
    return input_error(where or "<sequence>", key, problem)


def validate(seq: HOISequence) -> None:
    """Check shapes, frame counts, finiteness, an upright rest pose, rotations and the mesh; raise
    RephoError on a problem."""
    if tuple(seq.joint_names) != JOINT_NAMES:
        raise _fail(seq, "joint_names", "must be the 52 SMPL-H joint names in SMPL-H order")
    if tuple(int(p) for p in seq.parents) != PARENTS:
        raise _fail(seq, "parents", "must be the SMPL-H parent table")
    if not (np.isfinite(seq.fps) and seq.fps > 0):
        raise _fail(seq, "fps", f"must be a positive number, got {seq.fps}")
    t = None
    shapes = {
        "skeleton_offsets": (NUM_JOINTS, 3),
        "root_pos": ("T", 3),
        "joint_rot": ("T", NUM_JOINTS, 3),
        "object_pos": ("T", 3),
        "object_rot": ("T", 3, 3),
        "object_vertices": ("V", 3),
        "object_faces": ("F", 3),
        "contact": ("T", 2),
        "valid": ("T",),
        "simulated": ("T",),
        "simulated_contact": ("T", 2),
        "betas": ("B",),
    }
    for key, want in shapes.items():
        arr = getattr(seq, key)
        if arr is None:
            if key in OPTIONAL_KEYS:
                continue
            raise _fail(seq, key, "missing")
        if not isinstance(arr, np.ndarray):
            raise _fail(seq, key, f"must be a numpy array, got {type(arr).__name__}")
        if arr.ndim != len(want) or any(isinstance(w, int) and w != s for w, s in zip(want, arr.shape)):
            shown = tuple(w if isinstance(w, int) else w for w in want)
            raise _fail(seq, key, f"shape {arr.shape}, expected {shown}")
        if want[0] == "T":
            if t is None:
                t = arr.shape[0]
            elif arr.shape[0] != t:
                raise _fail(seq, key, f"has {arr.shape[0]} frames but root_pos has {t}")
        if arr.dtype.kind == "f" and not np.all(np.isfinite(arr)):
            bad = np.argwhere(~np.isfinite(arr))[0]
            raise _fail(seq, key, f"non-finite value at index {tuple(int(i) for i in bad)}")
    if t is None or t < 2:
        raise _fail(seq, "root_pos", f"needs at least 2 frames, got {t}")
    upright = upright_problem(seq.skeleton_offsets)
    if upright is not None:
        raise _fail(seq, "skeleton_offsets", upright)
    for key in PER_FRAME_FLAGS:
        arr = getattr(seq, key)
        if arr is not None and arr.dtype != np.bool_:
            raise _fail(seq, key, f"must be boolean, got {arr.dtype}")
    if seq.simulated_contact is not None and seq.simulated is None:
        raise _fail(seq, "simulated_contact", "given without simulated: give the simulated-frame mask too")
    if seq.object_faces.dtype.kind not in "iu":
        raise _fail(seq, "object_faces", f"must be integer, got {seq.object_faces.dtype}")
    nv = seq.object_vertices.shape[0]
    if nv == 0 or seq.object_faces.shape[0] == 0:
        raise _fail(seq, "object_vertices", "object mesh is empty")
    if seq.object_faces.min() < 0 or seq.object_faces.max() >= nv:
        raise _fail(seq, "object_faces", f"face index out of range [0, {nv})")
    r = seq.object_rot
    err = np.abs(np.swapaxes(r, -1, -2) @ r - np.eye(3)).max(axis=(-1, -2))
    det = np.linalg.det(r)
    bad = np.flatnonzero((err > ORTHONORMAL_TOL) | (det <= 0))
    if bad.size:
        raise _fail(seq, "object_rot", f"frame {int(bad[0])} is not a rotation matrix (|RtR-I|={err[bad[0]]:.2g})")
    if not isinstance(seq.object_name, str) or not seq.object_name:
        raise _fail(seq, "object_name", "must be a non-empty string")
    if seq.gender is not None and seq.gender not in ("male", "female", "neutral"):
        raise _fail(seq, "gender", f"must be male, female or neutral, got {seq.gender!r}")


def save(seq: HOISequence, path: str | Path) -> Path:
    """Write the native ``.npz`` atomically (temporary name, then rename). Returns the path."""
    path = Path(path)
    if path.suffix != ".npz":
        raise input_error(path, None, "native HOI files must end in .npz")
    arrays: dict[str, np.ndarray] = {
        "schema": np.array(SCHEMA),
        "fps": np.array(seq.fps),
        "joint_names": np.array(seq.joint_names),
        "parents": np.array(seq.parents, dtype=np.int64),
        "object_name": np.array(seq.object_name),
    }
    for key in ("skeleton_offsets", "root_pos", "joint_rot", "object_pos", "object_rot",
                "object_vertices", "object_faces", "betas") + PER_FRAME_FLAGS:
        value = getattr(seq, key)
        if value is not None:
            arrays[key] = value
    if seq.gender is not None:
        arrays["gender"] = np.array(seq.gender)
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            np.savez(fh, **arrays)
    return path


def load(path: str | Path) -> HOISequence:
    """Read and validate a native ``.npz``; a bad file raises RephoError naming file, key and problem."""
    path = Path(path)
    if not path.is_file():
        raise input_error(path, None, "file not found")
    try:
        with np.load(path, allow_pickle=False) as npz:
            data = {k: npz[k] for k in npz.files}
    except (zipfile.BadZipFile, ValueError, OSError, EOFError) as exc:
        raise input_error(path, None, f"not a readable .npz file ({exc})") from None
    if "schema" not in data:
        raise input_error(path, "schema", "missing: not a repho native file")
    schema = str(data.pop("schema"))
    if schema != SCHEMA:
        raise input_error(path, "schema", f"unknown schema {schema!r}, expected {SCHEMA!r}")
    missing = [k for k in REQUIRED_KEYS if k not in data]
    if missing:
        raise input_error(path, missing[0], "missing")
    extra = sorted(set(data) - set(REQUIRED_KEYS) - set(OPTIONAL_KEYS))
    if extra:
        raise input_error(path, extra[0], "unexpected key")
    scalars = {}
    for key in ("fps", "object_name", "gender"):
        if key in data:
            if data[key].shape != ():
                raise input_error(path, key, f"must be a scalar, got shape {data[key].shape}")
            scalars[key] = data.pop(key).item()
    if not isinstance(scalars["fps"], (int, float)):
        raise input_error(path, "fps", "must be a number")
    names = tuple(str(n) for n in data.pop("joint_names"))
    parents = tuple(int(p) for p in data.pop("parents"))
    return HOISequence(
        fps=scalars["fps"],
        object_name=str(scalars["object_name"]),
        gender=scalars.get("gender"),
        joint_names=names,
        parents=parents,
        source=str(path),
        **data,
    )
