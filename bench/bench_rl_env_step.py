"""Benchmark: the full RL env step against raw ``mujoco.rollout`` physics on the same scene.

Full step = what the runner pays per control step: policy forward (actor + critic, normaliser),
``TrackingEnv.step`` (PD targets, physics, observations, rewards, terminations), resets of done
envs through RSI, and the rollout storage. Raw = ``mujoco.rollout`` on the same compiled scene from
the same reference states, holding PD targets (``repho.sim.benchmark``), in physics steps. The ratio
is full physics steps/s over raw physics steps/s (target >= 0.8). It also reports the share of
wall time spent in the PPO update for a full epoch of the ``cpu`` preset.

A second raw figure replays, with ``mujoco.rollout``, exactly the physics one timed collect ran:
the state and solver warmstart of every env before every control step, and the PD targets it
applied. Its ratio (``ratio_full_over_same_states_raw``) removes any difference between a
policy's states (falls, hands pressing into the box, penetrating reset states) and the held
reference poses of the first raw run: it is what the env, the policy and the resets cost on top
of that very physics. A third figure replays the same collect through a fresh backend with the env
loop's backend calls only (``set_state`` of the reset envs, ``step``, ``frame``; no torch work):
``ratio_backend_over_same_states_raw`` is the ceiling of the full loop's ratio on this machine.

Usage: ``PYTHONPATH=src python bench/bench_rl_env_step.py [--envs 256] [--steps 8] [--repeats 2]
[--set KEY=VALUE ...]`` (overrides of the ``cpu`` preset, as ``repho train --set``; e.g.
``--set rl.precision=float32``).
Timings keep each kind's best repeat (the machine may be shared); the ratio is also given in
process CPU time (all threads), which other processes on a loaded machine disturb less. Prints one
JSON object.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import time

import mujoco
import numpy as np
import torch
from mujoco import rollout as mj_rollout

from repho.assets.scene import build_scene
from repho.data.example import generate_example
from repho.presets import parse_overrides, resolve
from repho.rl.ppo import PPOAgent
from repho.rl.runner import Runner
from repho.rl.samplers import UniformStartSampler
from repho.sim.benchmark import benchmark as raw_benchmark
from repho.sim.benchmark import rollout_states
from repho.sim.mujoco_cpu import MujocoCPUBackend
from repho.task.env import TrackingEnv
from repho.task.reference import build_reference


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--envs", type=int, default=256)
    parser.add_argument("--steps", type=int, default=8, help="control steps per timed collect (the horizon)")
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--set", dest="overrides", action="append", default=[], help="KEY=VALUE preset override")
    args = parser.parse_args()

    torch.manual_seed(0)
    seq = generate_example()
    base = resolve("cpu", parse_overrides(args.overrides))
    scene = build_scene(seq, base.scene)
    reference = build_reference(seq, scene, base.task, base.rl.device)  # the env math where the policy is
    t = reference.num_frames
    states = reference.kinematic_states(np.arange(t), 1)
    targets = reference.hinge[0].reshape(t, -1).cpu().numpy().astype(np.float64)

    e = args.envs
    rl = dataclasses.replace(base.rl, num_envs=e, horizon=args.steps, minibatch_size=e * args.steps // 2)
    env = TrackingEnv(MujocoCPUBackend(scene, e, base.sim), reference, base.task)
    agent = PPOAgent(env.obs_dim, env.action_dim, rl)
    runner = Runner(env, agent, UniformStartSampler(states, 0, t - 2), rl)
    runner.start()
    runner.collect()  # warm-up

    physics_steps = e * args.steps * base.sim.substeps
    best_full = best_raw = best_full_cpu = best_raw_cpu = float("inf")
    for _ in range(args.repeats):
        raw = raw_benchmark(scene, states, targets, env_counts=(e,), control_steps=args.steps, repeats=1, cfg=base.sim)[0]
        best_raw = min(best_raw, 1.0 / raw.raw_physics_steps_per_s)
        best_raw_cpu = min(best_raw_cpu, 1.0 / raw.raw_physics_steps_per_cpu_s)
        t0, c0 = time.perf_counter(), time.process_time()
        runner.collect()
        best_full = min(best_full, (time.perf_counter() - t0) / physics_steps)
        best_full_cpu = min(best_full_cpu, (time.process_time() - c0) / physics_steps)
    full_physics = 1.0 / best_full
    raw_physics = 1.0 / best_raw
    same = _same_states_raw(runner, env, base.sim, args.repeats)
    breakdown = _breakdown(runner, env)

    # one epoch of the cpu preset: share of wall time in the PPO update
    cpu = base.rl
    env_cpu = TrackingEnv(MujocoCPUBackend(scene, cpu.num_envs, base.sim), reference, base.task)
    agent_cpu = PPOAgent(env_cpu.obs_dim, env_cpu.action_dim, cpu)
    runner_cpu = Runner(env_cpu, agent_cpu, UniformStartSampler(states, 0, t - 2), cpu)
    runner_cpu.start()
    stats = runner_cpu.train_epoch()

    print(json.dumps({
        "envs": e, "obs_dim": env.obs_dim, "threads": torch.get_num_threads(), "overrides": args.overrides,
        "network_precision": agent.precision,
        "raw_physics_steps_per_s": raw_physics,
        "full_control_steps_per_s": full_physics / base.sim.substeps,
        "full_physics_steps_per_s": full_physics,
        "ratio_full_over_raw": full_physics / raw_physics,
        "ratio_full_over_raw_cpu_time": best_raw_cpu / best_full_cpu,
        "same_states_raw_physics_steps_per_s": same["raw"],
        "same_states_full_physics_steps_per_s": same["full"],
        "ratio_full_over_same_states_raw": same["full"] / same["raw"],
        "same_states_backend_physics_steps_per_s": same["backend"],
        "ratio_backend_over_same_states_raw": same["backend"] / same["raw"],
        "collect_breakdown_share": breakdown,
        "cpu_preset_epoch": {"num_envs": cpu.num_envs, "horizon": cpu.horizon, "seconds": stats.seconds,
                             "steps_per_s": stats.steps_per_s, "update_share": stats.update_share},
    }, indent=2))


def _same_states_raw(runner: Runner, env: TrackingEnv, sim_cfg, repeats: int) -> dict[str, float]:
    """Physics steps/s of one timed collect, and of ``mujoco.rollout`` replaying its physics: every
    env's state and warmstart before every control step, with the targets that step applied."""
    backend = env.backend
    model = backend.model
    states, ctrls = [], []
    inner_step = backend.step

    def recording_step(targets):
        states.append(backend.get_state())  # state and warmstart of every env before the step
        ctrls.append(np.asarray(targets, dtype=np.float64))  # as the backend copies them into ctrl
        return inner_step(targets)

    backend.step = recording_step
    t0 = time.perf_counter()
    runner.collect()
    full_s = time.perf_counter() - t0
    backend.step = inner_step
    before = np.concatenate(states)
    init = rollout_states(model, before)
    warm = np.ascontiguousarray(before[:, backend.layout.warmstart])
    backend_s = _backend_replay(env, sim_cfg, states, ctrls, repeats)
    n = before.shape[0]
    nstep = sim_cfg.substeps
    ctrl = np.ascontiguousarray(np.repeat(np.concatenate(ctrls)[:, None, :], nstep, axis=1))
    threads = sim_cfg.num_threads if sim_cfg.num_threads > 0 else (os.cpu_count() or 1)
    pool = mj_rollout.Rollout(nthread=threads)
    datas = [mujoco.MjData(model) for _ in range(threads)]
    out_state = np.empty((n, nstep, init.shape[1]))
    raw_s = float("inf")
    try:
        for _ in range(repeats):
            t0 = time.perf_counter()
            pool.rollout([model] * n, datas, init, ctrl, nstep=nstep, state=out_state, skip_checks=True,
                         control_spec=int(mujoco.mjtState.mjSTATE_CTRL), initial_warmstart=warm)
            raw_s = min(raw_s, time.perf_counter() - t0)
    finally:
        pool.close()
    physics = n * nstep
    return {"raw": physics / raw_s, "full": physics / full_s, "backend": physics / backend_s}


