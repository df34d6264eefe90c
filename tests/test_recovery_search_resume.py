"""``repho recover --tracker sampling --resume``: the checkpoint after every epoch
(pipeline/search_checkpoint.py) and a resumed run that repeats the uninterrupted one bit for bit."""

from __future__ import annotations

import dataclasses
import json
import shutil
import time

import numpy as np
import pytest
from recovery_toy_tracker import ToyTracker, kinematic_states

from repho.cli.main import main
from repho.data.example import generate_example
from repho.data.loaders.registry import LoadOptions, load_sequence
from repho.data.sequence import save
from repho.errors import RephoError
from repho.pipeline.recover_search import recover_search
from repho.pipeline.run_folder import create
from repho.pipeline.search_checkpoint import (Fingerprint, RunProgress, load_search_checkpoint, run_fingerprint,
                                              save_search_checkpoint)
from repho.presets import parse_overrides, resolve
from repho.recovery.buffers import to_arrays
from repho.recovery.config import RecoveryConfig, SearchRecoveryConfig
from repho.recovery.result import KinematicCheck
from repho.recovery.search_recovery import SearchRecovery
from repho.task.config import TerminationConfig

# ---------------------------------------------------------------------------------- toy tracker
T = 100
NOISY = {"noisy_forward": (30,), "noisy_backward": (10,)}
SCHEDULE = SearchRecoveryConfig(rollouts_per_epoch=3)
"""Three searches per direction: the traverse queue and the adaptive draws both use the RNG."""
TOY_PRINT = Fingerprint(input="toy", config="toy")


def _toy() -> SearchRecovery:
    return SearchRecovery(ToyTracker(T, **NOISY), kinematic_states(T), RecoveryConfig.paper(), SCHEDULE, seed=3)


def _result(rec: SearchRecovery):
    kin = KinematicCheck(joints=np.tile([0.0, 0.0, 1.0], (T, 52, 1)), object_points=np.zeros((T, 4, 3)),
                         contact=np.zeros((T, 2), dtype=bool))
    return rec.result(kin, TerminationConfig(), time.monotonic() + 3600)


def _epochs(rec: SearchRecovery, n: int) -> list[list[str]]:
    return [rec.run_epoch(time.monotonic() + 3600).events for _ in range(n)]


def test_a_toy_run_resumed_after_epoch_2_repeats_the_uninterrupted_run(tmp_path):
    whole = _toy()
    events = _epochs(whole, 4)
    cut = _toy()
    _epochs(cut, 2)
    path = tmp_path / "search.npz"
    save_search_checkpoint(path, cut, RunProgress(1.0, 60.0, 0.5, []), TOY_PRINT)
    resumed = _toy()
    resumed.load_state_arrays(load_search_checkpoint(path, TOY_PRINT).arrays, str(path))
    assert resumed.epoch == 2
    assert _epochs(resumed, 2) == events[2:]
    for d in (1, -1):
        a, b = to_arrays(whole.bufs[d]), to_arrays(resumed.bufs[d])
        for key in a:
            np.testing.assert_array_equal(b[key], a[key], err_msg=key)
        assert whole.samplers[d].adaptive == resumed.samplers[d].adaptive
        np.testing.assert_array_equal(whole.samplers[d].queue, resumed.samplers[d].queue)
        np.testing.assert_array_equal(whole.tracker.clean[d], resumed.tracker.clean[d])
    assert whole.rng.bit_generator.state == resumed.rng.bit_generator.state
    a, b = _result(whole), _result(resumed)
    assert a.segments == b.segments
    np.testing.assert_array_equal(a.states, b.states)


