"""The one exception type for errors a user can cause (bad file, missing model, wrong option).

The CLI catches :class:`RephoError`, prints its message on one line and exits non-zero; anything
else is a bug in repho and keeps its traceback.
"""

from __future__ import annotations

from pathlib import Path


class RephoError(Exception):
    """A user-facing error. The message names the file, the field and, where known, the fix."""


def input_error(path: str | Path | None, key: str | None, problem: str) -> RephoError:
    """Build the standard message ``<file>: <key>: <problem>`` (parts that are None are left out)."""
    parts = [str(p) for p in (path, key) if p is not None]
    return RephoError(": ".join(parts + [problem]))


class RefusedInput(RephoError):
    """A file that would run code when read: a pickle naming a global outside repho's allow-list
    (:mod:`repho.utils.safe_pickle`). Format detectors let it through instead of answering "not mine"."""


def refused(path: str | Path, global_name: str) -> RefusedInput:
    """The one-line refusal ``<file>: refused: it would import <module>.<name> (...)``."""
    return RefusedInput(f"{path}: refused: it would import {global_name} (a file repho reads may hold data only)")