def _backend_replay(env: TrackingEnv, sim_cfg, states: list[np.ndarray], ctrls: list[np.ndarray],
                    repeats: int) -> float:
    """Seconds (best of ``repeats``) for a fresh backend to replay the recorded collect with the
    env loop's backend calls and nothing else: before each control step, ``set_state`` (without
    the contact solve, as a reset does) of the envs whose recorded state differs from the backend's
    (the envs the collect reset), then ``step`` and ``frame``. The physics is deterministic, so the
    other envs already hold their recorded states."""
    backend = MujocoCPUBackend(env.backend.scene, env.num_envs, sim_cfg)
    best = float("inf")
    for _ in range(repeats):
        backend.set_state(np.arange(env.num_envs), states[0], contact_forces=False)
        t0 = time.perf_counter()
        for before, ctrl in zip(states, ctrls):
            moved = np.flatnonzero((backend.get_state() != before).any(axis=1))
            if moved.size:
                backend.set_state(moved, before[moved], contact_forces=False)
            backend.step(ctrl)
            backend.frame()
        best = min(best, time.perf_counter() - t0)
    backend.close()
    return best


class _Timed:
    """Wraps a callable and sums its wall time."""

    def __init__(self, fn):
        self.fn, self.seconds = fn, 0.0

    def __call__(self, *args, **kwargs):
        t0 = time.perf_counter()
        try:
            return self.fn(*args, **kwargs)
        finally:
            self.seconds += time.perf_counter() - t0


def _breakdown(runner: Runner, env: TrackingEnv) -> dict[str, float]:
    """Shares of one collect's wall time: physics, the rest of env.step, policy, everything else
    (instruments ``runner`` and ``env`` in place; call it last)."""
    timers = {
        "physics": _Timed(env.backend.step), "env_step": _Timed(env.step), "env_reset": _Timed(env.reset),
        "policy_act": _Timed(runner.agent.act), "policy_value": _Timed(runner.agent.value),
        "normalizer": _Timed(runner.agent.normalize),
    }
    env.backend.step, env.step, env.reset = timers["physics"], timers["env_step"], timers["env_reset"]
    runner.agent.act, runner.agent.value = timers["policy_act"], timers["policy_value"]
    runner.agent.normalize = timers["normalizer"]
    t0 = time.perf_counter()
    runner.collect()
    total = time.perf_counter() - t0
    shares = {k: v.seconds / total for k, v in timers.items()}
    shares["env_step_without_physics"] = shares.pop("env_step") - shares["physics"]
    shares["runner_rest"] = 1.0 - sum(shares.values())
    return shares


if __name__ == "__main__":
    main()
