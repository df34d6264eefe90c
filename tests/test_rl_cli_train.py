"""``repho train`` end to end on the built-in example (tiny run): run folder, result files, resume."""

import json

from repho.cli.main import main

TINY = ["--set", "rl.num_envs=2", "--set", "rl.horizon=4", "--set", "rl.minibatch_size=8", "--set", "rl.mini_epochs=1",
        "--set", "rl.actor_hidden=[32]", "--set", "rl.critic_hidden=[32]", "--set", "rl.checkpoint_every=1"]


def test_repho_train_example(tmp_path):
    seq = tmp_path / "example.npz"
    assert main(["example", "--out", str(seq)]) == 0
    run = tmp_path / "run"
    assert main(["train", str(seq), "--out", str(run), "--epochs", "1", "--json", *TINY]) == 0
    result = json.loads((run / "result.json").read_text())
    assert result["epochs"] == 1
    for name in ("config.json", "run.json", "result.json", "result.npz", "result_frames.npz", "input.npz",
                 "checkpoints/last.pt", "checkpoints/epoch_00001.pt"):
        assert (run / name).is_file(), name
    assert main(["train", str(seq), "--out", str(run), "--resume", "--epochs", "2"]) == 0
    assert json.loads((run / "result.json").read_text())["epochs"] == 2
    assert main(["train", str(seq), "--out", str(run)]) == 2  # exists: a one-line user error



def test_repho_train_stops_at_the_time_budget(tmp_path):
    seq = tmp_path / "example.npz"
    assert main(["example", "--out", str(seq)]) == 0
    run = tmp_path / "run"
    # 10000 epochs would take hours; a 1-second budget stops after the first epoch or so.
    assert main(["train", str(seq), "--out", str(run), "--epochs", "10000", "--budget-minutes", "0.02", *TINY]) == 0
    result = json.loads((run / "result.json").read_text())
    assert 1 <= result["epochs"] < 10000
