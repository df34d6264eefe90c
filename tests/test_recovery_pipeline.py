"""End to end on MuJoCo: a tiny sequence, tiny networks, few envs; every output file; one full
checkpoint and small policy snapshots; exact resume; --init from a snapshot; CLI."""

from __future__ import annotations

import dataclasses
import json
import os

import numpy as np
import pytest
from policy_checks import assert_same_policy
from task_kinematic_backend import standing_sequence

from repho.data.sequence import load
from repho.pipeline.recover import recover
from repho.pipeline.recovery_problem import build_recovery_problem
from repho.pipeline.run_folder import create, reopen
from repho.pipeline.run_result import read_run_result
from repho.presets import resolve
from repho.rl.checkpoint import load_checkpoint

GL = bool(os.environ.get("MUJOCO_GL"))
"""Rendering needs an OpenGL backend chosen before MuJoCo loads (MUJOCO_GL=egl / osmesa)."""

OVERRIDES = {
    "rl.num_envs": 4, "rl.horizon": 6, "rl.minibatch_size": 12, "rl.mini_epochs": 1, "rl.actor_hidden": [16],
    "rl.critic_hidden": [16], "rl.max_epochs": 3, "rl.checkpoint_every": 1, "recovery.traverse_rsi_epochs": 1,
    "recovery.l_valid_1": 2, "recovery.l_valid_2": 4, "recovery.m": 1, "recovery.n1": 2, "recovery.n2": 3,
    "recovery.cross_period": 2, "recovery.track_period": 2,
}


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    root = tmp_path_factory.mktemp("recover")
    seq = standing_sequence(12)
    cfg = resolve("cpu", OVERRIDES)
    folder = create(root / "run", cfg, root / "in.npz")
    problem = build_recovery_problem(seq, cfg)
    summary = recover(problem, folder, cfg, render=GL)
    return folder, cfg, problem, summary


def test_writes_every_output(run):
    folder, cfg, problem, summary = run
    root = folder.root
    for name in ("result.npz", "result_frames.npz", "input.npz", "segments.json", "buffers.npz", "buffers_L.png",
                 "result.json", "checkpoints/last.pt", "checkpoints/epoch_00002.pt",
                 "intermediate/epoch_00002/segments.json", "intermediate/epoch_00002/result.npz"):
        assert (root / name).is_file(), name
    assert any((root / "tb").iterdir())
    assert (root / "recover.mp4").is_file() == GL
    assert summary["epochs"] == 3 and summary["stopped_by"] == "max_epochs"
    res = read_run_result(root)
    assert res.output.num_frames == 12 and res.simulated.shape == (12,)
    seg = json.loads((root / "segments.json").read_text())
    assert seg["segments"][0]["start"] == 0 and seg["segments"][-1]["end"] == 11
    assert seg["failure_reference"] == "kinematic input"
    with np.load(root / "buffers.npz") as b:
        assert b["forward/self/length"].shape == (12, 3) and b["backward/self/writer"].shape == (12, 3)
        assert b["forward/self/length"].max() > 0
    # frames the simulation did not produce are the input exactly
    inp = load(root / "input.npz")
    np.testing.assert_array_equal(res.output.root_pos[~res.simulated], inp.root_pos[~res.simulated])


def test_one_full_checkpoint_and_small_policy_snapshots(run):
    folder, cfg, problem, summary = run
    files = sorted(p.name for p in folder.checkpoint_dir.iterdir())
    assert files == ["epoch_00001.pt", "epoch_00002.pt", "last.pt"]  # checkpoint_every=1, 3 epochs
    full = load_checkpoint(folder.last_checkpoint, restore_rng=False)
    assert "actor_opt" in full["agents"]["forward"] and full["runners"] and "learners" in full["extra"]
    full_bytes = folder.last_checkpoint.stat().st_size
    for epoch in (1, 2):
        path = folder.epoch_checkpoint(epoch)
        snap = load_checkpoint(path, restore_rng=False)
        assert sorted(snap["agents"]) == ["backward", "forward"] and snap["runners"] == {}
        for policy in snap["agents"].values():
            assert sorted(policy) == ["action_dim", "actor", "critic", "normalizer", "obs_dim"]
        assert snap["extra"]["epoch"] == epoch and "learners" not in snap["extra"]
        # Adam keeps two moments per parameter, so the full checkpoint holds every network weight
        # three times (plus buffers, runners); a copy of it (the old epoch file) fails this
        assert 3 * path.stat().st_size < full_bytes


def test_recover_and_train_init_from_a_snapshot(run, tmp_path):
    from repho.data.sequence import save
    from repho.pipeline.tracking_problem import build_problem
    from repho.pipeline.train import train

    folder, cfg, problem, summary = run
    snapshot = folder.epoch_checkpoint(2)
    expected = load_checkpoint(snapshot, restore_rng=False)["agents"]["forward"]
    zero = resolve("cpu", {**OVERRIDES, "rl.max_epochs": 0, "rl.seed": 9})
    rec = create(tmp_path / "rec", zero, tmp_path / "in.npz")
    recover(problem, rec, zero, init=snapshot, render=False)
    seq_path = tmp_path / "in.npz"
    save(standing_sequence(12), seq_path)
    tr = create(tmp_path / "train", zero, seq_path)
    train(build_problem(seq_path, None, zero), tr, zero, init=snapshot)
    started = load_checkpoint(rec.last_checkpoint, restore_rng=False)["agents"]
    trained = load_checkpoint(tr.last_checkpoint, restore_rng=False)["agents"]
    assert_same_policy(expected, (started["forward"], started["backward"], trained["policy"]))


