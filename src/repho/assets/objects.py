"""The object's collision geometry from its mesh: a primitive, one convex mesh, or CoACD hulls.

- A box or a sphere (a mesh equal to its oriented bounding box, or whose vertices all lie on one
  sphere) becomes a MuJoCo ``box`` / ``sphere`` geom: exact and fastest to collide.
- Any other convex mesh passes through unchanged as one mesh geom (no decomposition).
- A non-convex mesh is split by CoACD into at most ``max_convex_hulls`` hulls (Table S.1: 64).

Hull meshes are written once as STL files into a cache folder keyed by a hash of the mesh and the
CoACD parameters (default ``~/.cache/repho/hulls``; ``$REPHO_CACHE/hulls`` when REPHO_CACHE is set),
so the second build of the same object costs only a file check.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import tempfile
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import trimesh

from repho.assets.config import CoacdConfig, SceneConfig
from repho.errors import RephoError

CACHE_ENV = "REPHO_CACHE"
"""Environment variable naming repho's cache root (hulls go to ``<root>/hulls``)."""
CACHE_VERSION = "repho-hulls/1"
"""Mixed into the hash: bump it when the way hulls are made changes."""
PRIMITIVE_TOL = 1e-3
"""Relative tolerance for recognising a box (volume vs. its bounding box) or a sphere (radii)."""
CONVEX_TOL = 1e-3
"""Relative volume difference under which a closed mesh counts as convex."""
MIN_SPHERE_VERTICES = 20
"""Fewest vertices for a mesh to be recognised as a tessellated sphere."""


@dataclass(frozen=True)
class ObjectGeometry:
    """Collision geometry of the object, in the object frame."""

    kind: str
    """``box``, ``sphere``, ``convex`` (one mesh, passed through) or ``hulls`` (CoACD)."""
    hull_files: tuple[Path, ...]
    """Absolute paths of the STL meshes (one for ``convex``, several for ``hulls``, none otherwise)."""
    size: tuple[float, ...]
    """Primitive size: box half extents or (radius,); empty for meshes."""
    pos: tuple[float, float, float]
    """Primitive centre in the object frame (zeros for meshes: their vertices are in place)."""
    quat: tuple[float, float, float, float]
    """Primitive orientation in the object frame, wxyz."""
    volume: float
    """Volume of the collision geometry, m^3 (the sum over hulls)."""


def hull_cache_dir(cfg: SceneConfig) -> Path:
    """The hull cache folder for this config (see :attr:`SceneConfig.hull_cache_dir`)."""
    if cfg.hull_cache_dir is not None:
        return Path(cfg.hull_cache_dir).expanduser()
    root = os.environ.get(CACHE_ENV)
    base = Path(root).expanduser() if root else Path.home() / ".cache" / "repho"
    return base / "hulls"


def mesh_hash(vertices: np.ndarray, faces: np.ndarray, coacd_cfg: CoacdConfig) -> str:
    """Hex digest identifying a mesh and the decomposition parameters (the cache key)."""
    h = hashlib.sha256(CACHE_VERSION.encode())
    h.update(np.ascontiguousarray(vertices, dtype="<f8").tobytes())
    h.update(np.ascontiguousarray(faces, dtype="<i8").tobytes())
    h.update(json.dumps(asdict(coacd_cfg), sort_keys=True).encode())
    return h.hexdigest()[:32]


def _as_box(mesh: trimesh.Trimesh) -> ObjectGeometry | None:
    aabb = mesh.bounding_box
    if abs(aabb.volume - mesh.volume) <= PRIMITIVE_TOL * aabb.volume:  # axis-aligned: no rotation
        lo, hi = mesh.bounds
        return ObjectGeometry("box", (), tuple(float(e) for e in (hi - lo) / 2),
                              tuple(float(c) for c in (hi + lo) / 2), (1.0, 0.0, 0.0, 0.0), float(aabb.volume))
    obb = mesh.bounding_box_oriented
    if abs(obb.volume - mesh.volume) > PRIMITIVE_TOL * obb.volume:
        return None
    transform = np.asarray(obb.primitive.transform)
    quat = trimesh.transformations.quaternion_from_matrix(transform)  # wxyz
    return ObjectGeometry("box", (), tuple(float(e) / 2 for e in obb.primitive.extents),
                          tuple(float(x) for x in transform[:3, 3]), tuple(float(q) for q in quat),
                          float(obb.volume))


