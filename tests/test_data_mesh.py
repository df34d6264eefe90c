"""Mesh loading (trimesh, no processing) and the icosphere."""

import numpy as np
import pytest
import trimesh

from repho.data.mesh import icosphere, load_mesh
from repho.errors import RephoError


def test_load_box_and_open_mesh_warning(tmp_path):
    box = tmp_path / "box.obj"
    trimesh.creation.box().export(box)
    warnings = []
    v, f = load_mesh(box, warnings)
    assert v.shape == (8, 3) and f.shape == (12, 3) and v.dtype == np.float64 and f.dtype == np.int64
    assert warnings == []
    m = trimesh.creation.box()
    open_mesh = tmp_path / "open.obj"
    trimesh.Trimesh(m.vertices, m.faces[:-2], process=False).export(open_mesh)
    load_mesh(open_mesh, warnings)
    assert len(warnings) == 1 and "not watertight" in warnings[0]


def test_bad_meshes(tmp_path):
    with pytest.raises(RephoError, match="mesh file not found"):
        load_mesh(tmp_path / "missing.obj")
    empty = tmp_path / "empty.obj"
    empty.write_text("# nothing\n")
    with pytest.raises(RephoError, match="empty|no triangle mesh"):
        load_mesh(empty)
    junk = tmp_path / "junk.ply"
    junk.write_bytes(b"ply\nformat nonsense\n\x00\x01")
    with pytest.raises(RephoError, match="junk.ply"):
        load_mesh(junk)


def test_icosphere_radius():
    v, f = icosphere(0.12)
    assert v.shape == (642, 3) and f.shape == (1280, 3)
    np.testing.assert_allclose(np.linalg.norm(v, axis=1), 0.12, rtol=1e-9)
