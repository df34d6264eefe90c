"""The sampling baseline: the recovery's result pass alone, same restart rule (pipeline/baseline_search.py)."""

from __future__ import annotations

import json

import pytest

from repho.data.example import generate_example
from repho.data.sequence import save
from repho.errors import RephoError
from repho.pipeline import baseline_search
from repho.pipeline.methods import PIPELINE_ENTRIES
from repho.pipeline.run_result import read_run_result
from repho.presets import resolve
from repho.recovery.config import SearchRecoveryConfig

FRAMES = 10


def test_config_has_no_epoch_and_restarts_at_the_next_frame():
    cfg = baseline_search.baseline_config(resolve("paper"))
    assert cfg.search_recovery.tracker == "sampling"
    assert cfg.search_recovery.max_epochs == 0 and cfg.search_recovery.restart_min_length == 0
    assert resolve("cpu").search_recovery.restart_min_length is None  # the recovery: L_valid,1
    assert PIPELINE_ENTRIES["baseline"]["sampling"] == "repho.pipeline.baseline_search"


def test_negative_values_are_refused():
    with pytest.raises(RephoError, match="restart_min_length"):
        SearchRecoveryConfig(restart_min_length=-1)
    with pytest.raises(RephoError, match="max_epochs"):
        SearchRecoveryConfig(max_epochs=-1)


def test_run_for_benchmark_writes_a_result_without_epochs(tmp_path):
    small = resolve("cpu")
    import dataclasses

    small = dataclasses.replace(small, control=dataclasses.replace(small.control, samples=16, elites=4, rounds=1,
                                                                   lookahead=3))
    save(generate_example().slice(0, FRAMES), tmp_path / "ex.npz")
    baseline_search.run_for_benchmark(tmp_path / "ex.npz", tmp_path / "run", 60.0, None, small)
    summary = json.loads((tmp_path / "run" / "result.json").read_text())
    assert summary["epochs"] == 0
    assert json.loads((tmp_path / "run" / "recovery_log.json").read_text()) == []
    res = read_run_result(tmp_path / "run")
    assert res.simulated.shape == (FRAMES,) and res.simulated[0]
    seg = json.loads((tmp_path / "run" / "segments.json").read_text())["segments"]
    assert seg[0]["start"] == 0 and seg[-1]["end"] == FRAMES - 1
