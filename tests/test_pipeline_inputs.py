"""Sequences at another frame rate are resampled to the control rate before simulation."""

import json

from repho.cli.main import main
from repho.data.example import generate_example
from repho.data.resample import resample
from repho.data.sequence import save
from repho.pipeline.inputs import control_rate, for_simulation


def test_control_rate_and_passthrough():
    assert control_rate(1 / 60, 2) == 30.0
    seq = generate_example()
    same, notes = for_simulation(seq, 1 / 60, 2)
    assert same is seq and notes == []


def test_25fps_input_is_resampled():
    seq = resample(generate_example(), 25.0)
    out, notes = for_simulation(seq, 1 / 60, 2)
    assert out.fps == 30.0 and len(notes) == 1 and "25 fps" in notes[0]
    assert abs(out.duration - seq.duration) < 1 / 30


def test_replay_of_25fps_file_runs_at_control_rate(tmp_path, monkeypatch):
    monkeypatch.setenv("REPHO_CACHE", str(tmp_path / "cache"))
    seq = resample(generate_example().slice(0, 31), 25.0)
    path = save(seq, tmp_path / "slow.npz")
    assert main(["replay", str(path), "--out", str(tmp_path / "replay"), "--no-video"]) == 0
    report = json.loads((tmp_path / "replay" / "replay.json").read_text())
    assert report["fps"] == 30.0 and report["frames"] == 31
    assert any("resampled" in w for w in report["warnings"])
