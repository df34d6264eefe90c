"""The files a finished run leaves for ``repho evaluate`` and ``repho benchmark`` (docs/architecture.md).

Layout inside a run folder (besides ``config.json``, ``run.json``, ... of :mod:`repho.pipeline.run_folder`)::

    DIR/result.npz          the run's output sequence (native repho.hoi/1; simulated frames,
                            kinematic fallback where the physics failed), with its per-frame
                            ``simulated`` (T,) and ``simulated_contact`` (T, 2) flags, so the
                            file alone is scored like the folder (``repho evaluate result.npz``)
    DIR/result_frames.npz   the same flags as ``simulated`` and ``hand_contact``; run folders
                            written before result.npz carried them have only this file
    DIR/input.npz           the kinematic input the run tracked (native), the S.6 reference

A pipeline that finishes a run calls :func:`write_run_result`; the evaluator calls :func:`read_run_result`.
"""

from __future__ import annotations

import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from repho.data.sequence import HOISequence, load, save
from repho.errors import input_error
from repho.utils.atomic import atomic_path

RESULT_NPZ = "result.npz"
"""Output sequence of a run."""
FRAMES_NPZ = "result_frames.npz"
"""Per-frame ``simulated`` and ``hand_contact`` of the output."""
INPUT_NPZ = "input.npz"
"""The kinematic input of the run."""


@dataclass(frozen=True)
class RunResult:
    """A finished run as the evaluator sees it."""

    output: HOISequence
    """The output sequence (T frames)."""
    input: HOISequence
    """The kinematic input the run tracked (the S.6 reference)."""
    simulated: np.ndarray | None
    """(T,) bool frames produced by simulation (False: kinematic fallback); None when unknown."""
    hand_contact: np.ndarray | None
    """(T, 2) bool simulated hand contact (left, right) from the force sensors; None when unknown."""


def is_run_folder(path: Path) -> bool:
    """Whether ``path`` is a folder holding a finished run's result."""
    return path.is_dir() and (path / RESULT_NPZ).is_file()


def write_run_result(root: Path, output: HOISequence, kinematic_input: HOISequence,
                     simulated: np.ndarray | None, hand_contact: np.ndarray | None) -> None:
    """Write result.npz, result_frames.npz and input.npz into the run folder ``root`` (atomically).

    ``simulated`` and ``hand_contact`` are both given (a simulated run: stored in result.npz as
    ``simulated`` / ``simulated_contact`` and in result_frames.npz) or both None (a kinematic output:
    no result_frames.npz and no flags in result.npz, whatever ``output`` carried; every frame counts
    as produced, contact is judged geometrically). result.npz is written last, so its presence marks
    the run finished.
    """
    root = Path(root)
    if simulated is None or hand_contact is None:
        if simulated is not None or hand_contact is not None:
            raise ValueError("give both simulated and hand_contact, or neither")
        save(kinematic_input, root / INPUT_NPZ)
        save(output.replace(simulated=None, simulated_contact=None), root / RESULT_NPZ)
        return
    t = output.num_frames
    simulated = np.asarray(simulated, dtype=bool)
    hand_contact = np.asarray(hand_contact, dtype=bool)
    if simulated.shape != (t,) or hand_contact.shape != (t, 2):
        raise ValueError(f"simulated {simulated.shape} / hand_contact {hand_contact.shape} do not match T={t}")
    save(kinematic_input, root / INPUT_NPZ)
    with atomic_path(root / FRAMES_NPZ) as tmp:
        with open(tmp, "wb") as fh:
            np.savez(fh, simulated=simulated, hand_contact=hand_contact)
    save(output.replace(simulated=simulated, simulated_contact=hand_contact), root / RESULT_NPZ)


def read_run_result(root: Path) -> RunResult:
    """Read a finished run; a missing or bad file raises RephoError naming it.

    The simulated-frame mask and hand contact come from result.npz's own flags, else (an older run
    folder) from result_frames.npz, else they are None (a kinematic output)."""
    root = Path(root)
    for name in (RESULT_NPZ, INPUT_NPZ):
        if not (root / name).is_file():
            raise input_error(root / name, None, "missing: not a finished run folder")
    output, kin = load(root / RESULT_NPZ), load(root / INPUT_NPZ)
    simulated, hand_contact = output.simulated, output.simulated_contact
    frames = root / FRAMES_NPZ
    if simulated is None and frames.is_file():
        try:
            with np.load(frames, allow_pickle=False) as npz:
                simulated, hand_contact = npz["simulated"].astype(bool), npz["hand_contact"].astype(bool)
        except (KeyError, zipfile.BadZipFile, ValueError, OSError) as exc:
            raise input_error(frames, None, f"unreadable ({exc})") from None
        t = output.num_frames
        if simulated.shape != (t,) or hand_contact.shape != (t, 2):
            raise input_error(frames, "simulated", f"shapes {simulated.shape}, {hand_contact.shape} do not match "
                                                   f"{t} frames of {RESULT_NPZ}")
    return RunResult(output=output, input=kin, simulated=simulated, hand_contact=hand_contact)
