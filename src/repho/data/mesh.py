"""Object meshes: reading a mesh file (trimesh, no processing) and building an icosphere."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from repho.errors import input_error


def load_mesh(path: str | Path, warnings_out: list[str] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Read a triangle mesh exactly as stored (``process=False``: no merging, no re-ordering).

    Returns vertices (V, 3) float64 and faces (F, 3) int64. Raises RephoError for a missing,
    unreadable or empty mesh or a face index out of range. A mesh that is not watertight gets a
    warning (appended to ``warnings_out`` when given, else ``warnings.warn``): distances and convex
    decomposition still work, but inside/outside tests do not.
    """
    import trimesh

    path = Path(path)
    if not path.is_file():
        raise input_error(path, None, "mesh file not found")
    try:
        mesh = trimesh.load(path, process=False, force="mesh")
    except Exception as exc:  # trimesh raises many types for a bad file
        raise input_error(path, None, f"not a readable mesh ({type(exc).__name__}: {exc})") from None
    if not isinstance(mesh, trimesh.Trimesh):
        raise input_error(path, None, "file holds no triangle mesh")
    vertices = np.asarray(mesh.vertices, dtype=np.float64)
    faces = np.asarray(mesh.faces, dtype=np.int64)
    if vertices.ndim != 2 or vertices.shape[0] == 0 or faces.ndim != 2 or faces.shape[0] == 0:
        raise input_error(path, None, "mesh is empty (no vertices or no faces)")
    if faces.shape[1] != 3:
        raise input_error(path, "faces", f"expected triangles, got {faces.shape[1]} indices per face")
    if not np.all(np.isfinite(vertices)):
        raise input_error(path, "vertices", "non-finite coordinates")
    if faces.min() < 0 or faces.max() >= vertices.shape[0]:
        raise input_error(path, "faces", f"face index out of range [0, {vertices.shape[0]})")
    if not mesh.is_watertight:
        message = f"{path}: mesh is not watertight (no inside/outside test; distances still work)"
        if warnings_out is None:
            warnings.warn(message, stacklevel=2)
        else:
            warnings_out.append(message)
    return vertices, faces


def icosphere(radius: float, subdivisions: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (V, 3) float64 and faces (F, 3) int64 of a sphere of ``radius`` centred at 0.

    ``subdivisions=3`` gives 642 vertices and 1280 faces (max deviation from the true sphere
    about 0.3 % of the radius).
    """
    import trimesh

    if not (np.isfinite(radius) and radius > 0):
        raise ValueError(f"radius must be positive, got {radius}")
    mesh = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius)
    return np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int64)
