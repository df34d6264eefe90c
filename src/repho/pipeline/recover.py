"""``repho recover``: the RePHO recovery of one sequence in a run folder (S.3, Alg. 2-3).

Two policies (forward, backward) start from the same initial policy (``--init``: another run's
policy, else one random initialisation copied to both) and are trained side by side by
:class:`repho.recovery.trainer.RecoveryTrainer`. One full checkpoint ``checkpoints/last.pt`` (both
policies, optimisers, buffers, samplers, runners, RNG states), rewritten atomically every
``rl.checkpoint_every`` epochs, at the end, on Ctrl-C (after the current epoch; a second Ctrl-C
aborts) and when the time budget runs out; ``resume`` continues from it exactly. Each periodic
checkpoint also leaves a policy-only snapshot ``checkpoints/epoch_NNNNN.pt`` (both directions'
networks and normalisers, no optimisers, buffers or runners), which ``--init`` of ``repho recover``
and ``repho train`` read; so a run folder keeps one full checkpoint however long it trains.

Outputs in the run folder (besides config.json, run.json, tb/):

| file | content |
|---|---|
| checkpoints/last.pt | the full, resumable checkpoint (the latest one only) |
| checkpoints/epoch_NNNNN.pt | policy-only snapshot at each periodic checkpoint |
| result.npz, result_frames.npz, input.npz | the run result contract (docs/architecture.md) |
| segments.json | simulated frame ranges and the S.6 rule that ended each (like Table S.5) |
| buffers.npz | per frame and slot: L, R, writer direction, epoch, for each buffer and direction |
| buffers_L.png | heatmap of L (frames x slots, both directions) |
| recover.mp4 | input and result side by side (needs OpenGL: MUJOCO_GL=egl or osmesa) |
| intermediate/epoch_NNNNN/ | segments.json and result.npz of the result at each checkpoint |
"""

from __future__ import annotations

import contextlib
import json
import random
import signal
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from repho.data.sequence import HOISequence, save
from repho.errors import RephoError
from repho.pipeline.init_policy import init_policy_state
from repho.pipeline.recovery_problem import EnvFactory, RecoveryProblem, result_task_config
from repho.pipeline.run_folder import RunFolder, write_result
from repho.pipeline.run_result import write_run_result
from repho.presets import RunConfig, to_json
from repho.recovery.buffers import FORWARD, direction_name, to_arrays
from repho.recovery.plots import close_figure, length_heatmap
from repho.recovery.result import RecoveryResult, merge_fallback, recover_result
from repho.recovery.tracker import PolicyTracker
from repho.recovery.trainer import RecoveryEpoch, RecoveryTrainer
from repho.rl.checkpoint import load_checkpoint, save_checkpoint, set_rng_state
from repho.rl.ppo import PPOAgent
from repho.utils.atomic import atomic_path, write_text_atomic

SEGMENTS_JSON = "segments.json"
BUFFERS_NPZ = "buffers.npz"
HEATMAP_PNG = "buffers_L.png"
VIDEO_MP4 = "recover.mp4"


@dataclass
class RecoverProgress:
    """Shown to the user after each epoch."""

    epoch: int
    """Epochs completed."""
    max_epochs: int
    """Epochs planned."""
    seconds: float
    """Wall time of the last epoch."""
    mean_length: dict[str, float] = field(default_factory=dict)
    """Mean stored L per direction."""
    events: list[str] = field(default_factory=list)
    """Mode switches and Alg. 3 updates of this epoch."""
    elapsed_s: float = 0.0
    """Wall time since the run (or this resume) started."""
    budget_s: float | None = None
    """The time budget, when the run has one (then it, not max_epochs, decides the end)."""


