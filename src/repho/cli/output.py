"""Printing helpers shared by CLI commands (human text or ``--json``)."""

from __future__ import annotations

import json
import sys
from typing import Any


def emit(payload: dict[str, Any], as_json: bool, lines: list[str] | None = None) -> None:
    """Print ``payload`` as JSON, or ``lines`` (default: ``key: value`` per entry) as text."""
    if as_json:
        json.dump(payload, sys.stdout, indent=2, default=_default)
        sys.stdout.write("\n")
        return
    for line in lines if lines is not None else [f"{k}: {v}" for k, v in payload.items()]:
        print(line)


def _default(obj: Any) -> Any:
    import numpy as np

    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    return str(obj)
