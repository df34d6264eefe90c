"""PD replay of a reference (no policy): rollout arrays, S.6 failure frames, the CLI report."""

from __future__ import annotations

import json

import numpy as np

from repho.cli.main import main
from repho.data.sequence import save
from repho.pipeline.replay import failure_frames, pd_replay
from repho.sim.config import SimConfig
from repho.sim.mujoco_cpu import MujocoCPUBackend
from repho.sim.state import StateLayout
from repho.task.config import TaskConfig
from repho.task.terminations import RULES
from sim_fixtures import example_scene, example_sequence


def test_pd_replay_starts_at_the_reference_and_reports_rules():
    seq = example_sequence().slice(0, 30)
    scene = example_scene()
    layout = StateLayout.from_scene(scene)
    backend = MujocoCPUBackend(scene, 1, SimConfig(num_threads=1))
    rollout, ref_qpos = pd_replay(seq, backend, layout)
    assert rollout.qpos.shape == ref_qpos.shape == (30, layout.nq)
    np.testing.assert_allclose(rollout.qpos[0], ref_qpos[0], atol=1e-12)
    np.testing.assert_allclose(rollout.joints[0], seq.joint_positions()[0], atol=1e-5)
    assert rollout.finite.all()
    first, _ = failure_frames(seq, rollout, TaskConfig())
    assert set(first) == set(RULES)
    assert first["joints"] is None or first["joints"] > 0  # frame 0 is the reference itself


def test_replay_cli_writes_json(tmp_path, capsys):
    path = save(example_sequence().slice(0, 12), tmp_path / "clip.npz")
    code = main(["replay", str(path), "--out", str(tmp_path / "out"), "--no-video", "--json"])
    assert code == 0
    printed = json.loads(capsys.readouterr().out)
    report = json.loads((tmp_path / "out" / "replay.json").read_text())
    assert printed["frames"] == report["frames"] == 12
    assert set(report["first_failure"]) == set(RULES)
    assert 0 < report["frames_until_failure"] <= 12
    assert not (tmp_path / "out" / "replay.mp4").exists()


def test_bench_cli_reports_both_rates(capsys):
    code = main(["bench", "--envs", "2", "--steps", "1", "--repeats", "1", "--threads", "1", "--json"])
    assert code == 0
    payload = json.loads(capsys.readouterr().out)
    (row,) = payload["results"]
    assert row["num_envs"] == 2
    for key in ("raw_physics_steps_per_s", "backend_physics_steps_per_s", "ratio", "cpu_ratio"):
        assert row[key] > 0
    assert row["backend_physics_steps_per_s"] == 2 * row["backend_control_steps_per_s"]
