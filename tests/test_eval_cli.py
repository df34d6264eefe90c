"""``repho evaluate`` on a plain sequence file and on a run folder."""

from __future__ import annotations

import json

import numpy as np
from eval_synth import box_sequence

from repho.cli.main import main
from repho.data.sequence import save
from repho.eval.noise import add_noise
from repho.pipeline.run_result import read_run_result, write_run_result


def test_evaluate_file_against_ground_truth(tmp_path, capsys):
    gt = box_sequence(num_frames=20)
    save(gt, tmp_path / "gt.npz")
    save(add_noise(gt, "low", 0), tmp_path / "noisy.npz")
    assert main(["evaluate", str(tmp_path / "noisy.npz"), "--gt", str(tmp_path / "gt.npz"), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["num_frames"] == 20 and out["human_surface"] == "collision-geoms"
    assert out["mpjpe_world_cm"] > 0.5 and "failures" in out
    assert main(["evaluate", str(tmp_path / "gt.npz")]) == 0
    text = capsys.readouterr().out
    assert "sr_f: 100.000" in text and "human_cd_cm: None" in text


def test_evaluate_run_folder_uses_its_input_and_simulated_mask(tmp_path, capsys):
    kin = box_sequence(num_frames=20)
    simulated = np.ones(20, dtype=bool)
    simulated[15:] = False  # kinematic fallback on the last 5 frames
    write_run_result(tmp_path / "run", kin, kin, simulated, np.asarray(kin.contact))
    run = read_run_result(tmp_path / "run")
    assert run.simulated.tolist() == simulated.tolist()
    assert main(["evaluate", str(tmp_path / "run"), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["successful_frames"] == 15 and out["segments"] == "0-14" and not out["tracked_end_to_end"]


def test_evaluate_missing_file_is_one_line_error(tmp_path, capsys):
    assert main(["evaluate", str(tmp_path / "nope.npz")]) == 2
    assert "not found" in capsys.readouterr().err
