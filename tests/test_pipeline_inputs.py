"""Sequences at another frame rate are resampled to the control rate before simulation, then
prepared by the run's InputConfig (low-pass, levelling), once."""

import json

import numpy as np
import pytest

from repho.cli.main import main
from repho.data.config import InputConfig
from repho.data.example import generate_example
from repho.data.resample import resample
from repho.data.sequence import save
from repho.errors import RephoError
from repho.pipeline.inputs import at_control_rate, control_rate, for_simulation
from repho.presets import preset


def test_control_rate_and_passthrough():
    assert control_rate(1 / 60, 2) == 30.0
    seq = generate_example()
    same, notes = for_simulation(seq, 1 / 60, 2, InputConfig())
    assert same is seq and notes == []


def test_25fps_input_is_resampled():
    seq = resample(generate_example(), 25.0)
    out, notes = for_simulation(seq, 1 / 60, 2, InputConfig())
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


PREPARED = InputConfig(low_pass_frames=2.0, level_fraction=0.5)
"""The preparation docs/tracking.md measured (opt-in)."""


def test_prepared_input_changes_and_says_so():
    seq = generate_example()
    out, notes = for_simulation(seq, 1 / 60, 2, PREPARED)
    assert out is not seq and out.num_frames == seq.num_frames
    assert any("low-passed" in n for n in notes) and any("levelled" in n for n in notes)
    assert not np.allclose(out.joint_rot, seq.joint_rot)


def test_presets_leave_the_input_as_it_is():
    seq = generate_example()
    for name in ("paper", "cpu"):
        out, notes = for_simulation(seq, 1 / 60, 2, preset(name).input)
        assert out is seq and notes == []


def test_stored_input_is_not_prepared_again():
    seq = generate_example()
    assert at_control_rate(seq, 1 / 60, 2) is seq
    with pytest.raises(RephoError, match="control rate"):
        at_control_rate(resample(seq, 25.0), 1 / 60, 2)


def test_track_run_input_npz_is_the_prepared_sequence(tmp_path, monkeypatch):
    monkeypatch.setenv("REPHO_CACHE", str(tmp_path / "cache"))
    from repho.data.sequence import load

    seq = generate_example().slice(0, 12)
    path = save(seq, tmp_path / "clip.npz")
    assert main(["track", str(path), "--out", str(tmp_path / "run"), "--no-video", "--max-frames", "3",
                 "--samples", "8", "--elites", "2", "--set", "input.low_pass_frames=2",
                 "--set", "input.level_fraction=0.5"]) == 0
    stored = load(tmp_path / "run" / "input.npz")
    expected, _ = for_simulation(seq, 1 / 60, 2, PREPARED)
    np.testing.assert_allclose(stored.joint_rot, expected.joint_rot, atol=1e-6)
    np.testing.assert_allclose(stored.root_pos, expected.root_pos, atol=1e-6)
    assert not np.allclose(stored.joint_rot, seq.joint_rot, atol=1e-6)
    from repho.pipeline.track import build_track_problem
    from repho.presets import resolve

    cfg = resolve("cpu", {"input.low_pass_frames": 2.0, "input.level_fraction": 0.5})
    assert build_track_problem(stored, cfg, prepared=True).sequence is stored  # what repho pretrain does
    again = build_track_problem(stored, cfg).sequence
    assert not np.allclose(again.joint_rot, stored.joint_rot, atol=1e-6)  # preparing twice would change it