def recover(
    problem: RecoveryProblem, folder: RunFolder, cfg: RunConfig, resume: bool = False, init: Path | None = None,
    budget_s: float | None = None, on_progress: Callable[[RecoverProgress], None] | None = None,
    render: bool = True,
) -> dict[str, Any]:
    """Train until ``rl.max_epochs`` (or the budget / Ctrl-C), write the outputs and return result.json."""
    from torch.utils.tensorboard import SummaryWriter

    t_start = time.monotonic()
    rl = cfg.rl
    _seed(rl.seed)
    make_env = problem.open_envs()
    trainer = build_trainer(make_env, problem, cfg, init)
    result_env = make_env(FORWARD, 1, result_task_config(cfg.task, problem.num_frames))
    if resume:
        payload = load_checkpoint(folder.last_checkpoint, restore_rng=False)
        trainer.load_state_dict(trainer_state(payload))
        set_rng_state(payload["rng"])
    else:
        trainer.start()
    writer = SummaryWriter(str(folder.tensorboard_dir), purge_step=trainer.epoch if resume else None)

    def checkpoint(with_snapshot: bool) -> None:
        trainer.prepare_checkpoint()
        save_trainer(folder.last_checkpoint, trainer, cfg)
        if with_snapshot:
            save_policies(folder.epoch_checkpoint(trainer.epoch), trainer, cfg)

    stop = _StopFlag()
    epoch_s: list[float] = []
    stopped_by = "max_epochs"
    with stop.installed():
        while trainer.epoch < rl.max_epochs:
            report = trainer.train_epoch()
            epoch_s.append(report.seconds)
            _log_epoch(writer, report)
            if on_progress is not None:
                on_progress(_progress(trainer, report, rl.max_epochs, time.monotonic() - t_start, budget_s))
            if trainer.epoch % rl.checkpoint_every == 0 and trainer.epoch < rl.max_epochs:
                res = compute_result(problem, trainer, result_env, cfg)
                write_intermediate(folder, problem, res, trainer.epoch)
                _log_result(writer, trainer, res)
                checkpoint(with_snapshot=True)
            if stop.requested:
                stopped_by = "interrupted"
                break
            if budget_s is not None and _out_of_budget(t_start, budget_s, epoch_s):
                stopped_by = "budget"
                break
    res = compute_result(problem, trainer, result_env, cfg)
    _log_result(writer, trainer, res)
    checkpoint(with_snapshot=False)
    outputs = write_outputs(folder, problem, trainer, res, render)
    summary = {
        "run_folder": str(folder.root),
        "epochs": trainer.epoch,
        "stopped_by": stopped_by,
        "fraction_simulated": res.fraction_simulated,
        "segments": res.to_json()["segments"],
        "adaptive_mode": {direction_name(d): lr.sampler.adaptive for d, lr in trainer.learners.items()},
        "outputs": {k: str(v) for k, v in outputs.items()},
        "wall_s": time.monotonic() - t_start,
        "network_precision": trainer.agents[1].precision,
    }
    write_result(folder, summary)
    writer.close()
    return summary


def build_trainer(make_env: EnvFactory, problem: RecoveryProblem, cfg: RunConfig, init: Path | None) -> RecoveryTrainer:
    """Envs, agents (both directions from the same initial policy) and the trainer."""
    rl, rec = cfg.rl, cfg.recovery
    directions = (1,) if rec.forward_only else (1, -1)
    envs = {d: make_env(d, rl.num_envs, cfg.task) for d in directions}
    infer_envs = {d: make_env(d, 1, cfg.task) for d in directions}
    first = envs[1]
    agents = {1: PPOAgent(first.obs_dim, first.action_dim, rl)}
    if init is not None:
        agents[1].load_state_dict(init_policy_state(init, cfg), policy_only=True)
    if -1 in directions:
        agents[-1] = PPOAgent(first.obs_dim, first.action_dim, rl)
        agents[-1].load_state_dict(agents[1].state_dict(), policy_only=True)
    kin = {d: problem.kinematic_states(d) for d in directions}
    return RecoveryTrainer(envs, infer_envs, agents, kin, rl, rec)


