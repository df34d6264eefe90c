"""Reading the one-tensor ``.pt`` motion files of InterMimic / PhysHOI (shared by their loaders)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from repho.errors import RefusedInput, input_error
from repho.utils.safe_pickle import load_torch


def read_tensor(path: Path) -> np.ndarray:
    """The 2-D float tensor stored in ``path`` as float64 numpy (T, C); RephoError if it is not one."""
    import torch

    obj = load_torch(path)
    if not isinstance(obj, torch.Tensor):
        raise input_error(path, None, f"expected one tensor, got {type(obj).__name__}")
    if obj.ndim != 2 or not obj.is_floating_point():
        raise input_error(path, None, f"expected a 2-D float tensor, got shape {tuple(obj.shape)} {obj.dtype}")
    return obj.detach().to(torch.float64).numpy()


def tensor_columns(path: Path) -> int | None:
    """Number of columns of the 2-D tensor in ``path``, or None if it is not such a file; raises only
    the refusal of a file that would run code (a detector must not call it "not mine")."""
    if path.suffix != ".pt" or not path.is_file():
        return None
    try:
        return int(read_tensor(path).shape[1])
    except RefusedInput:
        raise
    except Exception:
        return None


def check_finite(path: Path, data: np.ndarray, columns: dict[str, slice]) -> None:
    """RephoError naming the column group and frame of the first NaN/Inf."""
    for key, cols in columns.items():
        bad = np.argwhere(~np.isfinite(data[:, cols]))
        if bad.size:
            raise input_error(path, key, f"non-finite value at frame {int(bad[0, 0])}")


def drop_zero_frames(data: np.ndarray, state: slice, warnings: list[str], path: Path) -> np.ndarray:
    """Remove leading frames whose ``state`` columns are all zero, with a warning.

    OMOMO_retarget stores no state in frame 0 (only its contact labels are filled in).
    """
    k = 0
    while k < data.shape[0] and not np.any(data[k, state]):
        k += 1
    if k:
        warnings.append(f"{path}: first {k} frame(s) hold an all-zero state: dropped")
    return data[k:]


def unit_quat_xyzw(path: Path, key: str, q: np.ndarray, warnings: list[str]) -> np.ndarray:
    """(T, 4) xyzw -> (T, 4) normalised xyzw; RephoError for a (near) zero quaternion."""
    norm = np.linalg.norm(q, axis=1)
    bad = np.flatnonzero(norm < 0.5)
    if bad.size:
        raise input_error(path, key, f"frame {int(bad[0])}: quaternion norm {norm[bad[0]]:.3g} is not a rotation")
    dev = np.abs(norm - 1.0).max()
    if dev > 1e-3:
        warnings.append(f"{path}: {key}: quaternions up to {dev:.2g} off unit norm: normalised")
    return q / norm[:, None]


def find_beside(path: Path, relative: str, levels: int = 2) -> Path | None:
    """``relative`` in the clip's folder or up to ``levels`` folders above it, first found."""
    folder = path.resolve().parent
    for _ in range(levels):
        candidate = folder / relative
        if candidate.is_file():
            return candidate
        folder = folder.parent
    return None
