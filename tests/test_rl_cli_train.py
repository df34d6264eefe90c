"""``repho train`` end to end on the built-in example (tiny run): run folder, result files, resume."""

import json
import os
import signal
import subprocess
import sys
import time

from repho.cli.main import main
from repho.rl.checkpoint import load_checkpoint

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


def test_sigterm_saves_a_checkpoint_that_resume_continues(tmp_path):
    # what a cluster scheduler does before it stops a job: SIGTERM, handled as Ctrl-C
    seq = tmp_path / "example.npz"
    assert main(["example", "--out", str(seq)]) == 0
    run = tmp_path / "run"
    cmd = [sys.executable, "-m", "repho.cli.main", "train", str(seq), "--out", str(run), "--epochs", "100000", *TINY]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "OMP_NUM_THREADS": "1"})
    deadline = time.monotonic() + 240
    while not (run / "checkpoints" / "epoch_00002.pt").is_file():
        assert proc.poll() is None and time.monotonic() < deadline, proc.stderr.read() if proc.poll() is not None else "timeout"
        time.sleep(0.2)
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=120) == 130
    assert "interrupted" in proc.stderr.read()
    saved = load_checkpoint(run / "checkpoints" / "last.pt", restore_rng=False)["extra"]["epoch"]
    assert saved >= 2
    assert main(["train", str(seq), "--out", str(run), "--resume", "--epochs", str(saved + 1)]) == 0
    assert json.loads((run / "result.json").read_text())["epochs"] == saved + 1
