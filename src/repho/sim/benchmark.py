"""Throughput of the CPU backend against raw ``mujoco.rollout`` physics on the same compiled scene.

Both start from the same reference states and hold the same PD targets, so they simulate the same
thing: the raw number is the physics limit on this machine (C threads, no Python per step); the
backend number is what the tracking env gets per control step (``step`` + ``frame``, 2 physics
steps each, Table S.1). Timings alternate between the two and keep each one's best repeat, which
damps the noise of other processes on a shared machine; rates per second of process CPU time are
reported too (steadier still when other processes compete for the cores).
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

import mujoco
import numpy as np
import torch
from mujoco import rollout as mj_rollout

from repho.sim.config import SimConfig
from repho.sim.mujoco_cpu import MujocoCPUBackend
from repho.sim.state import STATE_SPEC

if TYPE_CHECKING:
    from repho.assets.scene import Scene

ROLLOUT_SPEC = int(mujoco.mjtState.mjSTATE_FULLPHYSICS)
"""State vectors ``mujoco.rollout`` takes."""


@dataclass(frozen=True)
class BenchResult:
    """Throughput at one env count."""

    num_envs: int
    """E."""
    raw_physics_steps_per_s: float
    """``mujoco.rollout`` physics steps per second (all envs together)."""
    backend_control_steps_per_s: float
    """Backend control steps per second (``step`` + ``frame``, all envs together)."""
    backend_physics_steps_per_s: float
    """The same in physics steps (x substeps)."""
    ratio: float
    """backend physics steps/s over raw physics steps/s (target >= 0.9)."""
    raw_physics_steps_per_cpu_s: float
    """Raw physics steps per second of process CPU time (all threads)."""
    backend_physics_steps_per_cpu_s: float
    """Backend physics steps per second of process CPU time."""
    cpu_ratio: float
    """The same ratio on CPU time: steadier than wall time when other processes share the cores."""


def rollout_states(model: mujoco.MjModel, states: np.ndarray) -> np.ndarray:
    """(E, state_dim) :data:`STATE_SPEC` states -> (E, n) ``mujoco.rollout`` initial states."""
    data = mujoco.MjData(model)
    out = np.empty((states.shape[0], mujoco.mj_stateSize(model, ROLLOUT_SPEC)))
    for i, s in enumerate(states):
        mujoco.mj_setState(model, data, s, STATE_SPEC)
        mujoco.mj_getState(model, data, out[i], ROLLOUT_SPEC)
    return out


def benchmark(
    scene: Scene,
    states: np.ndarray,
    targets: np.ndarray,
    env_counts: tuple[int, ...] = (64, 256),
    control_steps: int = 20,
    repeats: int = 3,
    cfg: SimConfig | None = None,
) -> list[BenchResult]:
    """Measure raw and backend throughput for each env count.

    Args:
        scene: the compiled scene.
        states: (N, state_dim) start states (env i starts from ``states[i % N]``).
        targets: (N, 153) PD targets held during the run (same indexing).
        env_counts: numbers of envs to measure.
        control_steps: control steps per timed run (the raw run does x substeps physics steps).
        repeats: timed runs of each kind (best kept).
        cfg: backend config (threads; default one per core).
    """
    cfg = cfg or SimConfig()
    threads = cfg.num_threads if cfg.num_threads > 0 else (os.cpu_count() or 1)
    model = scene.model
    nstep = control_steps * cfg.substeps
    results = []
    pool = mj_rollout.Rollout(nthread=threads)
    try:
        datas = [mujoco.MjData(model) for _ in range(threads)]
        for e in env_counts:
            pick = np.arange(e) % states.shape[0]
            init = rollout_states(model, states[pick])
            ctrl = np.ascontiguousarray(np.repeat(targets[pick][:, None, :], nstep, axis=1), dtype=np.float64)
            out_state = np.empty((e, nstep, init.shape[1]))
            out_sensor = np.empty((e, nstep, model.nsensordata))
            models = [model] * e
            backend = MujocoCPUBackend(scene, e, cfg)
            torch_targets = torch.from_numpy(np.ascontiguousarray(targets[pick], dtype=np.float32))
            raw_wall = raw_cpu = back_wall = back_cpu = float("inf")
            for _ in range(repeats):
                t0, c0 = time.perf_counter(), time.process_time()
                pool.rollout(models, datas, init, ctrl, nstep=nstep, state=out_state, sensordata=out_sensor,
                             skip_checks=True, control_spec=int(mujoco.mjtState.mjSTATE_CTRL),
                             initial_warmstart=None, chunk_size=None)
                raw_wall = min(raw_wall, time.perf_counter() - t0)
                raw_cpu = min(raw_cpu, time.process_time() - c0)
                backend.set_state(np.arange(e), states[pick])
                t0, c0 = time.perf_counter(), time.process_time()
                for _k in range(control_steps):
                    backend.step(torch_targets)
                    backend.frame()
                back_wall = min(back_wall, time.perf_counter() - t0)
                back_cpu = min(back_cpu, time.process_time() - c0)
            backend.close()
            physics = e * nstep
            raw, ctl = physics / raw_wall, e * control_steps / back_wall
            results.append(BenchResult(
                num_envs=e, raw_physics_steps_per_s=raw, backend_control_steps_per_s=ctl,
                backend_physics_steps_per_s=ctl * cfg.substeps, ratio=ctl * cfg.substeps / raw,
                raw_physics_steps_per_cpu_s=physics / raw_cpu, backend_physics_steps_per_cpu_s=physics / back_cpu,
                cpu_ratio=raw_cpu / back_cpu,
            ))
    finally:
        pool.close()
    return results


def raw_rollout_seconds(scene: Scene, states: np.ndarray, targets: np.ndarray, nstep: int,
                        threads: int) -> tuple[float, float]:
    """(wall, process CPU) seconds of one ``mujoco.rollout`` call: E = len(states) envs from
    ``states`` (E, state_dim) holding ``targets`` (E, 153) for ``nstep`` physics steps."""
    model = scene.model
    init = rollout_states(model, states)
    ctrl = np.ascontiguousarray(np.repeat(targets[:, None, :], nstep, axis=1), dtype=np.float64)
    out_state = np.empty((len(states), nstep, init.shape[1]))
    out_sensor = np.empty((len(states), nstep, model.nsensordata))
    pool = mj_rollout.Rollout(nthread=threads)
    try:
        datas = [mujoco.MjData(model) for _ in range(threads)]
        t0, c0 = time.perf_counter(), time.process_time()
        pool.rollout([model] * len(states), datas, init, ctrl, nstep=nstep, state=out_state, sensordata=out_sensor,
                     skip_checks=True, control_spec=int(mujoco.mjtState.mjSTATE_CTRL), initial_warmstart=None,
                     chunk_size=None)
        return time.perf_counter() - t0, time.process_time() - c0
    finally:
        pool.close()