def test_a_checkpoint_of_another_direction_set_is_refused(tmp_path):
    path = tmp_path / "search.npz"
    rec = _toy()
    _epochs(rec, 1)
    save_search_checkpoint(path, rec, RunProgress(1.0, 60.0, 0.5, []), TOY_PRINT)
    forward_only = SearchRecovery(ToyTracker(T, **NOISY), kinematic_states(T),
                                  RecoveryConfig.paper().replace(forward_only=True), SCHEDULE, seed=3)
    with pytest.raises(RephoError, match="directions"):
        forward_only.load_state_arrays(load_search_checkpoint(path, TOY_PRINT).arrays, str(path))
    with pytest.raises(RephoError, match="another input"):
        load_search_checkpoint(path, Fingerprint(input="other", config="toy"))


def test_the_fingerprint_leaves_out_max_epochs_only():
    seq = generate_example().slice(0, 4)
    cfg = resolve("cpu")
    more = dataclasses.replace(cfg, search_recovery=dataclasses.replace(cfg.search_recovery, max_epochs=9))
    assert run_fingerprint(seq, cfg) == run_fingerprint(seq, more)
    other = resolve("cpu", {"recovery.m": 3})
    assert run_fingerprint(seq, other).config != run_fingerprint(seq, cfg).config
    assert run_fingerprint(generate_example().slice(1, 5), cfg).input != run_fingerprint(seq, cfg).input


# ---------------------------------------------------------------------------------- MuJoCo, CLI
FRAMES = 12
SMALL = {"control.samples": "16", "control.elites": "4", "control.rounds": "1", "control.lookahead": "3",
         # thresholds a 12-frame clip reaches, so the B_track updates write targets
         "recovery.n1": "2", "recovery.n2": "3", "recovery.l_valid_1": "3", "recovery.l_valid_2": "4",
         "recovery.m": "1",
         # L_min over all slots, as printed: the searches of a clip tracked whole then still replace
         # targets (over the own searches' slots they would not: tau_track is those searches)
         "search_recovery.track_min_own_rollouts": "false",
         # the forward search tracks these 12 frames whole in epoch 1; the epochs after are the test
         "search_recovery.stop_when_whole": "false"}
SET = [arg for key, value in SMALL.items() for arg in ("--set", f"{key}={value}")]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """``whole``: 3 epochs through the CLI; ``cut``: the same run stopped by Ctrl-C in epoch 3's
    backward search, then ``repho recover --resume``."""
    root = tmp_path_factory.mktemp("search_resume")
    clip = root / "ex.npz"
    save(generate_example().slice(0, FRAMES), clip)
    common = ["--no-video", "--budget-minutes", "10"]
    assert main(["recover", str(clip), "--out", str(root / "whole"), "--tracker", "sampling", "--epochs", "3",
                 *common, *SET]) == 0
    cfg = resolve("cpu", parse_overrides([f"{k}={v}" for k, v in SMALL.items()]))
    cfg = dataclasses.replace(cfg, search_recovery=dataclasses.replace(cfg.search_recovery, max_epochs=3))
    folder = create(root / "cut", cfg, clip)

    def ctrl_c(phase) -> None:
        if phase.name.startswith("epoch 3: backward"):
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        recover_search(load_sequence(clip, None, LoadOptions()).sequence, folder, cfg, budget_s=600.0,
                       on_phase=ctrl_c, render=False)
    interrupted = json.loads(str(np.load(folder.search_checkpoint)["meta"]))
    assert main(["recover", str(clip), "--out", str(root / "cut"), "--resume", "--no-video"]) == 0
    return root, interrupted


