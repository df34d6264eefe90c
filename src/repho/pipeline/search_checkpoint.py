"""The resumable checkpoint of ``repho recover --tracker sampling``: ``checkpoints/search.npz``.

Written atomically after every completed epoch (so Ctrl-C or kill -9 loses only the epoch under
way) with ``np.savez``: the recovery's state (:meth:`SearchRecovery.state_arrays`: buffers of both
directions with their states, samplers, the start-sampling RNG, the epoch count, and the tracker's
targets, contact tables, target versions and still-valid rollout cache) under ``recovery/``, and
one JSON record ``meta``: the schema, the fingerprints of the run's input and config, the wall
time already spent, the budget, the last epoch's duration and the epoch log. It holds no Python
objects and is read with ``allow_pickle=False``.

A checkpoint belongs to one run: :func:`run_fingerprint` hashes the tracked sequence (every array
of the input at the control rate) and the resolved config but ``search_recovery.max_epochs`` (which
``--epochs`` may change on a resume); :func:`load_search_checkpoint` refuses another's.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from repho.data.sequence import HOISequence
from repho.errors import input_error
from repho.presets import RunConfig, to_json
from repho.recovery.search_recovery import SearchRecovery
from repho.utils.array_dict import from_json_array, json_array, prefixed, section
from repho.utils.atomic import atomic_path

SCHEMA = "repho.search_recovery/1"
"""Schema string of the checkpoint's ``meta`` record."""


@dataclass(frozen=True)
class Fingerprint:
    """What a checkpoint must have been written for."""

    input: str
    """SHA-256 of the tracked sequence's arrays."""
    config: str
    """SHA-256 of the resolved config, ``search_recovery.max_epochs`` left out."""


@dataclass
class RunProgress:
    """What the run keeps besides the recovery's state."""

    elapsed_s: float
    """Wall time of the run so far, setup and every completed epoch (a lost epoch not counted)."""
    budget_s: float
    """The run's total wall budget."""
    last_epoch_s: float
    """Duration of the last completed epoch (the budget rule of pipeline/recover_search.py)."""
    log: list[dict[str, Any]]
    """recovery_log.json's entries of the completed epochs."""


@dataclass(frozen=True, eq=False)
class SearchCheckpoint:
    """A loaded checkpoint."""

    epoch: int
    """Epochs completed."""
    progress: RunProgress
    """The run's progress at that epoch."""
    arrays: dict[str, np.ndarray]
    """The recovery's state (:meth:`SearchRecovery.load_state_arrays` takes it)."""


def run_fingerprint(seq: HOISequence, cfg: RunConfig) -> Fingerprint:
    """The fingerprint of a run on ``seq`` (the sequence as tracked) with ``cfg``."""
    h = hashlib.sha256()
    for f in dataclasses.fields(seq):
        value = getattr(seq, f.name)
        if isinstance(value, np.ndarray):
            h.update(f"{f.name}{value.dtype}{value.shape}".encode())
            h.update(np.ascontiguousarray(value).tobytes())
        elif f.compare:
            h.update(f"{f.name}={value!r}".encode())
    config = json.loads(to_json(cfg))
    del config["search_recovery"]["max_epochs"]
    return Fingerprint(input=h.hexdigest(),
                       config=hashlib.sha256(json.dumps(config, sort_keys=True).encode()).hexdigest())


def save_search_checkpoint(path: Path, recovery: SearchRecovery, progress: RunProgress,
                           fingerprint: Fingerprint) -> int:
    """Write the checkpoint after the recovery's last completed epoch atomically; returns its size
    in bytes."""
    meta = {"schema": SCHEMA, "epoch": recovery.epoch, "fingerprint": dataclasses.asdict(fingerprint),
            "progress": dataclasses.asdict(progress)}
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            np.savez(fh, meta=json_array(meta), **prefixed("recovery", recovery.state_arrays()))
    return Path(path).stat().st_size


def load_search_checkpoint(path: Path, fingerprint: Fingerprint) -> SearchCheckpoint:
    """Read :func:`save_search_checkpoint`'s file; one written for another input or config, or not
    readable, raises RephoError naming the file."""
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {key: z[key] for key in z.files}
    except (OSError, ValueError, zipfile.BadZipFile) as exc:
        raise input_error(path, None, f"not a readable checkpoint ({exc})") from None
    meta = from_json_array(arrays, "meta", path)
    if not isinstance(meta, dict) or meta.get("schema") != SCHEMA:
        raise input_error(path, "schema", f"expected {SCHEMA!r}")
    stored = Fingerprint(**meta["fingerprint"])
    if stored.input != fingerprint.input:
        raise input_error(path, "fingerprint", "written for another input than this one; resume with the run's "
                                               "input (run.json names it) or start a new run in another --out")
    if stored.config != fingerprint.config:
        raise input_error(path, "fingerprint", "written with another config than the run folder's config.json "
                                               "(edited since?); restore it or start a new run in another --out")
    return SearchCheckpoint(int(meta["epoch"]), RunProgress(**meta["progress"]), section(arrays, "recovery"))
