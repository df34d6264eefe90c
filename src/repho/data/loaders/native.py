"""Loader for repho's own ``.npz`` files (schema ``repho.hoi/1``)."""

from __future__ import annotations

import zipfile
from pathlib import Path

from repho.data.loaders.registry import FormatSpec, Loaded, LoadOptions, register
from repho.data.sequence import load


def _detect(path: Path) -> bool:
    if path.suffix != ".npz" or not path.is_file():
        return False
    try:
        with zipfile.ZipFile(path) as zf:
            return "schema.npy" in zf.namelist()
    except (zipfile.BadZipFile, OSError):
        return False


def _load(path: Path, options: LoadOptions) -> Loaded:
    return Loaded(sequence=load(path), format="native")


register(FormatSpec("native", "repho native .npz (schema repho.hoi/1)", _detect, _load))
