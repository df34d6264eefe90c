"""``repho scene`` writes an MJCF that MuJoCo loads with the full humanoid."""

import mujoco

from repho.cli.main import main


def test_scene_export_loads(tmp_path, monkeypatch):
    monkeypatch.setenv("REPHO_CACHE", str(tmp_path / "cache"))
    example = tmp_path / "example.npz"
    assert main(["example", "--out", str(example)]) == 0
    out = tmp_path / "scene" / "scene.xml"
    assert main(["scene", str(example), "--out", str(out)]) == 0
    model = mujoco.MjModel.from_xml_path(str(out))
    assert model.nu == 153
    assert model.nbody == 1 + 52 + 1  # world, humanoid, object


def test_scene_bad_input_is_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip")
    assert main(["scene", str(bad), "--out", str(tmp_path / "s.xml")]) != 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("repho: error:")
    assert not (tmp_path / "s.xml").exists()
