"""``repho pretrain``: a PPO policy cloned from ``repho track`` runs (the paper's pi_pre, docs/learning.md).

Each track run folder gives one demonstration: its ``controls.npz`` (PD targets, states, frames,
direction) replayed through a 1-env :class:`repho.task.env.TrackingEnv` of its ``input.npz``
(:mod:`repho.rl.demonstrations`), then :func:`repho.rl.bc.clone_demonstrations` fits one agent to
all of them. Outputs in the run folder (besides config.json and run.json of
:mod:`repho.pipeline.run_folder`):

| file | content |
|---|---|
| checkpoints/last.pt | agents ``{policy: networks + normaliser}`` (policy only, like ``repho train``'s epoch snapshots): ``repho train --init`` and ``repho recover --tracker ppo --init`` start from it |
| pretrain.json | pairs, held-out action error before / after, clipped share, replay exactness per run, seconds |
"""

from __future__ import annotations

import dataclasses
import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from repho.data.sequence import HOISequence, load
from repho.errors import RephoError, input_error
from repho.pipeline.run_folder import RunFolder
from repho.pipeline.track import CONTROLS_NPZ, CONTROLS_SCHEMA, build_track_problem
from repho.pipeline.train import POLICY
from repho.presets import RunConfig, from_json, to_json
from repho.rl.bc import BCReport, clone_demonstrations
from repho.rl.checkpoint import save_checkpoint
from repho.rl.config import BCConfig
from repho.rl.demonstrations import Demonstration, actions_for_targets, next_reference_hinges, replay_demonstration
from repho.rl.ppo import PPOAgent
from repho.sim.factory import make_backend
from repho.task.env import TrackingEnv
from repho.utils.atomic import write_text_atomic
from repho.utils.config_json import to_dict

PRETRAIN_JSON = "pretrain.json"
INPUT_NPZ = "input.npz"


@dataclass(frozen=True, eq=False)
class TrackRun:
    """What a ``repho track`` run folder holds for a demonstration."""

    root: Path
    """The run folder."""
    sequence: HOISequence
    """Its ``input.npz``: the input at the control rate, as it was tracked."""
    config: RunConfig
    """Its ``config.json``."""
    targets: np.ndarray
    """(n - 1, 153) float64 PD targets of every control step."""
    states: np.ndarray
    """(n, S) tracked states, the start state first."""
    frames: np.ndarray
    """(n,) reference frame of each state."""
    direction: int
    """+1 forward, -1 backward."""


def load_track_run(root: Path) -> TrackRun:
    """Read a track run folder; a missing or inconsistent file is a one-line :class:`RephoError`."""
    root = Path(root)
    if not root.is_dir():
        raise input_error(root, None, "not a folder (give a `repho track` run folder)")
    for name in (CONTROLS_NPZ, INPUT_NPZ, "config.json"):
        if not (root / name).is_file():
            raise input_error(root, name, "missing: not a finished `repho track` run folder")
    path = root / CONTROLS_NPZ
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except (OSError, ValueError) as exc:
        raise input_error(path, None, f"not a readable npz ({exc})") from None
    for key in ("schema", "targets", "states", "frames", "direction"):
        if key not in data:
            raise input_error(path, key, "missing")
    if str(data["schema"]) != CONTROLS_SCHEMA:
        raise input_error(path, "schema", f"{str(data['schema'])!r}, expected {CONTROLS_SCHEMA!r}")
    targets, states = np.asarray(data["targets"], np.float64), np.asarray(data["states"], np.float64)
    frames, direction = np.asarray(data["frames"], np.int64), int(data["direction"])
    n = frames.shape[0]
    if n < 2 or targets.shape != (n - 1, 153) or states.shape[0] != n:
        raise input_error(path, "targets", f"shapes targets {targets.shape}, states {states.shape}, frames {frames.shape} "
                                           "do not fit (n - 1, 153), (n, S), (n,) with n >= 2")
    if direction not in (1, -1) or np.any(np.diff(frames) != direction):
        raise input_error(path, "frames", f"do not advance by the direction ({direction}) each step")
    config = from_json((root / "config.json").read_text(), str(root / "config.json"))
    return TrackRun(root, load(root / INPUT_NPZ), config, targets, states, frames, direction)


def check_same_physics(run: TrackRun, cfg: RunConfig) -> None:
    """The run was simulated with the scene and physics of ``cfg`` (thread settings aside: the
    backend is bit-exact for any); otherwise its controls do not replay."""
    ignore = {"num_threads": cfg.sim.num_threads, "persistent": cfg.sim.persistent}
    if run.config.scene != cfg.scene or dataclasses.replace(run.config.sim, **ignore) != cfg.sim:
        raise input_error(run.root / "config.json", "scene/sim",
                          f"differ from the {cfg.preset} preset's: its controls would not replay; "
                          "track and pretrain with the same --preset and scene/sim --set values")


