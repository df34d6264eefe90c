"""Object collision geometry: primitives, convex passthrough, CoACD hulls and their cache."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from repho.assets import objects
from repho.assets.config import CoacdConfig, SceneConfig
from repho.assets.objects import hull_cache_dir, mesh_hash, object_geometry
from repho.errors import RephoError

FAST_COACD = CoacdConfig(preprocess_resolution=20, resolution=500, mcts_iterations=20)
"""Small CoACD settings so a test decomposition takes about a second."""


@pytest.fixture(autouse=True)
def _cache(tmp_path, monkeypatch):
    monkeypatch.setenv("REPHO_CACHE", str(tmp_path / "cache"))


def _l_shape() -> trimesh.Trimesh:
    a = trimesh.creation.box((0.4, 0.1, 0.1))
    b = trimesh.creation.box((0.1, 0.1, 0.4))
    b.apply_translation((0.15, 0.0, 0.25))
    return trimesh.util.concatenate([a, b])


def test_box_and_sphere_become_primitives():
    box = trimesh.creation.box((0.4, 0.3, 0.2))
    box.apply_translation((0.1, 0.0, 0.0))
    g = object_geometry(box.vertices, box.faces, SceneConfig())
    assert g.kind == "box" and g.hull_files == ()
    assert np.allclose(g.size, (0.2, 0.15, 0.1)) and np.allclose(g.pos, (0.1, 0, 0))
    assert g.volume == pytest.approx(0.024)
    ball = trimesh.creation.icosphere(subdivisions=2, radius=0.12)
    g = object_geometry(ball.vertices, ball.faces, SceneConfig())
    assert g.kind == "sphere" and g.size == pytest.approx((0.12,))


def test_convex_mesh_passes_through(monkeypatch):
    monkeypatch.setattr(objects, "_coacd_hulls", lambda *a: pytest.fail("convex mesh must not be decomposed"))
    cyl = trimesh.creation.cylinder(radius=0.1, height=0.3, sections=16)
    g = object_geometry(cyl.vertices, cyl.faces, SceneConfig())
    assert g.kind == "convex" and len(g.hull_files) == 1
    assert g.volume == pytest.approx(cyl.volume, rel=1e-6)


def test_hulls_are_cached_by_mesh_hash(tmp_path, monkeypatch):
    cfg = SceneConfig(coacd=FAST_COACD)
    mesh = _l_shape()
    calls = []
    real = objects._coacd_hulls
    monkeypatch.setattr(objects, "_coacd_hulls", lambda m, c: calls.append(1) or real(m, c))
    g1 = object_geometry(mesh.vertices, mesh.faces, cfg)
    assert g1.kind == "hulls" and 2 <= len(g1.hull_files) <= cfg.coacd.max_convex_hulls
    assert all(str(f).startswith(str(tmp_path / "cache" / "hulls")) for f in g1.hull_files)
    g2 = object_geometry(mesh.vertices, mesh.faces, cfg)
    assert calls == [1] and g2.hull_files == g1.hull_files
    assert mesh.volume <= g1.volume * 1.01 and g1.volume < 1.5 * mesh.volume  # hulls cover the mesh
    other = mesh_hash(mesh.vertices, mesh.faces, CoacdConfig(threshold=0.1))
    assert other != mesh_hash(mesh.vertices, mesh.faces, FAST_COACD)


def test_cache_dir_resolution(tmp_path, monkeypatch):
    assert hull_cache_dir(SceneConfig()) == tmp_path / "cache" / "hulls"
    assert hull_cache_dir(SceneConfig(hull_cache_dir=str(tmp_path / "x"))) == tmp_path / "x"
    monkeypatch.delenv("REPHO_CACHE")
    assert hull_cache_dir(SceneConfig()).parts[-3:] == (".cache", "repho", "hulls")


def test_flat_mesh_is_a_user_error():
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], dtype=float)
    with pytest.raises(RephoError, match="object_vertices"):
        object_geometry(v, np.array([[0, 1, 2]]), SceneConfig())
