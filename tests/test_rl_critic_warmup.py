"""Critic warm-up (rl.critic_warmup_epochs) and the frozen normaliser (rl.freeze_normalizer) on the
toy env: during the warm-up only the critic moves (the actor, its optimiser, its rate and the
normaliser are bit-identical), after it both move; a resume in the middle continues the count."""

import pytest
import torch
from rl_toy_env import ToyTrackingEnv
from test_rl_pipeline_train import OVERRIDES, _actor, _problem

from repho.errors import RephoError
from repho.pipeline import run_folder
from repho.pipeline.train import train
from repho.presets import resolve
from repho.rl.checkpoint import load_checkpoint
from repho.rl.config import PPOConfig
from repho.rl.ppo import PPOAgent
from repho.rl.runner import Runner
from repho.rl.samplers import UniformStartSampler


def _runner(**overrides) -> tuple[Runner, PPOAgent]:
    cfg = PPOConfig(num_envs=8, horizon=16, minibatch_size=64, mini_epochs=2, actor_hidden=(32,), critic_hidden=(32,),
                    max_episode_length=10, lr_schedule="adaptive", seed=3, **overrides)
    torch.manual_seed(cfg.seed)
    env = ToyTrackingEnv(cfg.num_envs)
    agent = PPOAgent(env.obs_dim, env.action_dim, cfg)
    runner = Runner(env, agent, UniformStartSampler(env.reference_states(), 0, env.num_frames - 2), cfg)
    runner.start()
    return runner, agent


def _copy(module: torch.nn.Module) -> dict[str, torch.Tensor]:
    return {k: v.detach().clone() for k, v in module.state_dict().items()}


def _same(before: dict[str, torch.Tensor], module: torch.nn.Module) -> bool:
    return all(torch.equal(before[k], v) for k, v in module.state_dict().items())


def test_warmup_epochs_step_only_the_critic_then_both():
    runner, agent = _runner(critic_warmup_epochs=2)
    agent.normalizer.update(torch.randn(5, agent.obs_dim))  # statistics as an --init would bring
    actor, critic, norm, lr = _copy(agent.actor), _copy(agent.critic), _copy(agent.normalizer), agent.actor_lr
    for epoch in (1, 2):
        stats = runner.train_epoch()
        assert stats.epoch == epoch and stats.scalars["update/actor_trained"] == 0.0
        assert "loss/critic" in stats.scalars and "kl" not in stats.scalars
        assert _same(actor, agent.actor) and _same(norm, agent.normalizer) and agent.actor_lr == lr
        assert not agent.actor_opt.state  # Adam never stepped: no moments
        assert not _same(critic, agent.critic)
    critic = _copy(agent.critic)
    stats = runner.train_epoch()
    assert stats.scalars["update/actor_trained"] == 1.0 and "kl" in stats.scalars
    assert not _same(actor, agent.actor) and not _same(critic, agent.critic) and not _same(norm, agent.normalizer)
    assert agent.actor_opt.state


def test_no_warmup_trains_the_actor_from_the_first_epoch():
    runner, agent = _runner()
    actor = _copy(agent.actor)
    assert runner.train_epoch().scalars["update/actor_trained"] == 1.0
    assert not _same(actor, agent.actor)


def test_freeze_normalizer_keeps_the_statistics_after_the_warmup():
    runner, agent = _runner(critic_warmup_epochs=1, freeze_normalizer=True)
    agent.normalizer.update(torch.randn(5, agent.obs_dim))
    norm, actor = _copy(agent.normalizer), _copy(agent.actor)
    runner.train(3)
    assert _same(norm, agent.normalizer) and not _same(actor, agent.actor)


def test_negative_warmup_is_refused():
    with pytest.raises(RephoError, match="critic_warmup_epochs"):
        resolve("cpu", {"rl.critic_warmup_epochs": -1})


def test_resume_in_the_warmup_continues_the_count(tmp_path):
    values = {**OVERRIDES, "rl.max_epochs": 5, "rl.checkpoint_every": 1, "rl.critic_warmup_epochs": 3}
    source_cfg = resolve("cpu", {**OVERRIDES, "rl.max_epochs": 2})
    source = run_folder.create(tmp_path / "pre", source_cfg, tmp_path / "in.npz")
    train(_problem(), source, source_cfg)
    init = source.epoch_checkpoint(2)
    cfg = resolve("cpu", values)
    full = run_folder.create(tmp_path / "full", cfg, tmp_path / "in.npz")
    train(_problem(), full, cfg, init=init)

    cut = run_folder.create(tmp_path / "cut", cfg, tmp_path / "in.npz")

    def interrupt(progress):
        if progress.epoch == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        train(_problem(), cut, cfg, init=init, on_progress=interrupt)
    folder, stored = run_folder.reopen(cut.root)
    train(_problem(), folder, stored, resume=True)

    start = _actor(init)
    for run in (full, cut):
        for epoch in (1, 2, 3):  # warm-up: the --init actor, bit for bit, also across the resume
            assert all(torch.equal(start[k], v) for k, v in _actor(run.epoch_checkpoint(epoch)).items()), epoch
        assert not all(torch.equal(start[k], v) for k, v in _actor(run.epoch_checkpoint(4)).items())
    for key, value in _actor(full.last_checkpoint).items():
        torch.testing.assert_close(_actor(cut.last_checkpoint)[key], value, rtol=0, atol=0)
    normalizer = load_checkpoint(cut.epoch_checkpoint(3), restore_rng=False)["agents"]["policy"]["normalizer"]
    loaded = load_checkpoint(init, restore_rng=False)["agents"]["policy"]["normalizer"]
    assert all(torch.equal(loaded[k], v) for k, v in normalizer.items())
