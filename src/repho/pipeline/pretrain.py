"""``repho pretrain``: a PPO policy cloned from ``repho track`` runs (the paper's pi_pre, docs/learning.md).

Each track run folder gives one demonstration: its ``controls.npz`` (PD targets, states, frames,
direction) replayed through a 1-env :class:`repho.task.env.TrackingEnv` of its ``input.npz``
(:mod:`repho.rl.demonstrations`), then :func:`repho.rl.bc.behaviour_clone` fits one agent to all
of them; optional DAgger rounds (:mod:`repho.rl.dagger`) add the policy's own states labelled by
short searches and clone a fresh agent on everything. Outputs in the run folder (besides config.json and run.json of
:mod:`repho.pipeline.run_folder`):

| file | content |
|---|---|
| checkpoints/last.pt | agents ``{policy: networks + normaliser}`` (policy only, like ``repho train``'s epoch snapshots): ``repho train --init`` and ``repho recover --tracker ppo --init`` start from it |
| prior.npz | the same policy as a data-only prior file (:mod:`repho.rl.prior`: the float16 actor and the normaliser, its spaces and how it was made): ``--init prior.npz`` |
| pretrain.json | pairs, held-out action error before / after, clipped share, replay exactness per run, the DAgger rounds, the final policy alone in closed loop from each run's start (frames before an S.6 failure), seconds |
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

from repho.assets.config import SceneConfig
from repho.control.candidates import make_simulator
from repho.control.search import SamplingTracker
from repho.data.sequence import HOISequence, load
from repho.errors import RephoError, input_error
from repho.pipeline.run_folder import RunFolder
from repho.pipeline.track import CONTROLS_NPZ, CONTROLS_SCHEMA, TrackProblem, build_track_problem
from repho.pipeline.train import POLICY
from repho.presets import RunConfig, config_sections, to_json
from repho.rl.bc import BCReport, behaviour_clone, demonstration_returns
from repho.rl.checkpoint import save_checkpoint
from repho.rl.config import BCConfig, DAggerConfig
from repho.rl.dagger import Labels, PolicyRollout, label_states, rollout_policy
from repho.rl.demonstrations import Demonstration, actions_for_targets, reached_hinges, replay_demonstration
from repho.rl.ppo import PPOAgent
from repho.rl.prior import actor_means, policy_spaces, save_prior
from repho.sim.factory import make_backend
from repho.task.env import TrackingEnv
from repho.utils.atomic import write_text_atomic
from repho.sim.config import SimConfig
from repho.utils.config_json import from_dict, to_dict

PRETRAIN_JSON = "pretrain.json"
PRIOR_NPZ = "prior.npz"
CHECK_PAIRS = 8
"""Demonstration observations stored in prior.npz with the actor's actions on them (its self-check)."""
INPUT_NPZ = "input.npz"


@dataclass(frozen=True, eq=False)
class TrackRun:
    """What a ``repho track`` run folder holds for a demonstration."""

    root: Path
    """The run folder."""
    sequence: HOISequence
    """Its ``input.npz``: the input at the control rate, as it was tracked."""
    scene: SceneConfig
    """The ``scene`` section of its ``config.json`` (what the replay depends on, with ``sim``)."""
    sim: SimConfig
    """The ``sim`` section of its ``config.json``."""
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
    scene, sim = physics_sections(root / "config.json")
    return TrackRun(root, load(root / INPUT_NPZ), scene, sim, targets, states, frames, direction)


def physics_sections(path: Path) -> tuple[SceneConfig, SimConfig]:
    """The ``scene`` and ``sim`` sections of a run's config.json, each read strictly. The other
    sections are not read, so a track run written by an earlier repho, whose other sections lack
    keys added since, still pretrains when its physics is this preset's."""
    where = str(path)
    data = config_sections(path.read_text(), where)
    for key in ("scene", "sim"):
        if key not in data:
            raise input_error(path, key, "missing")
    return from_dict(SceneConfig, data["scene"], f"{where}.scene"), from_dict(SimConfig, data["sim"], f"{where}.sim")


def check_same_physics(run: TrackRun, cfg: RunConfig) -> None:
    """The run was simulated with the scene and physics of ``cfg`` (thread settings aside: the
    backend is bit-exact for any); otherwise its controls do not replay."""
    ignore = {"num_threads": cfg.sim.num_threads, "persistent": cfg.sim.persistent}
    if run.scene != cfg.scene or dataclasses.replace(run.sim, **ignore) != cfg.sim:
        raise input_error(run.root / "config.json", "scene/sim",
                          f"differ from the {cfg.preset} preset's: its controls would not replay; "
                          "track and pretrain with the same --preset and scene/sim --set values")


