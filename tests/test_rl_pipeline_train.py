"""pipeline.train on the toy problem: run folder contents, periodic checkpoints, Ctrl-C save,
resume to the same parameters as an uninterrupted run, --init from another run, the frame-0 result."""

import json

import pytest
import torch
from rl_toy_env import ToyTrackingEnv

from repho.errors import RephoError
from repho.pipeline import run_folder
from repho.pipeline.problem import TrainingProblem
from repho.pipeline.train import train
from repho.presets import resolve
from repho.rl.checkpoint import load_checkpoint
from repho.rl.precision import native_bf16

OVERRIDES = {"rl.num_envs": 8, "rl.horizon": 8, "rl.minibatch_size": 32, "rl.mini_epochs": 1, "rl.max_epochs": 4,
             "rl.checkpoint_every": 2, "rl.actor_hidden": [16], "rl.critic_hidden": [16], "rl.seed": 4}


def _problem():
    ref = ToyTrackingEnv(1)
    return TrainingProblem(make_env=ToyTrackingEnv, make_eval_env=lambda: ToyTrackingEnv(1),
                           reference_states=lambda d: ref.reference_states(), num_frames=ref.num_frames, output=None)


def _actor(path):
    return load_checkpoint(path, restore_rng=False)["agents"]["policy"]["actor"]


def test_run_folder_checkpoints_and_result(tmp_path):
    cfg = resolve("cpu", OVERRIDES)
    folder = run_folder.create(tmp_path / "run", cfg, tmp_path / "input.npz")
    result = train(_problem(), folder, cfg)
    assert result["epochs"] == 4
    assert 0.0 <= result["fraction_tracked_from_frame_0"] <= 1.0
    # the cpu preset's rl.precision=auto, resolved on this machine
    assert result["network_precision"] == ("bfloat16" if native_bf16(torch.device("cpu")) else "float32")
    for p in (folder.config_path, folder.meta_path, folder.result_path, folder.last_checkpoint,
              folder.epoch_checkpoint(2), folder.epoch_checkpoint(4)):
        assert p.is_file(), p
    assert any(folder.tensorboard_dir.iterdir())
    meta = json.loads(folder.meta_path.read_text())
    assert meta["git_commit"] and meta["starts"][0]["command"]
    with pytest.raises(RephoError, match="--resume"):
        run_folder.create(folder.root, cfg, tmp_path / "input.npz")


def test_ctrl_c_saves_and_resume_matches_uninterrupted(tmp_path):
    cfg = resolve("cpu", OVERRIDES)
    full = run_folder.create(tmp_path / "full", cfg, tmp_path / "in.npz")
    train(_problem(), full, cfg)

    cut = run_folder.create(tmp_path / "cut", cfg, tmp_path / "in.npz")

    def interrupt(progress):
        if progress.epoch == 3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        train(_problem(), cut, cfg, on_progress=interrupt)
    assert load_checkpoint(cut.last_checkpoint, restore_rng=False)["extra"]["epoch"] == 3
    folder, stored = run_folder.reopen(cut.root)
    assert stored == cfg
    train(_problem(), folder, stored, resume=True)
    for key, value in _actor(full.last_checkpoint).items():
        torch.testing.assert_close(_actor(cut.last_checkpoint)[key], value, rtol=0, atol=0)
    assert len(json.loads(folder.meta_path.read_text())["starts"]) == 2


def test_init_starts_from_another_policy(tmp_path):
    cfg = resolve("cpu", {**OVERRIDES, "rl.max_epochs": 2})
    first = run_folder.create(tmp_path / "a", cfg, tmp_path / "in.npz")
    train(_problem(), first, cfg)
    cfg0 = resolve("cpu", {**OVERRIDES, "rl.max_epochs": 0, "rl.seed": 9})
    second = run_folder.create(tmp_path / "b", cfg0, tmp_path / "in.npz")
    train(_problem(), second, cfg0, init=first.epoch_checkpoint(2))  # a policy-only snapshot
    for key, value in _actor(first.last_checkpoint).items():
        torch.testing.assert_close(_actor(second.last_checkpoint)[key], value, rtol=0, atol=0)
    snapshot = load_checkpoint(first.epoch_checkpoint(2), restore_rng=False)
    assert "actor_opt" not in snapshot["agents"]["policy"] and snapshot["runners"] == {}


def test_budget_stops_training_early(tmp_path):
    cfg = resolve("cpu", {**OVERRIDES, "rl.max_epochs": 1000})
    folder = run_folder.create(tmp_path / "run", cfg, tmp_path / "in.npz")
    result = train(_problem(), folder, cfg, budget_s=0.0)
    assert result["epochs"] == 1 and folder.result_path.is_file()
