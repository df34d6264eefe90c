"""Checkpoints: agent (networks, normaliser, both optimisers), runner, epoch and every RNG state.

Written atomically (:func:`repho.utils.atomic.atomic_path`), so an interrupted save never leaves a
half-written file; :func:`load_checkpoint` restores everything a bit-exact resume needs.
"""

from __future__ import annotations

import pickle
import random
from pathlib import Path
from typing import Any

import numpy as np
import torch

from repho.errors import input_error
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
        payload = torch.load(path, map_location="cpu", weights_only=False)
    except (OSError, RuntimeError, EOFError, pickle.UnpicklingError) as exc:
        raise input_error(path, None, f"not a readable checkpoint ({exc})") from exc
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise input_error(path, "format", f"not a {FORMAT} checkpoint")
    if restore_rng:
        set_rng_state(payload["rng"])
    return payload