def save_trainer(path: Path, trainer: RecoveryTrainer, cfg: RunConfig) -> None:
    """One checkpoint file: agents and runners where rl expects them, the rest in ``extra``."""
    state = trainer.state_dict()
    learners = {name: dict(ls) for name, ls in state["learners"].items()}
    runners = {name: ls.pop("runner") for name, ls in learners.items()}
    extra = {"epoch": state["epoch"], "directions": state["directions"], "learners": learners, "config": to_json(cfg)}
    save_checkpoint(path, state["agents"], runners, extra)


def save_policies(path: Path, trainer: RecoveryTrainer, cfg: RunConfig) -> None:
    """A policy-only snapshot: per direction the networks and normaliser (no optimisers, buffers,
    samplers or runners), the epoch and the config; enough to act or to ``--init``, not to resume."""
    agents = {direction_name(d): lr.agent.policy_state_dict() for d, lr in trainer.learners.items()}
    extra = {"epoch": trainer.epoch, "directions": list(trainer.directions), "config": to_json(cfg)}
    save_checkpoint(path, agents, {}, extra)


def trainer_state(payload: dict[str, Any]) -> dict[str, Any]:
    """Inverse of :func:`save_trainer`'s split."""
    extra = payload["extra"]
    learners = {name: {**ls, "runner": payload["runners"][name]} for name, ls in extra["learners"].items()}
    return {"epoch": extra["epoch"], "directions": extra["directions"], "agents": payload["agents"], "learners": learners}


def compute_result(problem: RecoveryProblem, trainer: RecoveryTrainer, env, cfg: RunConfig) -> RecoveryResult:
    """Forward inference from frame 0 with S.6 checked against the input (recovery/result.py)."""
    fwd = trainer.learners[FORWARD]
    tracker = PolicyTracker({FORWARD: env}, {FORWARD: fwd.agent}, problem.num_frames)
    return recover_result(tracker, fwd.bufs, fwd.kin, problem.kinematic_check, cfg.task.termination,
                          cfg.recovery.l_valid_1)


def output_sequence(problem: RecoveryProblem, res: RecoveryResult) -> HOISequence:
    """The result as a native sequence: simulated frames, the input on fallback frames."""
    return merge_fallback(problem.sequence_from_states(res.states), problem.sequence, res.simulated)


def write_intermediate(folder: RunFolder, problem: RecoveryProblem, res: RecoveryResult, epoch: int) -> None:
    """segments.json and result.npz of a checkpoint's result (not the run's result.npz, whose
    presence marks the run finished)."""
    root = folder.root / "intermediate" / f"epoch_{epoch:05d}"
    write_text_atomic(root / SEGMENTS_JSON, json.dumps(res.to_json(), indent=2) + "\n")
    save(output_sequence(problem, res), root / "result.npz")


def write_outputs(folder: RunFolder, problem: RecoveryProblem, trainer: RecoveryTrainer, res: RecoveryResult,
                  render: bool) -> dict[str, Path]:
    """Every final output file; returns name -> path."""
    root = folder.root
    out = output_sequence(problem, res)
    write_text_atomic(root / SEGMENTS_JSON, json.dumps(res.to_json(), indent=2) + "\n")
    arrays: dict[str, np.ndarray] = {}
    for lr in trainer.learners.values():
        arrays.update(to_arrays(lr.bufs, with_states=False))
    with atomic_path(root / BUFFERS_NPZ) as tmp:
        with open(tmp, "wb") as fh:
            np.savez(fh, **arrays)
    fig = length_heatmap([lr.bufs for lr in trainer.learners.values()], trainer.epoch)
    with atomic_path(root / HEATMAP_PNG) as tmp:
        fig.savefig(tmp, dpi=100, format="png")
    close_figure(fig)
    paths = {"segments": root / SEGMENTS_JSON, "buffers": root / BUFFERS_NPZ, "heatmap": root / HEATMAP_PNG}
    if render and problem.render_video is not None:
        try:
            paths["video"] = problem.render_video(res.states, root / VIDEO_MP4)
        except RephoError as exc:  # no OpenGL here: the run's results stand without the video
            print(f"repho: recover.mp4 not rendered: {exc}", flush=True)
    write_run_result(root, out, problem.sequence, res.simulated, res.hand_contact)
    paths["result"] = root / "result.npz"
    return paths


