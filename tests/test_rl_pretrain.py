"""``repho pretrain`` end to end: a short ``repho track`` run of the example, its controls replayed
bit-exactly as demonstrations, a cloned policy that ``repho train --init`` and ``repho recover
--init`` start from, and one-line errors for bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest
from policy_checks import PRIOR_PARTS, assert_same_policy

from repho.cli.main import main
from repho.data.example import generate_example
from repho.data.sequence import save
from repho.presets import resolve
from repho.rl.checkpoint import load_checkpoint

FRAMES = 10
SMALL_SEARCH = ["--set", "control.samples=16", "--set", "control.elites=4", "--set", "control.window=3",
                "--set", "control.lookahead=3", "--set", "control.rounds=2"]
NETS = {"rl.actor_hidden": [32], "rl.critic_hidden": [32]}
NET_SET = [x for k, v in NETS.items() for x in ("--set", f"{k}={json.dumps(v)}")]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("pretrain")
    seq = root / "ex10.npz"
    save(generate_example().slice(0, FRAMES), seq)
    track = root / "track"
    # seed 1: the search moves off the reference from step 3 on (seed 0 keeps the zero plan here)
    assert main(["track", str(seq), "--out", str(track), "--seed", "1", "--no-video", *SMALL_SEARCH]) == 0
    out = root / "pre"
    assert main(["pretrain", str(track), "--out", str(out), "--epochs", "30", "--dagger-rounds", "1", *NET_SET,
                 *SMALL_SEARCH]) == 0
    return root, seq, track, out


def test_writes_a_policy_and_its_report(runs):
    root, seq, track, out = runs
    rep = json.loads((out / "pretrain.json").read_text())
    assert rep["pairs"] == FRAMES - 1 and rep["pairs_train"] + rep["pairs_held_out"] == FRAMES - 1
    (replay,) = rep["replays"]
    assert replay["bit_exact"] and replay["max_state_deviation"] == 0.0 and replay["exact_steps"] == FRAMES - 1
    assert replay["terminated_steps"] == 0 and replay["resynced_steps"] == 0 and rep["clipped_share"] == 0.0
    assert rep["held_out_action_rmse_before"] > 0 and len(rep["held_out_curve"]) == 30
    with np.load(track / "controls.npz") as c:  # the search did move off the reference
        assert np.abs(c["targets"]).max() > 0
    ckpt = load_checkpoint(out / "checkpoints" / "last.pt", restore_rng=False)
    assert sorted(ckpt["agents"]) == ["policy"] and ckpt["runners"] == {}
    assert sorted(ckpt["agents"]["policy"]) == ["action_dim", "actor", "critic", "normalizer", "obs_dim"]
    # the saved policy is the one cloned after the DAgger round: its normaliser saw the training share of all pairs
    assert 0 < float(ckpt["agents"]["policy"]["normalizer"]["count"]) < rep["dagger_rounds"][0]["pairs_after"]
    (dagger,) = rep["dagger_rounds"]
    labelled = dagger["runs"][0]["pairs_labelled"]
    assert labelled >= 1 and dagger["pairs_after"] == FRAMES - 1 + labelled  # the round added labelled pairs
    (closed,) = rep["closed_loop"]
    assert closed["start_frame"] == 0 and closed["frames_available"] == FRAMES - 1
    assert 0 <= closed["frames_tracked"] <= FRAMES - 1
    for name in ("config.json", "run.json"):
        assert (out / name).is_file()


def test_train_and_recover_start_from_it(runs, tmp_path):
    from repho.pipeline.recover import recover
    from repho.pipeline.recovery_problem import build_recovery_problem
    from repho.pipeline.run_folder import create
    from repho.pipeline.tracking_problem import build_problem
    from repho.pipeline.train import train

    root, seq, track, out = runs
    ckpt = out / "checkpoints" / "last.pt"
    expected = load_checkpoint(ckpt, restore_rng=False)["agents"]["policy"]
    zero = resolve("cpu", {**NETS, "rl.num_envs": 2, "rl.horizon": 4, "rl.minibatch_size": 8, "rl.max_epochs": 0,
                           "rl.seed": 9})
    tr = create(tmp_path / "train", zero, seq)
    train(build_problem(seq, None, zero), tr, zero, init=ckpt)
    rec = create(tmp_path / "rec", zero, seq)
    from repho.data.sequence import load

    recover(build_recovery_problem(load(seq), zero), rec, zero, init=ckpt, render=False)
    started = load_checkpoint(rec.last_checkpoint, restore_rng=False)["agents"]
    trained = load_checkpoint(tr.last_checkpoint, restore_rng=False)["agents"]
    assert_same_policy(expected, (trained["policy"], started["forward"], started["backward"]))


def _error(capsys, args) -> str:
    capsys.readouterr()
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("repho: error:") and "\n" not in err and "Traceback" not in err
    return err


def test_the_seed_sets_the_network_init_and_the_split(runs, tmp_path):
    root, seq, track, out = runs
    reps = {}
    for seed in (None, 0, 3):
        folder = tmp_path / f"s{seed}"
        extra = [] if seed is None else ["--seed", str(seed)]
        assert main(["pretrain", str(track), "--out", str(folder), "--epochs", "5", *extra, *NET_SET, *SMALL_SEARCH]) == 0
        reps[seed] = json.loads((folder / "pretrain.json").read_text())
        cfg = json.loads((folder / "config.json").read_text())
        assert reps[seed]["bc"]["seed"] == cfg["rl"]["seed"] == (0 if seed is None else seed)
    # the preset's seed is 0: the same clone; seed 3 another init and split
    assert reps[None]["held_out_action_rmse_after"] == reps[0]["held_out_action_rmse_after"]
    assert reps[3]["held_out_action_rmse_before"] != reps[0]["held_out_action_rmse_before"]


def test_bad_input_is_a_one_line_error(runs, tmp_path, capsys):
    root, seq, track, out = runs
    assert "missing" in _error(capsys, ["pretrain", str(tmp_path), "--out", str(tmp_path / "a")])
    assert "not a folder" in _error(capsys, ["pretrain", str(tmp_path / "none"), "--out", str(tmp_path / "b")])
    assert "already holds a run" in _error(capsys, ["pretrain", str(track), "--out", str(out)])
    # tracked with 2 physics substeps, cloned for 4: the controls would not replay
    assert "scene/sim" in _error(capsys, ["pretrain", str(track), "--out", str(tmp_path / "c"), "--set", "sim.substeps=4"])
    for name in ("a", "b", "c"):
        assert not (tmp_path / name).exists()  # nothing written for a refused input


def test_prior_file_reproduces_its_actions_and_starts_train(runs, tmp_path):
    from repho.pipeline.init_policy import init_policy_state
    from repho.pipeline.run_folder import create
    from repho.pipeline.tracking_problem import build_problem
    from repho.pipeline.train import train
    from repho.rl.prior import actor_means, load_prior, policy_spaces

    root, seq, track, out = runs
    cfg = resolve("cpu", NETS)
    prior = load_prior(out / "prior.npz")
    assert prior.meta["spaces"] == json.loads(json.dumps(policy_spaces(cfg)))
    made = prior.meta["made"]
    assert made["clips"] == ["ex10.npz"] and made["track_runs"] == ["track"] and made["pairs"] == FRAMES - 1
    assert "/" not in json.dumps(made["clips"] + made["track_runs"])  # no paths of this machine
    pairs = json.loads((out / "pretrain.json").read_text())["dagger_rounds"][-1]["pairs_after"]
    assert prior.check_obs.shape == (min(8, pairs), policy_spaces(cfg)["observation_dim"])
    np.testing.assert_array_equal(actor_means(prior.policy_state, prior.check_obs, cfg.rl), prior.check_actions)
    assert 0 < made["float16_action_change_max"] < 1e-2
    # the checkpoint's policy and the prior differ only by the float16 rounding of the weights
    ckpt = load_checkpoint(out / "checkpoints" / "last.pt", restore_rng=False)["agents"]["policy"]
    for name, w in ckpt["actor"].items():
        np.testing.assert_array_equal(prior.policy_state["actor"][name].numpy(), w.half().float().numpy())
    zero = resolve("cpu", {**NETS, "rl.num_envs": 2, "rl.horizon": 4, "rl.minibatch_size": 8, "rl.max_epochs": 0})
    tr = create(tmp_path / "train", zero, seq)
    train(build_problem(seq, None, zero), tr, zero, init=out / "prior.npz")
    started = load_checkpoint(tr.last_checkpoint, restore_rng=False)["agents"]["policy"]
    assert_same_policy(init_policy_state(out / "prior.npz", zero), (started,), PRIOR_PARTS)


def test_a_prior_of_other_spaces_is_refused_in_one_line(runs, tmp_path, capsys):
    root, seq, track, out = runs
    err = _error(capsys, ["train", str(seq), "--out", str(tmp_path / "t"), "--init", str(out / "prior.npz"), *NET_SET,
                          "--set", "task.observation.future_offsets=[1]"])
    assert "policy spaces differ" in err and "observation" in err
    assert not (tmp_path / "t").exists()
    err = _error(capsys, ["train", str(seq), "--out", str(tmp_path / "u"), "--init", str(out / "prior.npz")])
    assert "policy spaces differ" in err and "networks.actor_hidden" in err


def test_a_track_run_of_an_earlier_config_pretrains_when_its_physics_matches(runs, tmp_path, capsys):
    import shutil

    root, seq, track, out = runs
    old = tmp_path / "old_track"
    shutil.copytree(track, old)
    cfg = json.loads((old / "config.json").read_text())
    del cfg["control"]["cost"]["contact_point"]  # a key added after the run was made
    del cfg["search_recovery"]["restart_min_length"]
    (old / "config.json").write_text(json.dumps(cfg))
    assert main(["pretrain", str(old), "--out", str(tmp_path / "p"), "--epochs", "2", *NET_SET]) == 0
    del cfg["scene"]["friction"]  # but the physics must be complete: its controls replay only in it
    (old / "config.json").write_text(json.dumps(cfg))
    err = _error(capsys, ["pretrain", str(old), "--out", str(tmp_path / "q"), *NET_SET])
    assert "scene" in err and "missing keys" in err and "friction" in err
