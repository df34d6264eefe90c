"""The format registry: every loader registers a name, a detector and a load function.

``load_sequence(path)`` picks the format by asking each detector (or takes ``fmt``), loads, and
returns a :class:`Loaded` with the sequence, the format name and the warnings to show the user.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from repho.data.sequence import HOISequence
from repho.errors import RephoError, input_error

LOADER_MODULES = (
    "repho.data.loaders.native",
    "repho.data.loaders.interact",
    "repho.data.loaders.physhoi",
    "repho.data.loaders.intercap",
    "repho.data.loaders.intertrack",
    "repho.data.loaders.vistracker",
    "repho.data.loaders.behave",
)
"""Modules imported on first use; each calls :func:`register` at import."""


@dataclass(frozen=True)
class LoadOptions:
    """Options a user may give any loader (formats ignore those that do not apply)."""

    object_mesh: Path | None = None
    """Mesh file that supplies or overrides the object mesh (``--object-mesh``)."""
    humanoid_xml: Path | None = None
    """Humanoid MJCF giving skeleton offsets for InterAct/PhysHOI files (default: found beside the data)."""
    body_models: Path | None = None
    """Folder with SMPL-H model files (``--body-models`` or ``REPHO_BODY_MODELS``)."""
    up_axis: str | None = None
    """Override of the estimated up axis for camera-frame inputs, e.g. ``-y``."""
    ground_height: float | None = None
    """Override of the estimated ground height along the up axis (metres, input frame)."""


@dataclass
class Loaded:
    """What a loader returns."""

    sequence: HOISequence
    """The validated sequence."""
    format: str
    """Registered format name."""
    warnings: list[str] = field(default_factory=list)
    """Things the user should know (approximate skeleton, filled frames, ...)."""
    object_mesh_source: Path | None = None
    """The mesh file the object mesh was read from, when the loader read one."""


@dataclass(frozen=True)
class FormatSpec:
    """One registered input format."""

    name: str
    """Short name used by ``--format``."""
    description: str
    """One line for ``repho inspect --help`` and the README."""
    detect: Callable[[Path], bool]
    """Cheap check whether a path looks like this format (must not raise, except
    :class:`repho.errors.RefusedInput` for a file that would run code)."""
    load: Callable[[Path, LoadOptions], Loaded]
    """Load the file or folder; raises RephoError on bad input."""


_FORMATS: dict[str, FormatSpec] = {}
_imported = False


def register(spec: FormatSpec) -> None:
    """Add a format (called by loader modules at import)."""
    _FORMATS[spec.name] = spec


def formats() -> dict[str, FormatSpec]:
    """All registered formats by name."""
    global _imported
    if not _imported:
        for mod in LOADER_MODULES:
            importlib.import_module(mod)
        _imported = True
    return dict(_FORMATS)


def load_sequence(path: str | Path, fmt: str | None = None, options: LoadOptions | None = None) -> Loaded:
    """Load any supported input; ``fmt`` forces a format, otherwise it is detected."""
    path = Path(path)
    options = options or LoadOptions()
    known = formats()
    if not path.exists():
        raise input_error(path, None, "not found")
    if fmt is not None:
        if fmt not in known:
            raise RephoError(f"unknown format {fmt!r}; known: {', '.join(sorted(known))}")
        spec = known[fmt]
    else:
        matches = [s for s in known.values() if s.detect(path)]
        if not matches:
            raise input_error(path, None, f"unrecognised input; give --format (one of {', '.join(sorted(known))})")
        spec = matches[0]
    loaded = spec.load(path, options)
    if options.object_mesh is not None and loaded.object_mesh_source != options.object_mesh:
        loaded = _override_mesh(loaded, options.object_mesh)
    return loaded


def _override_mesh(loaded: Loaded, mesh_path: Path) -> Loaded:
    """``--object-mesh`` for any format: replace the object mesh (the object's pose is kept)."""
    from repho.data.mesh import load_mesh

    warnings = list(loaded.warnings)
    vertices, faces = load_mesh(mesh_path, warnings)
    seq = loaded.sequence.replace(object_vertices=vertices, object_faces=faces)
    return Loaded(sequence=seq, format=loaded.format, warnings=warnings, object_mesh_source=mesh_path)