def test_resume_from_last_pt_matches_the_uninterrupted_run(tmp_path):
    import torch

    seq = standing_sequence(12)
    cfg4 = resolve("cpu", {**OVERRIDES, "rl.max_epochs": 4, "rl.checkpoint_every": 2})
    problem = build_recovery_problem(seq, cfg4)
    full = create(tmp_path / "full", cfg4, tmp_path / "in.npz")
    recover(problem, full, cfg4, render=False)
    cfg2 = dataclasses.replace(cfg4, rl=dataclasses.replace(cfg4.rl, max_epochs=2))
    cut = create(tmp_path / "cut", cfg2, tmp_path / "in.npz")
    recover(problem, cut, cfg2, render=False)
    cut, _ = reopen(cut.root)
    recover(problem, cut, cfg4, resume=True, render=False)
    a = load_checkpoint(full.last_checkpoint, restore_rng=False)
    b = load_checkpoint(cut.last_checkpoint, restore_rng=False)
    assert a["extra"]["epoch"] == b["extra"]["epoch"] == 4
    for name in ("forward", "backward"):
        for key, value in a["agents"][name]["actor"].items():
            torch.testing.assert_close(b["agents"][name]["actor"][key], value, rtol=0, atol=0)
        for key, value in a["extra"]["learners"][name]["buffers"].items():
            np.testing.assert_array_equal(b["extra"]["learners"][name]["buffers"][key], value, err_msg=key)


def test_resume_continues_from_the_checkpoint(run):
    folder, cfg, problem, summary = run
    folder2, cfg2 = reopen(folder.root)
    cfg2 = dataclasses.replace(cfg2, rl=dataclasses.replace(cfg2.rl, max_epochs=4))
    s2 = recover(problem, folder2, cfg2, resume=True, render=False)
    assert s2["epochs"] == 4


def test_cli_registers_recover_and_demo():
    from typer.testing import CliRunner

    from repho.cli.main import build_app

    app = build_app()
    out = CliRunner().invoke(app, ["recover", "--help"])
    assert out.exit_code == 0 and "--no-adaptive-sampling" in out.output and "--forward-only" in out.output
    assert CliRunner().invoke(app, ["demo", "--help"]).exit_code == 0


def test_init_policy_from_train_or_recover_checkpoints(tmp_path):
    from repho.errors import RephoError
    from repho.pipeline.init_policy import init_policy_state
    from repho.presets import resolve
    from repho.rl.checkpoint import save_checkpoint

    cfg = resolve("cpu")

    save_checkpoint(tmp_path / "train.pt", {"policy": {"w": 1}}, {}, {})
    save_checkpoint(tmp_path / "recover.pt", {"forward": {"w": 2}, "backward": {"w": 3}}, {}, {})
    save_checkpoint(tmp_path / "other.pt", {"x": {}}, {}, {})
    assert init_policy_state(tmp_path / "train.pt", cfg) == {"w": 1}
    assert init_policy_state(tmp_path / "recover.pt", cfg) == {"w": 2}
    with pytest.raises(RephoError, match="agents"):
        init_policy_state(tmp_path / "other.pt", cfg)


def test_mujoco_adapter_targets_and_time_reversal(run):
    import torch

    folder, cfg, problem, summary = run
    env = problem.open_envs()(1, 1, cfg.task)  # a fresh reference: the run above rewrote its own
    ref = env.env.reference
    k = problem.kinematic_states(1)
    np.testing.assert_allclose(ref.body_pos[0].numpy(), problem.kinematic_check.joints, atol=1e-6)
    state = k[3:4].copy()
    layout = env.env.backend.layout
    state[0, layout.qpos.start + layout.root_qpos + 2] += 0.1  # lift the pelvis 10 cm
    before_b = ref.body_pos[1, 3].clone()
    before_f = ref.body_pos[0, 3].clone()
    env.set_tracking_target(np.array([3]), state, 1)
    assert torch.allclose(ref.body_pos[0, 3, :, 2], before_f[:, 2] + 0.1, atol=1e-5)
    assert torch.equal(ref.body_pos[1, 3], before_b)  # the backward targets are untouched
    rev = env.time_reversed(k[:2])
    v = env.velocity_columns
    np.testing.assert_array_equal(rev[:, v], -k[:2, v])
    np.testing.assert_array_equal(np.delete(rev, np.arange(k.shape[1])[v], axis=1),
                                  np.delete(k[:2], np.arange(k.shape[1])[v], axis=1))
    assert np.array_equal(problem.kinematic_states(-1)[:, v], -k[:, v])