def _as_sphere(mesh: trimesh.Trimesh) -> ObjectGeometry | None:
    if len(mesh.vertices) < MIN_SPHERE_VERTICES:
        return None
    centre = 0.5 * (mesh.vertices.min(0) + mesh.vertices.max(0))
    radii = np.linalg.norm(mesh.vertices - centre, axis=1)
    r = float(radii.mean())
    if radii.max() - radii.min() > PRIMITIVE_TOL * r:
        return None
    return ObjectGeometry("sphere", (), (r,), tuple(float(c) for c in centre), (1.0, 0.0, 0.0, 0.0),
                          4.0 / 3.0 * np.pi * r**3)


def _is_convex(mesh: trimesh.Trimesh) -> bool:
    if not mesh.is_watertight or mesh.volume <= 0:
        return False
    hull = mesh.convex_hull.volume
    return abs(hull - mesh.volume) <= CONVEX_TOL * hull


def _write_hulls(folder: Path, hulls: list[trimesh.Trimesh]) -> tuple[Path, ...]:
    """Write hull STLs into ``folder`` atomically (a temporary folder renamed into place)."""
    folder.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{folder.name}.", dir=folder.parent))
    tmp.chmod(0o755)  # mkdtemp makes it private; the cache is ordinary user data
    try:
        for i, hull in enumerate(hulls):
            hull.export(tmp / f"hull_{i:03d}.stl")
        (tmp / "hulls.json").write_text(json.dumps({"count": len(hulls), "version": CACHE_VERSION}))
        try:
            os.replace(tmp, folder)
        except OSError:
            if not (folder / "hulls.json").exists():  # another process won the race only if complete
                raise
    finally:
        if tmp.exists():
            shutil.rmtree(tmp)
    return _cached_hulls(folder)


def _cached_hulls(folder: Path) -> tuple[Path, ...] | None:
    index = folder / "hulls.json"
    if not index.exists():
        return None
    count = json.loads(index.read_text())["count"]
    files = tuple((folder / f"hull_{i:03d}.stl").resolve() for i in range(count))
    return files if all(f.exists() for f in files) else None


def _coacd_hulls(mesh: trimesh.Trimesh, cfg: CoacdConfig) -> list[trimesh.Trimesh]:
    import coacd  # heavy native module: imported only when a decomposition is needed

    coacd.set_log_level("error")
    parts = coacd.run_coacd(
        coacd.Mesh(np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int64)),
        threshold=cfg.threshold, max_convex_hull=cfg.max_convex_hulls,
        preprocess_resolution=cfg.preprocess_resolution, resolution=cfg.resolution,
        mcts_iterations=cfg.mcts_iterations, seed=cfg.seed,
    )
    return [trimesh.Trimesh(v, f, process=True).convex_hull for v, f in parts]


def object_geometry(vertices: np.ndarray, faces: np.ndarray, cfg: SceneConfig) -> ObjectGeometry:
    """Collision geometry for an object mesh ``vertices (V, 3)``, ``faces (F, 3)`` in its own frame."""
    mesh = trimesh.Trimesh(np.asarray(vertices, dtype=np.float64), np.asarray(faces), process=True)
    centred = mesh.vertices - mesh.vertices.mean(0) if len(mesh.vertices) else np.zeros((0, 3))
    if len(mesh.faces) == 0 or len(centred) < 4 or np.linalg.matrix_rank(centred, tol=1e-9) < 3:
        raise RephoError("object_vertices: the object mesh is flat or empty; it has no volume to simulate")
    if mesh.is_watertight:
        for detect in (_as_box, _as_sphere):
            prim = detect(mesh)
            if prim is not None:
                return prim
    folder = hull_cache_dir(cfg) / mesh_hash(vertices, faces, cfg.coacd)
    files = _cached_hulls(folder)
    kind = "convex" if _is_convex(mesh) else "hulls"
    if files is None:
        hulls = [mesh.convex_hull] if kind == "convex" else _coacd_hulls(mesh, cfg.coacd)
        files = _write_hulls(folder, hulls)
    volume = float(sum(trimesh.load(f, force="mesh").volume for f in files))
    return ObjectGeometry(kind, files, (), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0), volume)