def problem_of(run: TrackRun, cfg: RunConfig) -> TrackProblem:
    """Scene and reference of the run's input under ``cfg`` (its physics checked to be the run's)."""
    check_same_physics(run, cfg)
    problem = build_track_problem(run.sequence, cfg, prepared=True)
    if run.frames.max() >= problem.reference.num_frames or run.frames.min() < 0:
        raise input_error(run.root / CONTROLS_NPZ, "frames", f"reach frame {run.frames.max()}, the input has "
                                                            f"{problem.reference.num_frames}")
    if run.states.shape[1] != problem.layout.state_dim:
        raise input_error(run.root / CONTROLS_NPZ, "states", f"{run.states.shape[1]} wide, the scene's state is "
                                                            f"{problem.layout.state_dim}")
    return problem


def demonstration_of(run: TrackRun, problem: TrackProblem, cfg: RunConfig) -> tuple[Demonstration, dict[str, Any]]:
    """The run replayed through the env of ``cfg`` (its task, action mode), and what the replay gave."""
    env = eval_env(problem, cfg)
    try:
        fit = actions_for_targets(run.targets, reached_hinges(env, run.frames[1:], run.direction), cfg.task.action,
                                  env.action_dim)
        clip = cfg.task.action.clip  # a clipped label is the action the env applies
        demo = replay_demonstration(env, run.states[0], run.frames, run.direction, np.clip(fit.actions, -clip, clip),
                                    run.states)
    finally:
        env.backend.close()
    deviation = float(np.abs(demo.states - run.states).max())
    report = {
        "run": str(run.root),
        "direction": "forward" if run.direction == 1 else "backward",
        "frames": [int(run.frames[0]), int(run.frames[-1])],
        "pairs": demo.num_pairs,
        "bit_exact": deviation == 0.0 and not demo.resynced.any(),
        "max_state_deviation": deviation,
        "exact_steps": int(fit.exact.sum()),
        "max_target_error_rad": fit.max_error,
        "clipped_entries": int(fit.clipped.sum()),
        "clipped_steps": int(fit.clipped.any(axis=1).sum()),
        "resynced_steps": int(demo.resynced.sum()),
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


def pretrain(loaded: list[TrackRun], folder: RunFolder, cfg: RunConfig, bc: BCConfig, dagger_rounds: int = 0,
             dagger: DAggerConfig | None = None) -> dict[str, Any]:
    """Clone one policy from the track runs (:func:`load_track_run`) into ``folder``, then
    ``dagger_rounds`` DAgger rounds (each clones a fresh policy on all pairs so far); measure the
    final policy in closed loop from each run's start state; returns the pretrain.json dict."""
    started = time.perf_counter()
    check_runs(loaded, cfg)
    dagger = dagger if dagger is not None else DAggerConfig()
    problems = [problem_of(r, cfg) for r in loaded]
    replayed = [demonstration_of(r, p, cfg) for r, p in zip(loaded, problems)]
    demos = [d for d, _ in replayed]
    obs = [d.obs for d in demos]
    actions = [d.actions for d in demos]
    returns = [demonstration_returns(d, cfg.rl.gamma, bc.bootstrap_steps) for d in demos]
    agent, report = _clone(obs, actions, returns, cfg, bc)
    first = report
    rounds = []
    for number in range(1, dagger_rounds + 1):
        round_started = time.perf_counter()
        entry: dict[str, Any] = {"round": number, "runs": []}
        for run, problem in zip(loaded, problems):
            rollout, labels = dagger_labels(agent, run, problem, cfg, dagger)
            obs.append(labels.obs)
            actions.append(labels.actions)
            returns.append(labels.returns)
            entry["runs"].append({"run": str(run.root), "frames_tracked_before": rollout.frames_tracked,
                                  "states_tried": labels.tried, "pairs_labelled": int(len(labels.index)),
                                  "labels_clipped": labels.clipped, "search_seconds": round(labels.seconds, 2)})
        agent, report = _clone(obs, actions, returns, cfg, bc)
        entry["pairs_after"] = int(sum(len(a) for a in actions))
        entry["held_out_action_rmse_after"] = _number(report.action_rmse_after)
        entry["seconds"] = round(time.perf_counter() - round_started, 2)
        rounds.append(entry)
    closed = [closed_loop(agent, run, problem, cfg) for run, problem in zip(loaded, problems)]
    save_checkpoint(folder.last_checkpoint, {POLICY: agent.policy_state_dict()}, {},
                    {"epoch": 0, "config": to_json(cfg), "bc": to_dict(bc)})
    result = summary(demos, [r for _, r in replayed], first, cfg, bc, agent)
    result["dagger_rounds"] = rounds
    result["closed_loop"] = closed
    result["track_runs"] = [str(r.root) for r in loaded]
    result["checkpoint"] = str(folder.last_checkpoint)
    result["prior"] = write_prior(folder.root / PRIOR_NPZ, agent, np.concatenate(obs), loaded, cfg, result)
    result["seconds"] = round(time.perf_counter() - started, 2)
    write_text_atomic(folder.root / PRETRAIN_JSON, json.dumps(result, indent=2) + "\n")
    return result


def write_prior(path: Path, agent: PPOAgent, obs: np.ndarray, runs: list[TrackRun], cfg: RunConfig,
                result: dict[str, Any]) -> dict[str, Any]:
    """Write the cloned policy as a prior file; returns what prior.npz says of how it was made
    (clip and run names only, no paths of this machine) plus the float16 rounding's effect."""
    state = agent.policy_state_dict()
    pick = np.linspace(0, len(obs) - 1, min(CHECK_PAIRS, len(obs))).round().astype(np.int64)
    check_obs = obs[pick].astype(np.float32)
    check_actions = actor_means(state, check_obs, cfg.rl)
    full = actor_means(state, check_obs, cfg.rl, half=False)
    made = {
        "preset": cfg.preset,
        "clips": [input_name(r.root) for r in runs],
        "track_runs": [r.root.name for r in runs],
        "demonstration_frames": [[int(r.frames[0]), int(r.frames[-1])] for r in runs],
        "pairs": result["pairs"],
        "held_out_action_rmse_after_rad": result["held_out_action_rmse_after_rad"],
        "dagger_rounds": len(result["dagger_rounds"]),
        "closed_loop_frames": [c["frames_tracked"] for c in result["closed_loop"]],
        "float16_action_change_max": float(np.abs(check_actions - full).max()),
    }
    save_prior(path, state, policy_spaces(cfg), made, check_obs, check_actions)
    return {"path": str(path), **made}


def input_name(root: Path) -> str:
    """The file name of the input a run folder tracked (its run.json ``input``), or the folder's name
    for a folder without run.json (made by hand)."""
    path = root / "run.json"
    if not path.is_file():
        return root.name
    return Path(json.loads(path.read_text())["input"]).name


def _clone(obs: list[np.ndarray], actions: list[np.ndarray], returns: list[np.ndarray], cfg: RunConfig,
           bc: BCConfig) -> tuple[PPOAgent, BCReport]:
    """A fresh agent (seeded with ``rl.seed``) cloned on all the pairs."""
    torch.manual_seed(cfg.rl.seed)
    np.random.seed(cfg.rl.seed)
    x = np.concatenate(obs)
    agent = PPOAgent(x.shape[1], actions[0].shape[1], cfg.rl)
    return agent, behaviour_clone(agent, x, np.concatenate(actions), np.concatenate(returns), bc)


def eval_env(problem: TrackProblem, cfg: RunConfig, num_envs: int = 1) -> TrackingEnv:
    """A TrackingEnv of the problem without the training time limit (it may run the whole clip)."""
    t = problem.reference.num_frames
    task = dataclasses.replace(cfg.task, termination=dataclasses.replace(cfg.task.termination,
                                                                          max_episode_length=t + 1))
    return TrackingEnv(make_backend(problem.scene, num_envs, cfg.sim), problem.reference, task)


def closed_loop(agent: PPOAgent, run: TrackRun, problem: TrackProblem, cfg: RunConfig) -> dict[str, Any]:
    """The policy alone from the run's start state and frame to the end of the clip (or an S.6
    failure): frames tracked, against the frames the tracker's demonstration covered."""
    env = eval_env(problem, cfg)
    try:
        t = problem.reference.num_frames
        rollout = rollout_policy(env, agent, run.states[0], int(run.frames[0]), run.direction, t + 1)
    finally:
        env.backend.close()
    available = t - 1 - int(run.frames[0]) if run.direction == 1 else int(run.frames[0])
    return {"run": str(run.root), "start_frame": int(run.frames[0]), "frames_tracked": rollout.frames_tracked,
            "frames_available": available, "demonstration_frames": int(len(run.frames) - 1),
            "causes": list(rollout.causes), "mean_reward": float(rollout.rewards.mean())}


def dagger_labels(agent: PPOAgent, run: TrackRun, problem: TrackProblem, cfg: RunConfig,
                  dagger: DAggerConfig) -> tuple[PolicyRollout, Labels]:
    """One DAgger collection on one run: the policy's rollout from the run's start, its states
    labelled by ``cfg.control`` searches of ``dagger.search_frames`` frames."""
    env = eval_env(problem, cfg)
    backend = make_backend(problem.scene, cfg.control.samples, cfg.sim)
    try:
        rollout = rollout_policy(env, agent, run.states[0], int(run.frames[0]), run.direction, dagger.max_steps)
        sim = make_simulator(backend, problem.scene, problem.reference, cfg.task, cfg.control, cfg.sim.substeps)
        labels = label_states(SamplingTracker(sim, cfg.control), env, rollout, cfg.rl.gamma, dagger)
    finally:
        env.backend.close()
        backend.close()
    return rollout, labels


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
        "clipped_share": sum(r["clipped_entries"] for r in replays) / float(actions.size),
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
