"""Presets: paper() is Table S.3, cpu() keeps the method; JSON round trip, overrides, repho config."""

import json

import pytest

from repho.cli.main import main
from repho.errors import RephoError
from repho.presets import PRESETS, from_json, parse_overrides, resolve, to_json
from repho.rl.config import PPOConfig


def test_paper_is_table_s3():
    c = PPOConfig.paper()
    assert (c.gamma, c.gae_lambda, c.entropy_coef, c.actor_lr, c.critic_lr) == (0.99, 0.95, 0.0, 2e-5, 1e-4)
    assert (c.minibatch_size, c.horizon, c.bounds_loss_coef, c.max_episode_length, c.max_epochs) == (
        16384, 32, 10.0, 300, 2000)
    assert c.num_envs == 1024 and c.clip_epsilon == 0.2 and not c.learn_std
    assert c.lr_schedule == "constant" and c.actor_output_gain == 1.0  # InterMimic: constant rate, default init


def test_cpu_keeps_the_method():
    paper, cpu = PPOConfig.paper(), PPOConfig.cpu()
    for name in ("gamma", "gae_lambda", "entropy_coef", "actor_lr", "critic_lr", "horizon", "bounds_loss_coef",
                 "clip_epsilon", "mini_epochs", "max_episode_length", "learn_std", "init_log_std"):
        assert getattr(cpu, name) == getattr(paper, name), name
    assert (cpu.num_envs * cpu.horizon) // cpu.minibatch_size == (paper.num_envs * paper.horizon) // paper.minibatch_size


@pytest.mark.parametrize("name", PRESETS)
def test_json_round_trip(name):
    cfg = resolve(name)
    assert from_json(to_json(cfg)) == cfg


def test_overrides_are_typed_and_checked():
    cfg = resolve("cpu", parse_overrides(["rl.num_envs=32", "rl.actor_hidden=[64,64]", "task.action.mode=absolute"]))
    assert cfg.rl.num_envs == 32 and cfg.rl.actor_hidden == (64, 64) and cfg.task.action.mode == "absolute"
    with pytest.raises(RephoError, match="rl.num_envz"):
        resolve("cpu", {"rl.num_envz": 3})
    with pytest.raises(RephoError, match="expected an integer"):
        resolve("cpu", {"rl.num_envs": "many"})
    with pytest.raises(RephoError, match="minibatch_size"):
        resolve("cpu", {"rl.num_envs": 3})
    with pytest.raises(RephoError, match="max_episode_length"):
        resolve("cpu", {"rl.max_episode_length": 100})
    with pytest.raises(RephoError, match="preset"):
        resolve("gpu")


def test_repho_config_json(capsys):
    assert main(["config", "--preset", "paper", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["rl"]["minibatch_size"] == 16384 and data["rl"]["actor_lr"] == 2e-5
    assert main(["config", "--preset", "cpu", "--set", "rl.seed=5"]) == 0
    assert "rl.seed: 5" in capsys.readouterr().out


def test_physics_step_of_each_preset_keeps_the_30hz_control_step():
    paper, cpu = resolve("paper"), resolve("cpu")
    # Table S.1: sim dt 1/60 split into 2 PhysX substeps = 1/120 s steps, 4 per 1/30 s control step
    assert (paper.scene.timestep, paper.sim.substeps) == (1.0 / 120.0, 4)
    assert (cpu.scene.timestep, cpu.sim.substeps) == (1.0 / 60.0, 2)
    for cfg in (paper, cpu):
        assert abs(cfg.scene.timestep * cfg.sim.substeps - 1.0 / 30.0) < 1e-12