def _npz(path) -> dict[str, np.ndarray]:
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def test_a_run_resumed_after_ctrl_c_gives_the_uninterrupted_buffers_and_result(runs):
    root, interrupted = runs
    assert interrupted["epoch"] == 2  # the epoch under way was lost, the two before kept
    for name in ("buffers.npz", "result.npz", "result_frames.npz", "checkpoints/search.npz"):
        a, b = _npz(root / "whole" / name), _npz(root / "cut" / name)
        assert sorted(a) == sorted(b), name
        for key in a:
            if key.endswith("meta") or key.endswith("stats"):  # wall times
                continue
            np.testing.assert_array_equal(b[key], a[key], err_msg=f"{name}: {key}")
    ckpt = _npz(root / "cut" / "checkpoints/search.npz")
    assert ckpt["recovery/tracker/targets/forward/frames"].size > 0  # B_track wrote targets
    whole, cut = (json.loads((root / r / "result.json").read_text()) for r in ("whole", "cut"))
    assert cut["resumed_after_epoch"] == 2 and cut["epochs"] == 3
    assert cut["segments"] == whole["segments"]
    assert cut["searches"]["frames"] == whole["searches"]["frames"]  # the cache came back: nothing searched twice
    logs = [json.loads((root / r / "recovery_log.json").read_text()) for r in ("whole", "cut")]
    assert [e["events"] for e in logs[1]] == [e["events"] for e in logs[0]]


def test_the_checkpoint_holds_plain_arrays_only(runs):
    root, _ = runs
    arrays = _npz(root / "cut" / "checkpoints/search.npz")  # allow_pickle=False
    assert {a.dtype.kind for a in arrays.values()} <= set("biufU")
    meta = json.loads(str(arrays["meta"]))
    assert meta["schema"] == "repho.search_recovery/1" and meta["progress"]["budget_s"] == 600.0
    assert meta["epoch"] == 3 and len(meta["progress"]["log"]) == 3


def test_resuming_with_another_input_or_an_edited_config_is_one_line(runs, tmp_path, capsys):
    root, _ = runs
    other = tmp_path / "other.npz"
    save(generate_example().slice(1, FRAMES + 1), other)
    run = tmp_path / "run"
    shutil.copytree(root / "cut", run)
    assert main(["recover", str(other), "--out", str(run), "--resume", "--no-video"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "search.npz: fingerprint: written for another input" in err
    config = json.loads((run / "config.json").read_text())
    config["recovery"]["m"] = 2
    (run / "config.json").write_text(json.dumps(config))
    assert main(["recover", str(root / "ex.npz"), "--out", str(run), "--resume", "--no-video"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "written with another config" in err


def test_resume_refuses_another_tracker_and_starts_over_without_a_checkpoint(runs, tmp_path, capsys):
    root, _ = runs
    clip = root / "ex.npz"
    assert main(["recover", str(clip), "--out", str(root / "cut"), "--resume", "--tracker", "ppo"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "checkpoint is of the sampling tracker" in err
    cfg = resolve("cpu", parse_overrides([f"{k}={v}" for k, v in SMALL.items()]))
    create(tmp_path / "fresh", cfg, clip)  # a run killed in its first epoch: config.json, no checkpoint
    assert main(["recover", str(clip), "--out", str(tmp_path / "fresh"), "--resume", "--epochs", "1",
                 "--no-video"]) == 0
    assert "no checkpoint yet (the run stopped in its first epoch); starting it again" in capsys.readouterr().out
    summary = json.loads((tmp_path / "fresh" / "result.json").read_text())
    assert summary["epochs"] == 1 and summary["resumed_after_epoch"] is None


def test_the_time_already_spent_counts_against_the_budget(runs, tmp_path):
    root, _ = runs
    run = tmp_path / "run"
    shutil.copytree(root / "cut", run)
    arrays = _npz(run / "checkpoints/search.npz")
    meta = json.loads(str(arrays["meta"]))
    meta["progress"]["elapsed_s"] = 600.0  # all of the run's 600 s
    arrays["meta"] = np.array(json.dumps(meta))
    np.savez(run / "checkpoints/search.npz", **arrays)
    assert main(["recover", str(root / "ex.npz"), "--out", str(run), "--resume", "--epochs", "5", "--no-video"]) == 0
    summary = json.loads((run / "result.json").read_text())
    assert (summary["epochs"], summary["stopped_by"], summary["budget_s"]) == (3, "budget", 600.0)
    assert summary["wall_s"] >= 600.0
