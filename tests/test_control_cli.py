"""``repho track`` end to end on a short piece of the built-in example: outputs, partial results,
bad input, and resume after kill -9 giving the uninterrupted result."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from repho.cli.main import main
from repho.control.start_state import StartReport
from repho.data.example import generate_example
from repho.data.sequence import load, save
from repho.pipeline.run_result import read_run_result

SMALL = ["--samples", "16", "--elites", "4", "--set", "control.rounds=2", "--set", "control.lookahead=3", "--no-video"]


@pytest.fixture(scope="module")
def clip(tmp_path_factory):
    path = tmp_path_factory.mktemp("clip") / "example12.npz"
    save(generate_example().slice(0, 12), path)
    return path


def test_track_writes_every_output_and_evaluate_reads_it(clip, tmp_path, capsys):
    run = tmp_path / "run"
    assert main(["track", str(clip), "--out", str(run), *SMALL]) == 0
    report = json.loads((run / "track.json").read_text())
    assert report["finished"] and not report["partial"] and report["frames_tracked"] == 12
    last = report["last_frame_against_input"]
    assert last["frame"] == 11 and last["joints_m"] < last["joints_threshold_m"]
    # the start state's report (docs/tracking.md, Outputs)
    assert set(report["start_state"]) == set(StartReport(0.0, 0.0, (0.0, 0.0, 0.0), 0.0, 0.0, 0.0, 0.0, 0).to_json())
    for name in ("result.npz", "controls.npz", "segments.json", "track_cost.png", "search_state.npz", "config.json"):
        assert (run / name).is_file(), name
    res = read_run_result(run)
    assert res.simulated.all() and res.output.num_frames == 12
    with np.load(run / "controls.npz", allow_pickle=False) as z:
        assert str(z["schema"]) == "repho.controls/1" and z["targets"].shape == (11, 153)
    segments = json.loads((run / "segments.json").read_text())["segments"]
    assert segments == [{"start": 0, "end": 11, "simulated": True, "ended_by": "end_of_sequence"}]
    assert main(["evaluate", str(run), "--json"]) == 0
    assert "finished: 12 of 12 frames" in capsys.readouterr().out


def test_a_frame_budget_gives_a_partial_result_marked_as_such(clip, tmp_path):
    run = tmp_path / "run"
    assert main(["track", str(clip), "--out", str(run), "--max-frames", "3", *SMALL]) == 0
    report = json.loads((run / "track.json").read_text())
    assert report["partial"] and report["stopped"] == "max_frames" and report["frames_tracked"] == 4
    res = read_run_result(run)
    assert res.simulated.sum() == 4 and not res.simulated[4:].any()
    segments = json.loads((run / "segments.json").read_text())["segments"]
    assert segments[-1] == {"start": 4, "end": 11, "simulated": False, "ended_by": "kinematic_fallback"}


def test_a_search_that_gives_up_says_where_it_was_stuck_and_how_near_the_rules(clip, tmp_path, capsys):
    run = tmp_path / "run"
    impossible = ["--set", "task.termination.joints_threshold=0.0001", "--set", "control.max_backtracks=0",
                  "--set", "control.retries=0"]
    assert main(["track", str(clip), "--out", str(run), *SMALL, *impossible]) == 0
    report = json.loads((run / "track.json").read_text())
    assert report["partial"] and report["frames_tracked"] == 1
    stall = report["last_failed_window"]
    assert stall["after_frame"] == 0 and list(stall["candidates_failed_by"]) == ["joints"]
    last = report["last_frame_against_input"]
    assert last["frame"] == 0 and last["joints_threshold_m"] == 0.0001 and last["object_points_m"] < 0.05
    out = capsys.readouterr().out
    assert "last window with no survivor: after frame 0 (candidates failed by: joints " in out
    assert "at frame 0: object points" in out


def test_bad_input_is_one_line_and_leaves_no_output(tmp_path, capsys):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not an npz")
    run = tmp_path / "run"
    assert main(["track", str(bad), "--out", str(run)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("repho: error:") and "\n" not in err and str(bad) in err
    assert not run.exists()
    assert main(["track", str(bad), "--out", str(run), "--direction", "sideways"]) == 2


def test_resume_after_kill_9_gives_the_uninterrupted_result(clip, tmp_path):
    whole = tmp_path / "whole"
    assert main(["track", str(clip), "--out", str(whole), *SMALL]) == 0
    run = tmp_path / "killed"
    cmd = [sys.executable, "-m", "repho.cli.main", "track", str(clip), "--out", str(run), "--checkpoint-seconds", "0",
           *SMALL]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env={**os.environ})
    deadline = time.monotonic() + 240
    while not (run / "search_state.npz").is_file():
        assert proc.poll() is None and time.monotonic() < deadline, "finished or timed out before a checkpoint"
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=60)
    assert not (run / "track.json").exists()  # killed mid-search
    assert main(["track", str(clip), "--out", str(run), "--resume", "--no-video"]) == 0
    with np.load(whole / "controls.npz") as a, np.load(run / "controls.npz") as b:
        np.testing.assert_array_equal(a["targets"], b["targets"])
        np.testing.assert_array_equal(a["states"], b["states"])
    np.testing.assert_array_equal(load(whole / "result.npz").root_pos, load(run / "result.npz").root_pos)


def test_repho_bench_tracker_reports_a_ratio_against_raw_rollout(capsys):
    assert main(["bench", "--tracker", "--repeats", "1", "--json"]) == 0
    payload = json.loads(capsys.readouterr().out)
    assert payload["candidates"] == 256 and payload["control_steps_per_candidate"] == 9
    assert payload["raw_physics_steps_per_s"] > 0 and 0 < payload["ratio"] < 5


def test_benchmark_method_track_leaves_a_finished_run(tmp_path):
    from repho.pipeline.methods import method_fn
    from repho.presets import resolve

    short = tmp_path / "short.npz"
    save(generate_example().slice(0, 5), short)
    method_fn("track")(short, tmp_path / "run", 60.0, None, resolve("cpu"))
    res = read_run_result(tmp_path / "run")
    assert res.simulated.all() and res.output.num_frames == 5


def test_resume_takes_the_run_s_seed_and_accepts_the_repeated_command_line(clip, tmp_path, capsys):
    """Resuming with the command line that started the run (seed, --set values, sizes) continues it;
    an option that would change the stored config is refused in one line naming it."""
    run = tmp_path / "run"
    assert main(["track", str(clip), "--out", str(run), "--max-frames", "3", "--seed", "5", *SMALL]) == 0
    assert main(["track", str(clip), "--out", str(run), "--resume", "--seed", "5", *SMALL]) == 0
    report = json.loads((run / "track.json").read_text())
    assert report["seed"] == 5 and report["finished"]
    capsys.readouterr()
    assert main(["track", str(clip), "--out", str(run), "--resume", "--set", "control.rounds=3", "--no-video"]) == 2
    err = capsys.readouterr().err.strip()
    assert "control.rounds" in err and "\n" not in err
    assert main(["track", str(clip), "--out", str(run), "--resume", "--seed", "6", "--no-video"]) == 2
    assert main(["track", str(clip), "--out", str(run), "--resume", "--elites", "2", "--no-video"]) == 2
