"""``repho train``: one PPO policy on one sequence with baseline RSI starts, in a run folder.

The env comes from a :class:`repho.pipeline.problem.TrainingProblem` (the real one is built by
:func:`repho.pipeline.tracking_problem.build_problem`; tests pass a toy one). Every
``rl.checkpoint_every`` epochs a policy-only snapshot ``epoch_NNNNN.pt`` and the full ``last.pt``
(optimisers, runner, RNGs) are written (atomic), ``last.pt`` again at the end and on Ctrl-C; ``resume`` continues
from ``checkpoints/last.pt`` bit-exactly on CPU; ``init`` starts from another run's policy (pi_pre).
At the end the policy is rolled out deterministically from frame 0 and the fraction of frames
tracked before an S.6 failure goes to ``result.json``.
"""

from __future__ import annotations

import dataclasses
import random
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch

from repho.pipeline import run_folder
from repho.pipeline.init_policy import init_policy_state
from repho.pipeline.problem import TrainingProblem
from repho.pipeline.run_folder import RunFolder, store_config, write_result
from repho.pipeline.run_result import RESULT_NPZ
from repho.presets import RunConfig, to_json
from repho.rl.checkpoint import load_checkpoint, save_checkpoint
from repho.rl.evaluate import track_from
from repho.rl.ppo import PPOAgent
from repho.rl.runner import EpochStats, Progress, Runner
from repho.rl.samplers import UniformStartSampler

POLICY = "policy"
"""Name of the single policy in checkpoints written by ``repho train``."""

def train(
    problem: TrainingProblem, folder: RunFolder, cfg: RunConfig, resume: bool = False, init: Path | None = None,
    on_progress: Callable[[Progress], None] | None = None, budget_s: float | None = None,
) -> dict[str, Any]:
    """Train to ``cfg.rl.max_epochs`` epochs (or until ``budget_s`` seconds of this call have passed),
    evaluate from frame 0, write ``result.json`` (and the run result files) and return the result."""
    from torch.utils.tensorboard import SummaryWriter

    rl = cfg.rl
    _seed(rl.seed)
    env = problem.make_env(rl.num_envs)
    agent = PPOAgent(env.obs_dim, env.action_dim, rl)
    states = problem.reference_states(1)
    sampler = UniformStartSampler(states, 0, problem.num_frames - 2)
    runner = Runner(env, agent, sampler, rl, direction=1)
    if resume:
        payload = load_checkpoint(folder.last_checkpoint)
        agent.load_state_dict(payload["agents"][POLICY])
        runner.load_state_dict(payload["runners"][POLICY])
    else:
        if init is not None:
            agent.load_state_dict(init_policy_state(init, cfg), policy_only=True)
        runner.start()

    writer = SummaryWriter(str(folder.tensorboard_dir), purge_step=runner.epoch if resume else None)

    def save(path: Path, policy_only: bool = False) -> None:
        agents = {POLICY: agent.policy_state_dict() if policy_only else agent.state_dict()}
        runners = {} if policy_only else {POLICY: runner.state_dict()}
        save_checkpoint(path, agents, runners, {"epoch": runner.epoch, "config": to_json(cfg)})

    def on_epoch(stats: EpochStats, progress: Progress) -> None:
        for key, value in stats.scalars.items():
            writer.add_scalar(key, value, stats.epoch)
        if stats.epoch % rl.checkpoint_every == 0:
            save(folder.epoch_checkpoint(stats.epoch), policy_only=True)
            save(folder.last_checkpoint)
        if on_progress is not None:
            on_progress(progress)

    started = time.monotonic()

    def out_of_time(stats: EpochStats) -> bool:
        return budget_s is not None and time.monotonic() - started + stats.seconds > budget_s

    try:
        runner.train(rl.max_epochs, on_epoch, stop=out_of_time)
    except KeyboardInterrupt:
        save(folder.last_checkpoint)
        writer.close()
        raise
    save(folder.last_checkpoint)

    recorder = problem.output() if problem.output is not None else None
    tracked = track_from(problem.make_eval_env(), agent, states[0], problem.num_frames, start_frame=0, direction=1,
                         record=None if recorder is None else recorder.record)
    if recorder is not None:
        recorder.write(folder.root, tracked, states[0])
    result = {
        "epochs": runner.epoch,
        "from_frame_0": dataclasses.asdict(tracked),
        "fraction_tracked_from_frame_0": tracked.fraction_tracked,
        "network_precision": agent.precision,
    }
    writer.add_scalar("eval/fraction_tracked_from_frame_0", tracked.fraction_tracked, runner.epoch)
    writer.close()
    write_result(folder, result)
    return result


def set_max_epochs(folder: RunFolder, cfg: RunConfig, epochs: int) -> RunConfig:
    """``cfg`` with ``rl.max_epochs = epochs``, stored back into the folder (``--epochs`` on a resume)."""
    return store_config(folder, dataclasses.replace(cfg, rl=dataclasses.replace(cfg.rl, max_epochs=epochs)))


def _seed(seed: int) -> None:
    torch.manual_seed(seed)
    np.random.seed(seed)
    random.seed(seed)


EVAL_SHARE = 0.1
"""Share of a benchmark budget kept for the frame-0 evaluation and the result files."""


def run_for_benchmark(input_path: Path, run_dir: Path, budget_s: float, init: Path | None, cfg: RunConfig) -> None:
    """The ``baseline`` benchmark method on PPO (docs/architecture.md): RSI-trained PPO, within ``budget_s``.

    A finished folder is left alone; an unfinished one with a checkpoint is resumed; one that never
    reached its first checkpoint starts over.
    """
    from repho.pipeline.tracking_problem import build_problem

    started = time.monotonic()
    run_dir = Path(run_dir)
    folder = run_folder.RunFolder(run_dir)
    if (run_dir / RESULT_NPZ).is_file():
        return
    resume = folder.last_checkpoint.is_file()
    if resume:
        folder, cfg = run_folder.reopen(run_dir)
    else:
        for stale in (folder.config_path, folder.meta_path):
            stale.unlink(missing_ok=True)
        folder = run_folder.create(run_dir, cfg, Path(input_path))
    problem = build_problem(Path(input_path), None, cfg)
    left = budget_s * (1.0 - EVAL_SHARE) - (time.monotonic() - started)
    train(problem, folder, cfg, resume=resume, init=None if resume else init, budget_s=max(left, 0.0))
