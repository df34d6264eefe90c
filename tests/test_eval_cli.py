"""``repho evaluate`` on a plain sequence file and on a run folder."""

from __future__ import annotations

import json

import numpy as np
import pytest
from eval_synth import box_sequence

from repho.cli.main import main
from repho.data.sequence import load, save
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


def _four_piece_run(tmp_path):
    """A run 80 % simulated in 4 pieces (fallback on frames 10, 20, 30-39), output != input."""
    kin = box_sequence(num_frames=50)
    out = add_noise(kin, "low", 1)
    simulated = np.ones(50, dtype=bool)
    simulated[[10, 20]] = False
    simulated[30:40] = False
    write_run_result(tmp_path / "run", out, kin, simulated, np.asarray(kin.contact))
    return simulated


def _scores(payload):
    return {k: payload[k] for k in ("sr_f", "coverage", "tracked_end_to_end", "segment", "segments",
                                    "successful_frames")}


def test_result_file_alone_is_scored_like_its_run_folder(tmp_path, capsys):
    _four_piece_run(tmp_path)
    result = tmp_path / "run" / "result.npz"
    scores = []
    for args in ([str(tmp_path / "run")], [str(result)], [str(result), "--ref", str(tmp_path / "run" / "input.npz")]):
        assert main(["evaluate", *args, "--json"]) == 0
        scores.append(_scores(json.loads(capsys.readouterr().out)))
    assert scores[0] == scores[1] == scores[2]
    assert scores[0]["coverage"] == pytest.approx(76.0) and scores[0]["sr_f"] == pytest.approx(20.0)
    assert scores[0]["segments"] == "0-9;11-19;21-29;40-49" and scores[0]["segment"] == "0-9"
    assert not scores[0]["tracked_end_to_end"]


def test_older_run_folders_and_files_without_the_flags(tmp_path, capsys):
    simulated = _four_piece_run(tmp_path)
    run = tmp_path / "run"
    out = load(run / "result.npz")
    # a run folder from before result.npz carried the flags: result_frames.npz alone still says them
    save(out.replace(simulated=None, simulated_contact=None), run / "result.npz")
    assert read_run_result(run).simulated.tolist() == simulated.tolist()
    assert main(["evaluate", str(run), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["coverage"] == pytest.approx(76.0)
    # a plain file without them: every frame counts as produced
    assert main(["evaluate", str(run / "result.npz"), "--json"]) == 0
    plain = json.loads(capsys.readouterr().out)
    assert plain["sr_f"] == 100.0 and plain["coverage"] == 100.0 and plain["segment"] == "0-49"


def test_kinematic_run_result_drops_flags_the_output_carried(tmp_path):
    kin = box_sequence(num_frames=20)
    flagged = kin.replace(simulated=np.zeros(20, dtype=bool))
    write_run_result(tmp_path / "run", flagged, kin, None, None)
    run = read_run_result(tmp_path / "run")
    assert run.simulated is None and run.output.simulated is None and run.hand_contact is None