def demonstration_of(run: TrackRun, cfg: RunConfig) -> tuple[Demonstration, dict[str, Any]]:
    """The run replayed through the env of ``cfg`` (its task, action mode), and what the replay gave."""
    check_same_physics(run, cfg)
    problem = build_track_problem(run.sequence, cfg)
    if run.frames.max() >= problem.reference.num_frames:
        raise input_error(run.root / CONTROLS_NPZ, "frames", f"reach frame {run.frames.max()}, the input has "
                                                            f"{problem.reference.num_frames}")
    if run.states.shape[1] != problem.layout.state_dim:
        raise input_error(run.root / CONTROLS_NPZ, "states", f"{run.states.shape[1]} wide, the scene's state is "
                                                            f"{problem.layout.state_dim}")
    env = TrackingEnv(make_backend(problem.scene, 1, cfg.sim), problem.reference, cfg.task)
    try:
        fit = actions_for_targets(run.targets, next_reference_hinges(env, run.frames, run.direction), cfg.task.action,
                                  env.action_dim)
        demo = replay_demonstration(env, run.states[0], run.frames, run.direction, fit.actions)
    finally:
        env.backend.close()
    deviation = float(np.abs(demo.states - run.states).max())
    report = {
        "run": str(run.root),
        "direction": "forward" if run.direction == 1 else "backward",
        "frames": [int(run.frames[0]), int(run.frames[-1])],
        "pairs": demo.num_pairs,
        "bit_exact": deviation == 0.0,
        "max_state_deviation": deviation,
        "exact_steps": int(fit.exact.sum()),
        "max_target_error_rad": fit.max_error,
        "clipped_entries": int(fit.clipped.sum()),
        "clipped_steps": int(fit.clipped.any(axis=1).sum()),
        "terminated_steps": int(demo.terminated.sum()),
        "mean_reward": float(demo.rewards.mean()),
    }
    return demo, report


def check_runs(runs: list[TrackRun], cfg: RunConfig) -> None:
    """At least one run, all of one direction, all simulated with ``cfg``'s physics."""
    if not runs:
        raise RephoError("pretrain: give at least one `repho track` run folder")
    if len({r.direction for r in runs}) > 1:
        raise RephoError("pretrain: the runs track both directions; a policy tracks one (pretrain each apart)")
    for run in runs:
        check_same_physics(run, cfg)


def pretrain(loaded: list[TrackRun], folder: RunFolder, cfg: RunConfig, bc: BCConfig) -> dict[str, Any]:
    """Clone one policy from the track runs (:func:`load_track_run`) into ``folder``; returns the
    pretrain.json dict."""
    started = time.perf_counter()
    check_runs(loaded, cfg)
    pairs = [demonstration_of(r, cfg) for r in loaded]
    demos = [d for d, _ in pairs]
    torch.manual_seed(cfg.rl.seed)
    np.random.seed(cfg.rl.seed)
    agent = PPOAgent(demos[0].obs.shape[1], demos[0].actions.shape[1], cfg.rl)
    report = clone_demonstrations(agent, demos, bc)
    save_checkpoint(folder.last_checkpoint, {POLICY: agent.policy_state_dict()}, {},
                    {"epoch": 0, "config": to_json(cfg), "bc": to_dict(bc)})
    result = summary(demos, [r for _, r in pairs], report, cfg, bc, agent)
    result["track_runs"] = [str(r.root) for r in loaded]
    result["checkpoint"] = str(folder.last_checkpoint)
    result["seconds"] = round(time.perf_counter() - started, 2)
    write_text_atomic(folder.root / PRETRAIN_JSON, json.dumps(result, indent=2) + "\n")
    return result


def summary(demos: list[Demonstration], replays: list[dict[str, Any]], report: BCReport, cfg: RunConfig,
            bc: BCConfig, agent: PPOAgent) -> dict[str, Any]:
    """The pretrain.json numbers (action errors also in radians: x ``task.action.scale``)."""
    actions = np.concatenate([d.actions for d in demos])
    scale = cfg.task.action.scale
    return {
        "direction": "forward" if demos[0].direction == 1 else "backward",
        "action_mode": cfg.task.action.mode,
        "action_dim": int(actions.shape[1]),
        "pairs": int(actions.shape[0]),
        "pairs_train": report.pairs_train,
        "pairs_held_out": report.pairs_held_out,
        "held_out_action_rmse_before": _number(report.action_rmse_before),
        "held_out_action_rmse_after": _number(report.action_rmse_after),
        "held_out_action_rmse_before_rad": _number(report.action_rmse_before * scale),
        "held_out_action_rmse_after_rad": _number(report.action_rmse_after * scale),
        "train_action_rmse_after": _number(report.train_action_rmse_after),
        "held_out_value_rmse_before": _number(report.value_rmse_before),
        "held_out_value_rmse_after": _number(report.value_rmse_after),
        "clipped_share": float((np.abs(actions) > cfg.task.action.clip).mean()),
        "beyond_bounds_share": float((np.abs(actions) > cfg.rl.bounds_soft_limit).mean()),
        "replays": replays,
        "bc_seconds": round(report.seconds, 2),
        "held_out_curve": [_number(v) for v in report.held_out_curve],
        "network_precision": agent.precision,
        "bc": to_dict(bc),
    }


def _number(value: float) -> float | None:
    """JSON has no NaN: None where nothing was measured (no held-out pairs)."""
    return None if not np.isfinite(value) else float(value)
