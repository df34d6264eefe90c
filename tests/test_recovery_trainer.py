"""The recovery trainer on the toy env: buffers fill, adaptive mode starts, Alg. 3 runs, exact resume."""

from __future__ import annotations

import copy

import numpy as np
import torch
from recovery_toy_env import ToyRecoveryEnv

from repho.recovery.config import RecoveryConfig
from repho.recovery.trainer import RecoveryTrainer
from repho.rl.config import PPOConfig
from repho.rl.ppo import PPOAgent

T = 40


def make(cfg: RecoveryConfig, seed: int = 0) -> RecoveryTrainer:
    ppo = PPOConfig(num_envs=8, horizon=16, minibatch_size=64, mini_epochs=1, actor_hidden=(16,),
                    critic_hidden=(16,), max_episode_length=30, seed=seed, init_log_std=-1.5)
    torch.manual_seed(seed)
    envs = {d: ToyRecoveryEnv(8, T) for d in (1, -1)}
    infer_envs = {d: ToyRecoveryEnv(1, T) for d in (1, -1)}
    agents = {1: PPOAgent(envs[1].obs_dim, envs[1].action_dim, ppo)}
    agents[-1] = PPOAgent(envs[1].obs_dim, envs[1].action_dim, ppo)
    agents[-1].load_state_dict(agents[1].state_dict())
    kin = {d: envs[1].kinematic.copy() for d in (1, -1)}
    tr = RecoveryTrainer(envs, infer_envs, agents, kin, ppo, cfg)
    tr.start()
    return tr


CFG = RecoveryConfig(traverse_rsi_epochs=2, l_valid_1=3, l_valid_2=5, m=2, n1=2, n2=4, cross_period=2, track_period=3)


def test_trainer_fills_buffers_switches_mode_and_runs_alg3():
    tr = make(CFG)
    events = []
    for _ in range(6):
        rep = tr.train_epoch()
        events += rep.events
    f, b = tr.learners[1], tr.learners[-1]
    assert any("forward: adaptive" in e for e in events) and any("backward: adaptive" in e for e in events)
    assert any(e.startswith("cross update") for e in events)
    assert any(e.startswith("tracking target") for e in events)
    assert f.bufs.self_.length.max() > 0 and b.bufs.self_.length.max() > 0
    # backward buffer: frame 0 can never have a length (nothing below it), forward: frame T-1
    assert b.bufs.self_.length[0].max() == 0 and f.bufs.self_.length[T - 1].max() == 0
    # only the cross update writes slot 3, and with the opponent's direction as writer
    for lr in (f, b):
        w = lr.bufs.self_.writer
        assert set(np.unique(w[:, 2]).tolist()) <= {0, -lr.direction}
        assert set(np.unique(w[:, :2]).tolist()) <= {0, lr.direction}
    assert "forward/buffer/mean_L" in rep.scalars and "backward/loss/actor" in rep.scalars
    assert f.env.contact_table.shape == (T, 32)


def test_resume_from_checkpoint_is_exact():
    from repho.rl.checkpoint import rng_state, set_rng_state

    a = make(CFG)
    for _ in range(3):
        a.train_epoch()
    a.prepare_checkpoint()
    saved = copy.deepcopy(a.state_dict())  # agent state dicts share storage with the live networks
    rng = rng_state()
    for _ in range(4):
        a.train_epoch()

    b = make(CFG, seed=0)
    b.load_state_dict(saved)
    set_rng_state(rng)
    for _ in range(4):
        b.train_epoch()
    for d in (1, -1):
        for key in ("length", "ret", "state", "writer", "epoch"):
            assert np.array_equal(getattr(a.learners[d].bufs.self_, key), getattr(b.learners[d].bufs.self_, key)), key
        assert np.array_equal(a.learners[d].bufs.track.state, b.learners[d].bufs.track.state)
        pa = torch.nn.utils.parameters_to_vector(a.learners[d].agent.actor.parameters())
        pb = torch.nn.utils.parameters_to_vector(b.learners[d].agent.actor.parameters())
        assert torch.equal(pa, pb)


def test_a_checkpoint_with_an_empty_rsi_queue_loads(tmp_path):
    from repho.rl.checkpoint import load_checkpoint, save_checkpoint

    a = make(CFG)
    a.train_epoch()
    a.prepare_checkpoint()
    a.learners[-1].sampler.queue = np.zeros(0, dtype=np.int64)  # every frame of the traversal drawn
    state = a.state_dict()
    save_checkpoint(tmp_path / "c.pt", state["agents"], {}, {"learners": state["learners"]})
    learners = load_checkpoint(tmp_path / "c.pt", restore_rng=False)["extra"]["learners"]
    b = make(CFG)
    b.load_state_dict({**state, "learners": learners})
    assert b.learners[-1].sampler.queue.shape == (0,) and b.learners[-1].sampler.queue.dtype == np.int64
    np.testing.assert_array_equal(b.learners[1].sampler.queue, a.learners[1].sampler.queue)


def test_forward_only_trains_one_direction_with_three_open_slots():
    tr = make(CFG.replace(forward_only=True))
    for _ in range(4):
        rep = tr.train_epoch()
    assert tuple(tr.learners) == (1,)
    assert not any(k.startswith("backward/") for k in rep.scalars)
    assert set(np.unique(tr.learners[1].bufs.self_.writer).tolist()) <= {0, 1}
