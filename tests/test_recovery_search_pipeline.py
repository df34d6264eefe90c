"""``repho recover --tracker sampling`` end to end on a few frames of the built-in example."""

from __future__ import annotations

import json

import numpy as np
import pytest

from repho.cli.main import main
from repho.data.example import generate_example
from repho.data.sequence import save
from repho.pipeline.run_result import read_run_result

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
