"""``repho inspect`` / ``repho convert`` on generated InterAct and PhysHOI files."""

import json

import numpy as np

from _data_fakes import interact_root, physhoi_root
from repho.cli.main import main
from repho.data.sequence import load


def test_inspect_json_and_text(tmp_path, capsys):
    path, _ = interact_root(tmp_path)
    assert main(["inspect", str(path), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["format"] == "interact" and info["frames"] == 12 and info["fps"] == 30.0
    assert info["object"] == "smallbox" and (info["mesh_vertices"], info["mesh_faces"]) == (8, 12)
    assert (info["contact_frames_left"], info["contact_frames_right"]) == (4, 5)
    assert abs(info["duration_s"] - 11 / 30) < 1e-3
    assert main(["inspect", str(path)]) == 0
    text = capsys.readouterr().out
    assert "format:   interact" in text and "left 4, right 5 of 12 frames" in text


def test_convert_writes_native_and_object_mesh_override(tmp_path, capsys):
    path, _ = interact_root(tmp_path)
    out = tmp_path / "res" / "clip.npz"
    assert main(["convert", str(path), str(out)]) == 0
    seq = load(out)
    assert seq.num_frames == 12 and seq.contact.sum() == 9
    import trimesh

    ico = tmp_path / "ico.obj"
    trimesh.creation.icosphere(subdivisions=1).export(ico)
    out2 = tmp_path / "res" / "clip2.npz"
    assert main(["convert", str(out), str(out2), "--object-mesh", str(ico)]) == 0
    assert load(out2).object_vertices.shape == (42, 3)
    assert list((tmp_path / "res").iterdir()) and all(not p.name.startswith(".") for p in (tmp_path / "res").iterdir())


def test_convert_bad_input_leaves_no_output(tmp_path, capsys):
    path, m = interact_root(tmp_path)
    (tmp_path / "omomo.xml").write_text("<mujoco><worldbody>")
    out = tmp_path / "out.npz"
    assert main(["convert", str(path), str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("repho: error: ") and "omomo.xml" in err[0]
    assert not out.exists() and not list(tmp_path.glob(".out.npz*"))


def test_physhoi_inspect(tmp_path, capsys):
    path, _ = physhoi_root(tmp_path)
    assert main(["inspect", str(path), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["format"] == "physhoi" and info["fps"] == 25.0 and info["object"] == "ball"
    assert info["mesh_vertices"] == 642
    assert np.isclose(info["duration_s"], 11 / 25)
