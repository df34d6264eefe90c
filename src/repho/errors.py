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