def _log_epoch(writer, report: RecoveryEpoch) -> None:
    for key, value in report.scalars.items():
        if np.isfinite(value):
            writer.add_scalar(key, value, report.epoch)
    for event in report.events:
        writer.add_text("recovery/events", event, report.epoch)


def _log_result(writer, trainer: RecoveryTrainer, res: RecoveryResult) -> None:
    writer.add_scalar("result/fraction_simulated", res.fraction_simulated, trainer.epoch)
    fig = length_heatmap([lr.bufs for lr in trainer.learners.values()], trainer.epoch)
    writer.add_figure("buffers/L", fig, trainer.epoch, close=True)


def _progress(trainer: RecoveryTrainer, report: RecoveryEpoch, max_epochs: int, elapsed_s: float,
              budget_s: float | None) -> RecoverProgress:
    mean_l = {direction_name(d): float(lr.bufs.self_.length.mean()) for d, lr in trainer.learners.items()}
    return RecoverProgress(trainer.epoch, max_epochs, report.seconds, mean_l, list(report.events), elapsed_s, budget_s)


def _out_of_budget(t_start: float, budget_s: float, epoch_s: list[float]) -> bool:
    """Stop when another epoch plus the final result (about 3 epochs' time) would pass the budget."""
    per_epoch = float(np.mean(epoch_s[-5:]))
    return time.monotonic() - t_start + 4 * per_epoch > budget_s


class _StopFlag:
    """First Ctrl-C (or SIGTERM): finish the epoch, checkpoint, write the outputs; second: abort."""

    def __init__(self) -> None:
        self.requested = False

    def _handler(self, signum, frame) -> None:
        if self.requested:
            raise KeyboardInterrupt
        self.requested = True
        print("\nrepho: stopping after this epoch (Ctrl-C again to abort)", flush=True)

    @contextlib.contextmanager
    def installed(self) -> Iterator[_StopFlag]:
        """SIGINT and SIGTERM (a cluster scheduler's preemption notice) go to :meth:`_handler`
        inside the block (not in a non-main thread, e.g. Ray)."""
        previous = {}
        for sig in (signal.SIGINT, signal.SIGTERM):
            try:
                previous[sig] = signal.signal(sig, self._handler)
            except ValueError:
                break
        try:
            yield self
        finally:
            for sig, handler in previous.items():
                signal.signal(sig, handler)


def _seed(seed: int) -> None:
    torch.manual_seed(seed)
    np.random.seed(seed)
    random.seed(seed)


def run_for_benchmark(input_path: Path, run_dir: Path, budget_s: float, init: Path | None, cfg: RunConfig) -> None:
    """``repho benchmark`` / ``repho batch`` entry on PPO (pipeline/methods.py): recover within ``budget_s``
    (a folder holding an unfinished run resumes with its stored config)."""
    from repho.data.loaders.registry import LoadOptions, load_sequence
    from repho.pipeline.recovery_problem import build_recovery_problem
    from repho.pipeline.run_folder import create, reopen

    run_dir = Path(run_dir)
    if (run_dir / "config.json").is_file() and (run_dir / "checkpoints" / "last.pt").is_file():
        folder, cfg = reopen(run_dir)
        resume = True
    else:
        folder = create(run_dir, cfg, Path(input_path))
        resume = False
    seq = load_sequence(Path(input_path), None, LoadOptions()).sequence
    recover(build_recovery_problem(seq, cfg), folder, cfg, resume=resume, init=init, budget_s=budget_s, render=False)
