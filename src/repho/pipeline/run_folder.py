"""A run folder: resolved config, provenance, tensorboard logs, checkpoints and the result.

Layout::

    DIR/config.json        resolved RunConfig (repho.presets.to_json)
    DIR/run.json           git commit, command line, input, start time(s) of the run and its resumes
    DIR/tb/                tensorboard event files
    DIR/checkpoints/       epoch_NNNNN.pt (policy only) every rl.checkpoint_every epochs, last.pt (full, resumable);
                           search.npz on the sampling tracker (resumable, after every epoch)
    DIR/result.json        the end-of-training evaluation
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from repho.errors import input_error
from repho.presets import RunConfig, from_json, to_json
from repho.utils.atomic import write_text_atomic


@dataclass(frozen=True)
class RunFolder:
    """Paths inside one run folder."""

    root: Path
    """The folder (``--out``)."""

    @property
    def config_path(self) -> Path:
        """Resolved config JSON."""
        return self.root / "config.json"

    @property
    def meta_path(self) -> Path:
        """Provenance JSON."""
        return self.root / "run.json"

    @property
    def tensorboard_dir(self) -> Path:
        """Tensorboard log directory."""
        return self.root / "tb"

    @property
    def checkpoint_dir(self) -> Path:
        """Checkpoint directory."""
        return self.root / "checkpoints"

    @property
    def last_checkpoint(self) -> Path:
        """The most recent checkpoint (written every period, at the end and on Ctrl-C)."""
        return self.checkpoint_dir / "last.pt"

    @property
    def search_checkpoint(self) -> Path:
        """The resumable checkpoint of ``repho recover --tracker sampling`` (after every epoch)."""
        return self.checkpoint_dir / "search.npz"

    @property
    def result_path(self) -> Path:
        """End-of-training evaluation JSON."""
        return self.root / "result.json"

    def epoch_checkpoint(self, epoch: int) -> Path:
        """Periodic checkpoint after ``epoch`` epochs."""
        return self.checkpoint_dir / f"epoch_{epoch:05d}.pt"


def create(root: Path, cfg: RunConfig, input_path: Path) -> RunFolder:
    """Start a new run folder; refuses a folder that already holds a run."""
    folder = RunFolder(Path(root))
    if folder.config_path.exists():
        raise input_error(folder.root, None, "already holds a run; pass --resume to continue it or choose another --out")
    folder.root.mkdir(parents=True, exist_ok=True)
    store_config(folder, cfg)
    meta = {"git_commit": git_commit(), "input": str(input_path), "starts": [_start_record()]}
    write_text_atomic(folder.meta_path, json.dumps(meta, indent=2) + "\n")
    return folder


def store_config(folder: RunFolder, cfg: RunConfig) -> RunConfig:
    """Write ``cfg`` as the folder's config.json (atomically); returns it."""
    write_text_atomic(folder.config_path, to_json(cfg))
    return cfg


def reopen(root: Path, checkpoint: str | None = "checkpoints/last.pt") -> tuple[RunFolder, RunConfig]:
    """Open an existing run folder for ``--resume``: its stored config and a new start record.
    ``checkpoint`` (relative to the folder) is the file the resume continues from (None: the caller
    decides what a missing one means)."""
    folder, cfg = stored_run(root)
    if checkpoint is not None and not (folder.root / checkpoint).is_file():
        raise input_error(folder.root, checkpoint, "no checkpoint to resume from (missing)")
    meta = read_meta(folder)
    meta["starts"].append(_start_record())
    write_text_atomic(folder.meta_path, json.dumps(meta, indent=2) + "\n")
    return folder, cfg


def stored_run(root: Path) -> tuple[RunFolder, RunConfig]:
    """An existing run folder and its stored config (nothing written)."""
    folder = RunFolder(Path(root))
    if not folder.config_path.is_file():
        raise input_error(folder.root, "config.json", "no run to resume here (missing)")
    return folder, from_json(folder.config_path.read_text(), str(folder.config_path))


def read_meta(folder: RunFolder) -> dict[str, Any]:
    """The provenance record."""
    try:
        return json.loads(folder.meta_path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise input_error(folder.meta_path, None, f"unreadable run record ({exc})") from exc


def write_result(folder: RunFolder, result: dict[str, Any]) -> None:
    """Write ``result.json`` atomically."""
    write_text_atomic(folder.result_path, json.dumps(result, indent=2) + "\n")


def git_commit() -> str:
    """Commit of the repho source tree, with ``-dirty`` when it has local changes; ``unknown`` outside git."""
    src = Path(__file__).resolve().parent
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=src, capture_output=True, text=True, timeout=10)
        if head.returncode != 0:
            return "unknown (not a git checkout)"
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=src,
                               capture_output=True, text=True, timeout=10)
        return head.stdout.strip() + ("-dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.TimeoutExpired):
        return "unknown (git not available)"


def _start_record() -> dict[str, Any]:
    return {"command": sys.argv, "time_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}

