"""Flat dictionaries of named arrays: the form of repho's data-only ``.npz`` checkpoints.

Nested state is kept as ``"<part>/<sub>/<name>"`` keys; scalars, strings and small records are
0-d arrays, records as JSON text (:func:`json_array`). Such a file loads with
``np.load(allow_pickle=False)``: it holds no Python objects.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from repho.errors import input_error


def prefixed(prefix: str, arrays: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """``arrays`` with every key under ``prefix/``."""
    return {f"{prefix}/{key}": value for key, value in arrays.items()}


def section(arrays: Mapping[str, np.ndarray], prefix: str) -> dict[str, np.ndarray]:
    """The entries under ``prefix/``, the prefix stripped (inverse of :func:`prefixed`)."""
    head = prefix + "/"
    return {key[len(head):]: value for key, value in arrays.items() if key.startswith(head)}


def need(arrays: Mapping[str, np.ndarray], key: str, where: str | Path) -> np.ndarray:
    """``arrays[key]``; a missing key raises RephoError ``<where>: <key>: missing``."""
    if key not in arrays:
        raise input_error(where, key, "missing")
    return arrays[key]


def json_array(record: Any) -> np.ndarray:
    """A JSON-serialisable record as a 0-d string array."""
    return np.array(json.dumps(record))


def from_json_array(arrays: Mapping[str, np.ndarray], key: str, where: str | Path) -> Any:
    """Inverse of :func:`json_array` for ``arrays[key]``; bad JSON raises RephoError."""
    try:
        return json.loads(str(need(arrays, key, where)))
    except json.JSONDecodeError as exc:
        raise input_error(where, key, f"not JSON ({exc})") from None
