"""The accelerator paths (``rl.device=cuda``): env, PPO update, train, resume, recovery, checkpoints.

The simulation stays on the CPU cores (MuJoCo); with ``rl.device=cuda`` the reference, the env's
observation / reward / termination math, the networks and the rollout storage live on the GPU. These
tests check that this split gives the same numbers as the CPU path and that every run file written
on a GPU reads back on a CPU machine.

They run for each device named in ``REPHO_TEST_DEVICES`` (comma separated, default ``cuda``) and skip
a device torch cannot use, so CI (no GPU) skips them. ``REPHO_TEST_DEVICES=cpu`` runs the same
checks with the CPU in the accelerator's place: that checks the tests themselves on a machine
without a GPU. ``bench/device_check.sh`` runs them on a GPU machine.
"""

from __future__ import annotations

import dataclasses
import json
import os

import numpy as np
import pytest
import torch
from task_kinematic_backend import standing_sequence
from test_recovery_pipeline import OVERRIDES as RECOVERY_TINY
from test_rl_cli_train import TINY

from repho.assets.config import SceneConfig
from repho.assets.scene import build_scene
from repho.cli.main import main
from repho.data.sequence import save
from repho.pipeline.recover import recover
from repho.pipeline.recovery_problem import build_recovery_problem
from repho.pipeline.run_folder import create
from repho.rl.checkpoint import load_checkpoint
from repho.rl.config import PPOConfig
from repho.rl.ppo import PPOAgent
from repho.presets import resolve
from repho.rl.storage import RolloutStorage
from repho.sim.config import SimConfig
from repho.sim.mujoco_cpu import MujocoCPUBackend
from repho.task.config import TaskConfig
from repho.task.env import TrackingEnv
from repho.task.reference import build_reference

DEVICES = [d.strip() for d in os.environ.get("REPHO_TEST_DEVICES", "cuda").split(",") if d.strip()]
"""Devices the accelerator paths are tested on (``REPHO_TEST_DEVICES``)."""


def _usable(device: str) -> bool:
    try:
        torch.zeros(1, device=device)
    except (RuntimeError, AssertionError):
        return False
    return True


pytestmark = pytest.mark.parametrize(
    "device",
    [pytest.param(d, marks=pytest.mark.skipif(not _usable(d), reason=f"torch cannot use device {d!r} here"))
     for d in DEVICES],
)

@pytest.fixture(scope="module")
def standing():
    seq = standing_sequence(24)
    return seq, build_scene(seq, SceneConfig())


def test_env_on_device_matches_the_cpu_env(standing, device):
    seq, scene = standing
    cfg = TaskConfig.cpu()
    envs = {}
    for where in ("cpu", device):
        ref = build_reference(seq, scene, cfg, where)
        envs[where] = TrackingEnv(MujocoCPUBackend(scene, 3, SimConfig(num_threads=1)), ref, cfg)
    frames = np.array([0, 7, 15])
    states = envs["cpu"].reference.kinematic_states(frames, 1)
    obs = {w: env.reset(np.arange(3), frames, states, 1) for w, env in envs.items()}
    assert obs[device].device.type == torch.device(device).type
    torch.testing.assert_close(obs[device].cpu(), obs["cpu"], atol=1e-4, rtol=1e-4)
    actions = 0.3 * torch.randn(3, 153, generator=torch.Generator().manual_seed(0))
    for _ in range(3):
        out = {w: env.step(actions.to(w)) for w, env in envs.items()}
        # the physics is the same CPU MuJoCo on both; only the float32 env math runs elsewhere
        torch.testing.assert_close(out[device].obs.cpu(), out["cpu"].obs, atol=2e-3, rtol=2e-3)
        torch.testing.assert_close(out[device].reward.cpu(), out["cpu"].reward, atol=1e-3, rtol=1e-3)
        assert torch.equal(out[device].done.cpu(), out["cpu"].done)
        for name, value in out["cpu"].info["reward_terms"].items():
            torch.testing.assert_close(out[device].info["reward_terms"][name].cpu(), value, atol=1e-3, rtol=1e-3)
    for env in envs.values():
        env.backend.close()


