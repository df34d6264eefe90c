"""Why the CPU backend steps with ``mujoco.batch``: throughput of the candidate engines.

Run: ``PYTHONPATH=src python bench/sim_engines.py [--envs 64 256] [--steps 10] [--repeats 4]``.

All variants simulate the built-in example's scene from the same reference states with the same
held PD targets, ``--steps`` control steps of 2 physics steps:

- ``rollout, one call``: ``mujoco.rollout`` for all 2 x steps physics steps at once (the raw limit);
- ``rollout, one call per control step``: what an env loop on ``mujoco.rollout`` does (cold solver
  warmstart at every call; sensordata one substep behind the returned state);
- ``batch shared, stage VEL``: the backend with ``SimConfig.persistent=False`` (one MjData per
  thread; kinematics current after each step);
- ``batch persistent, stage VEL``: the backend's default, one MjData per env (the next step reuses
  the stages computed for the kinematics);
- ``batch shared, no stage``: derived fields one substep behind the state (not usable as is,
  shown for the cost of the VEL stage).

Wall-clock and process CPU time are both reported (best of ``--repeats``, interleaved): on a shared
machine the CPU-time rate is the steadier measure of each engine's own cost.
"""

from __future__ import annotations

import argparse
import json
import time

import mujoco
import numpy as np
from mujoco import batch as mj_batch
from mujoco import rollout as mj_rollout

from repho.assets.config import SceneConfig
from repho.assets.scene import build_scene
from repho.data.example import generate_example
from repho.sim.state import STATE_SPEC, StateLayout, reference_states

INTEGRATION = int(mujoco.mjtState.mjSTATE_INTEGRATION)
FULLPHYSICS = int(mujoco.mjtState.mjSTATE_FULLPHYSICS)
CTRL = int(mujoco.mjtState.mjSTATE_CTRL)
VEL = int(mujoco.mjtStage.mjSTAGE_VEL)


def engines(model: mujoco.MjModel, rows: np.ndarray, full: np.ndarray, ctrl: np.ndarray, steps: int, threads: int):
    """Name -> callable running ``steps`` control steps for all envs from the given start states."""
    e = rows.shape[0]
    pool = mj_rollout.Rollout(nthread=threads)
    datas = [mujoco.MjData(model) for _ in range(threads)]
    models = [model] * e
    out_state = np.empty((e, 2 * steps, full.shape[1]))
    out_sensor = np.empty((e, 2 * steps, model.nsensordata))
    persistent = mj_batch.Batch(model, e, nthread=threads, persistent=True)
    shared = mj_batch.Batch(model, e, nthread=threads, persistent=False)

    def rollout_once():
        pool.rollout(models, datas, full, ctrl, nstep=2 * steps, state=out_state, sensordata=out_sensor,
                     skip_checks=True, control_spec=CTRL, initial_warmstart=None, chunk_size=None)

    def rollout_per_step():
        start = full
        for k in range(steps):
            pool.rollout(models, datas, start, ctrl[:, 2 * k : 2 * k + 2], nstep=2, state=out_state[:, :2],
                         sensordata=out_sensor[:, :2], skip_checks=True, control_spec=CTRL,
                         initial_warmstart=None, chunk_size=None)
            start = out_state[:, 1].copy()

    def batch_run(b, stage):
        def run():
            b.state[:] = rows
            b.forward(stage=VEL)
            for _ in range(steps):
                b.step(None, nstep=2, stage=stage)
        return run

    return {
        "rollout, one call": rollout_once,
        "rollout, one call per control step": rollout_per_step,
        "batch shared, stage VEL": batch_run(shared, VEL),
        "batch persistent, stage VEL": batch_run(persistent, VEL),
        "batch shared, no stage": batch_run(shared, 0),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--envs", type=int, nargs="+", default=[64, 256])
    parser.add_argument("--steps", type=int, default=10)
    parser.add_argument("--repeats", type=int, default=4)
    parser.add_argument("--threads", type=int, default=2)
    args = parser.parse_args()
    seq = generate_example()
    scene = build_scene(seq, SceneConfig())
    model = scene.model
    ref = reference_states(seq, StateLayout.from_scene(scene))
    data = mujoco.MjData(model)
    report = []
    for e in args.envs:
        pick = np.linspace(0, seq.num_frames - 1, e).round().astype(int)
        rows = np.empty((e, mujoco.mj_stateSize(model, INTEGRATION)))
        full = np.empty((e, mujoco.mj_stateSize(model, FULLPHYSICS)))
        for i, p in enumerate(pick):
            mujoco.mj_resetData(model, data)
            mujoco.mj_setState(model, data, ref.states[p], STATE_SPEC)
            data.ctrl[:] = ref.hinges[p].reshape(-1)
            mujoco.mj_getState(model, data, rows[i], INTEGRATION)
            mujoco.mj_getState(model, data, full[i], FULLPHYSICS)
        ctrl = np.ascontiguousarray(np.repeat(ref.hinges[pick].reshape(e, 1, -1), 2 * args.steps, axis=1))
        runs = engines(model, rows, full, ctrl, args.steps, args.threads)
        wall = dict.fromkeys(runs, np.inf)
        cpu = dict.fromkeys(runs, np.inf)
        for _ in range(args.repeats):
            for name, run in runs.items():
                w, c = time.perf_counter(), time.process_time()
                run()
                wall[name] = min(wall[name], time.perf_counter() - w)
                cpu[name] = min(cpu[name], time.process_time() - c)
        physics = e * 2 * args.steps
        for name in runs:
            report.append({"envs": e, "engine": name, "physics_steps_per_s": physics / wall[name],
                           "physics_steps_per_cpu_s": physics / cpu[name]})
            print(f"E={e:4d}  {name:38s} {physics / wall[name]:8.0f} steps/s wall   "
                  f"{physics / cpu[name]:8.0f} steps/cpu-s")
    print(json.dumps(report))


if __name__ == "__main__":
    main()
