"""Checkpoints: agent (networks, normaliser, both optimisers), runner, epoch and every RNG state.

Written atomically (:func:`repho.utils.atomic.atomic_path`), so an interrupted save never leaves a
half-written file; :func:`load_checkpoint` restores everything a bit-exact resume needs. A checkpoint
holds only data: tensors, numeric numpy arrays, Python containers, numbers and strings (the config
as JSON text). It is read with ``torch.load(weights_only=True)`` plus the numpy array globals
(:func:`numpy_globals`), so a file naming any other global (one built to run code) is refused with
:func:`repho.errors.refused`; checkpoints written by earlier versions of repho hold the same types and
still load.
"""

from __future__ import annotations

import pickle
import random
import re
from pathlib import Path
from typing import Any

import numpy as np
import torch

from repho.errors import input_error, refused
from repho.utils.atomic import atomic_path

FORMAT = "repho.ckpt/1"
"""Format string stored in every checkpoint."""


def rng_state() -> dict[str, Any]:
    """The global torch (CPU and CUDA), numpy and python RNG states."""
    state: dict[str, Any] = {
        "torch": torch.get_rng_state(), "numpy": np.random.get_state(), "python": random.getstate(),
    }
    if torch.cuda.is_available():
        state["cuda"] = torch.cuda.get_rng_state_all()
    return state


def set_rng_state(state: dict[str, Any]) -> None:
    """Restore :func:`rng_state`."""
    torch.set_rng_state(state["torch"])
    np.random.set_state(state["numpy"])
    random.setstate(state["python"])
    if "cuda" in state and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["cuda"])


def save_checkpoint(path: str | Path, agents: dict[str, Any], runners: dict[str, Any], extra: dict[str, Any]) -> None:
    """Write ``{format, agents, runners, rng, extra}`` atomically to ``path``.

    ``agents`` / ``runners`` map a name (``policy``, or ``forward`` / ``backward``) to the objects'
    ``state_dict()``; ``extra`` holds caller data (epoch, config JSON, recovery buffers).
    """
    payload = {"format": FORMAT, "agents": agents, "runners": runners, "rng": rng_state(), "extra": extra}
    with atomic_path(path) as tmp:
        torch.save(payload, tmp)


def load_checkpoint(path: str | Path, restore_rng: bool = True) -> dict[str, Any]:
    """Read a checkpoint written by :func:`save_checkpoint`; ``restore_rng`` sets the global RNGs."""
    path = Path(path)
    if not path.is_file():
        raise input_error(path, None, "checkpoint file not found")
    try:
        with torch.serialization.safe_globals(numpy_globals()):
            payload = torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as exc:
        named = re.search(r"GLOBAL ([\w.]+)", str(exc))
        if named:
            raise refused(path, named.group(1)) from None
        raise input_error(path, None, f"not a readable checkpoint ({_first_line(exc)})") from None
    except (OSError, RuntimeError, EOFError) as exc:
        raise input_error(path, None, f"not a readable checkpoint ({_first_line(exc)})") from None
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise input_error(path, "format", f"not a {FORMAT} checkpoint")
    if restore_rng:
        set_rng_state(payload["rng"])
    return payload


def numpy_globals() -> list[Any]:
    """What numeric numpy arrays and scalars (runner states, recovery buffers, numpy's RNG state)
    need from a weights-only load: the array and scalar rebuilders, ``ndarray``, ``dtype`` and the
    numeric dtype classes. Object arrays stay refused."""
    try:
        from numpy._core import multiarray
    except ImportError:  # NumPy 1
        from numpy.core import multiarray
    dtypes = [type(np.dtype(code)) for code in "?bhilqBHILQefdFD"]
    return [multiarray._reconstruct, multiarray.scalar, np.ndarray, np.dtype, *dtypes]


def _first_line(exc: BaseException) -> str:
    return next((line for line in str(exc).splitlines() if line.strip()), type(exc).__name__)