def test_ppo_update_on_device_matches_the_cpu_update(device):
    cfg = PPOConfig(num_envs=8, horizon=4, minibatch_size=16, mini_epochs=2, actor_hidden=(32,),
                    critic_hidden=(32,), precision="float32", lr_schedule="adaptive", desired_kl=0.01)
    gen = torch.Generator().manual_seed(1)
    batch = {"obs": torch.randn(4, 8, 10, generator=gen), "actions": torch.randn(4, 8, 3, generator=gen),
             "reward": torch.rand(4, 8, generator=gen), "done": torch.rand(4, 8, generator=gen) < 0.2}
    losses = {}
    actors = {}
    for where in ("cpu", device):
        torch.manual_seed(3)
        agent = PPOAgent(10, 3, dataclasses.replace(cfg, device=where))
        storage = RolloutStorage(4, 8, 10, 3, where)
        for t in range(4):
            obs = agent.normalize(batch["obs"][t].to(where), update=True)
            _, log_prob, mean = agent.act(obs)
            actions = batch["actions"][t].to(where)
            log_prob = agent.actor.log_prob(mean, actions)
            done = batch["done"][t].to(where)
            storage.add(t, obs, actions, log_prob, batch["reward"][t].to(where), done, done, mean)
        storage.values.copy_(agent.value(storage.obs.reshape(32, -1)).reshape(4, 8))
        storage.next_values[:-1] = storage.values[1:]
        storage.log_std.copy_(agent.actor.log_std.detach())
        torch.manual_seed(5)  # the minibatch permutations (sampling above used each device's generator)
        losses[where] = agent.update(storage)
        actors[where] = {k: v.cpu() for k, v in agent.actor.state_dict().items()}
    for key in ("loss/actor", "loss/critic", "kl"):
        assert losses[device][key] == pytest.approx(losses["cpu"][key], rel=1e-3, abs=1e-5), key
    # same minibatches (CPU permutations); Adam steps differ only by float32 reduction order
    for name, value in actors["cpu"].items():
        torch.testing.assert_close(actors[device][name], value, atol=1e-4, rtol=1e-3)


def test_train_resume_and_init_on_cpu_from_a_device_run(tmp_path, device):
    seq = tmp_path / "example.npz"
    assert main(["example", "--out", str(seq)]) == 0
    run = tmp_path / "run"
    on_device = [*TINY, "--set", f"rl.device={device}"]
    assert main(["train", str(seq), "--out", str(run), "--epochs", "2", "--json", *on_device]) == 0
    result = json.loads((run / "result.json").read_text())
    assert result["epochs"] == 2 and 0.0 <= result["fraction_tracked_from_frame_0"] <= 1.0
    assert main(["train", str(seq), "--out", str(run), "--resume", "--epochs", "3"]) == 0
    assert json.loads((run / "result.json").read_text())["epochs"] == 3
    payload = load_checkpoint(run / "checkpoints" / "last.pt", restore_rng=False)
    tensors = [v for v in payload["agents"]["policy"]["actor"].values() if isinstance(v, torch.Tensor)]
    assert all(t.device.type == "cpu" for t in tensors)  # read back on any machine
    # a policy trained on the accelerator starts a CPU run (--init, the paper's pi_pre)
    cpu_run = tmp_path / "cpu_run"
    assert main(["train", str(seq), "--out", str(cpu_run), "--epochs", "1", "--init",
                 str(run / "checkpoints" / "last.pt"), *TINY]) == 0


def test_recovery_on_device_writes_its_outputs(tmp_path, device):
    cfg = resolve("cpu", {**RECOVERY_TINY, "rl.device": device})
    seq = standing_sequence(12)
    save(seq, tmp_path / "in.npz")
    folder = create(tmp_path / "run", cfg, tmp_path / "in.npz")
    summary = recover(build_recovery_problem(seq, cfg), folder, cfg, render=False)
    assert summary is not None
    for name in ("result.json", "result.npz", "segments.json", "checkpoints/last.pt"):
        assert (folder.root / name).is_file(), name
