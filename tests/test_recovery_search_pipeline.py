"""``repho recover --tracker sampling`` end to end on a few frames of the built-in example."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from repho.cli.main import main
from repho.data.example import generate_example
from repho.data.sequence import save
import repho.pipeline.recover_search as recover_search_module
from repho.pipeline.recover_search import ResultPass, best_pass, epoch_deadline
from repho.pipeline.run_result import read_run_result
from repho.recovery.config import SearchRecoveryConfig
from repho.recovery.result import RecoveryResult, Segment

FRAMES = 12
SMALL = ["--set", "control.samples=16", "--set", "control.elites=4", "--set", "control.rounds=1",
         "--set", "control.lookahead=3"]


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    root = tmp_path_factory.mktemp("recover_search")
    save(generate_example().slice(0, FRAMES), root / "ex.npz")
    code = main(["recover", str(root / "ex.npz"), "--out", str(root / "run"), "--tracker", "sampling",
                 "--epochs", "2", "--budget-minutes", "2", "--no-video", *SMALL])
    return root / "run", code


def test_writes_the_run_result_and_the_buffers(run):
    root, code = run
    assert code == 0
    for name in ("result.npz", "result_frames.npz", "input.npz", "segments.json", "buffers.npz", "buffers_L.png",
                 "recovery_log.json", "result.json", "config.json"):
        assert (root / name).is_file(), name
    # a search keeps no policy checkpoints, only the resumable one of its last epoch
    assert sorted(p.name for p in (root / "checkpoints").iterdir()) == ["search.npz"]
    summary = json.loads((root / "result.json").read_text())
    # the forward search of epoch 1 tracks the 12 frames whole: the run ends, and the result pass
    # takes that search from the cache
    assert summary["tracker"] == "sampling" and summary["epochs"] == 1 and summary["stopped_by"] == "whole"
    assert summary["searches"]["frames"] == FRAMES - 1 and summary["searches"]["cache_hits"] >= 1
    res = read_run_result(root)
    assert res.simulated.shape == (FRAMES,) and res.simulated[0]
    seg = json.loads((root / "segments.json").read_text())["segments"]
    assert seg[0]["start"] == 0 and seg[-1]["end"] == FRAMES - 1
    log = json.loads((root / "recovery_log.json").read_text())
    assert [e["epoch"] for e in log] == [1]
    assert log[0]["events"][0] == f"forward: 0 -> {FRAMES - 1} (ended)"
    assert "the result is whole" in log[0]["events"][-1]
    with np.load(root / "buffers.npz") as b:
        assert b["forward/self/length"].shape == (FRAMES, 3) and b["forward/self/length"].max() > 0


def test_evaluate_scores_the_run(run, capsys):
    root, _ = run
    assert main(["evaluate", str(root), "--json"]) == 0
    assert "sr_f" in capsys.readouterr().out


def test_init_and_an_unknown_tracker_are_refused_with_one_line(tmp_path, capsys):
    save(generate_example().slice(0, 4), tmp_path / "ex.npz")
    args = ["recover", str(tmp_path / "ex.npz"), "--out", str(tmp_path / "r"), "--tracker"]
    assert main([*args, "sampling", "--init", str(tmp_path / "x.pt")]) != 0
    err = capsys.readouterr().err.strip()
    assert "--init" in err and len(err.splitlines()) == 1 and not (tmp_path / "r").exists()
    assert main([*args, "fast"]) != 0
    assert "--tracker" in capsys.readouterr().err


def test_the_next_epoch_fits_before_the_result_reserve_then_in_a_share_of_what_the_pass_left():
    after = SearchRecoveryConfig(min_epoch_after_result_s=20.0)
    # before any pass: a third of the budget before anything is measured, then 1.5 x frames x s/frame
    assert epoch_deadline(0.0, 90.0, 90.0, None, 10, 0.0, None, after) == 60.0
    assert epoch_deadline(0.0, 90.0, 90.0, 2.0, 10, 0.0, None, after) == 60.0
    assert epoch_deadline(0.0, 90.0, 90.0, 2.0, 10, 60.0, None, after) is None  # the last epoch does not fit
    # after a pass of 10 s: 15 s kept for its margin, half the rest for the epochs
    assert epoch_deadline(10.0, 90.0, 90.0, 2.0, 10, 80.0, 10.0, after) == 10.0 + 32.5
    assert epoch_deadline(10.0, 90.0, 90.0, 2.0, 10, 80.0, 10.0,
                          dataclasses.replace(after, after_result_epoch_share=0.8)) == 10.0 + 52.0
    assert epoch_deadline(40.0, 90.0, 90.0, 2.0, 10, 0.0, 10.0, after) is None  # 17.5 s < 20 s


def _pass(after: int, simulated: list[bool]) -> ResultPass:
    t = len(simulated)
    sim = np.array(simulated)
    segments, start = [], 0
    for k in range(1, t + 1):
        if k == t or sim[k] != sim[start]:
            segments.append(Segment(start, k - 1, bool(sim[start]), "x"))
            start = k
    res = RecoveryResult(np.zeros((t, 2)), sim, np.zeros((t, 2), bool), tuple(segments))
    return ResultPass(after, res, "result pass", 0, None, 1.0)


def test_the_kept_pass_has_the_longest_piece_then_most_frames_then_comes_later():
    one = _pass(1, [True, True, True, False, False, False])
    more = _pass(2, [True, True, False, True, True, False])  # 4 frames, longest piece 2
    assert best_pass([one, more]) is one
    same = _pass(3, [False, True, True, True, False, False])
    assert best_pass([one, same]) is same
    most = _pass(4, [True, True, True, False, True, False])
    assert best_pass([most, one, same]) is most


def test_epochs_run_after_a_result_pass_that_left_time(tmp_path, monkeypatch):
    # the reserve before any pass takes the whole budget: no epoch before the first pass (over the
    # input, as the baseline's), then epochs in the time the pass left, then a second pass
    monkeypatch.setattr(recover_search_module, "result_reserve", lambda budget, spf, frames: budget)
    save(generate_example().slice(0, FRAMES), tmp_path / "ex.npz")
    args = ["recover", str(tmp_path / "ex.npz"), "--tracker", "sampling", "--epochs", "2",
            "--budget-minutes", "2", "--no-video", *SMALL, "--set", "search_recovery.min_epoch_after_result_s=0"]
    assert main([*args, "--out", str(tmp_path / "on")]) == 0
    summary = json.loads((tmp_path / "on" / "result.json").read_text())
    assert [p["after_epoch"] for p in summary["result_passes"]] == [0, 1]
    assert summary["epochs"] == 1 and summary["stopped_by"] == "whole" and summary["result_kept_pass"] == 2
    assert main([*args, "--out", str(tmp_path / "off"), "--set", "search_recovery.epochs_after_result=false"]) == 0
    summary = json.loads((tmp_path / "off" / "result.json").read_text())
    assert [p["after_epoch"] for p in summary["result_passes"]] == [0]
    assert summary["epochs"] == 0 and summary["stopped_by"] == "budget"
