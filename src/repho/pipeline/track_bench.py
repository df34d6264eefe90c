"""``repho bench --tracker``: the sampling tracker's candidate simulation against raw ``mujoco.rollout``.

One batch of ``control.samples`` candidates over one window + look-ahead
(:class:`repho.control.candidates.CandidateSimulator`: set the start states, step, read the frame,
evaluate the S.6 rules and the cost every step) against ``mujoco.rollout`` stepping the same
number of envs from the same states for the same number of physics steps on the same compiled
model, with the same threads. The two alternate and each keeps its best repeat, so other work on
the machine hurts both alike; the ratio is the tracker's physics steps per second over raw's.
"""

from __future__ import annotations

import os
import time

import numpy as np

from repho.control.candidates import make_simulator
from repho.pipeline.track import TrackProblem
from repho.presets import RunConfig
from repho.sim.benchmark import raw_rollout_seconds
from repho.sim.factory import make_backend


def tracker_throughput(problem: TrackProblem, cfg: RunConfig, repeats: int = 3, seed: int = 0) -> dict:
    """Candidate-simulation and raw physics steps per second (wall and CPU time) and their ratios."""
    tc, scene, ref = cfg.control, problem.scene, problem.reference
    threads = cfg.sim.num_threads if cfg.sim.num_threads > 0 else (os.cpu_count() or 1)
    n, horizon = tc.samples, min(tc.horizon, problem.sequence.num_frames - 1)
    states = np.repeat(ref.kinematic_states(np.array([0]), 1), n, axis=0)
    rng = np.random.default_rng(seed)
    offsets = 0.05 * rng.standard_normal((n, horizon, 153))
    targets = ref.hinge[0, 1].reshape(1, -1).double().numpy() + offsets[:, 0]
    backend = make_backend(scene, n, cfg.sim)
    sim = make_simulator(backend, scene, ref, cfg.task, tc, cfg.sim.substeps)
    nstep = horizon * cfg.sim.substeps
    best = {"ours_wall": np.inf, "ours_cpu": np.inf, "raw_wall": np.inf, "raw_cpu": np.inf}
    before = sim.physics_steps
    try:
        for _ in range(repeats):
            raw_wall, raw_cpu = raw_rollout_seconds(scene, states, targets, nstep, threads)
            t0, c0 = time.perf_counter(), time.process_time()
            sim.run(states, np.zeros((n, 2), dtype=np.int64), 0, 1, offsets, min(tc.window, horizon))
            ours_wall, ours_cpu = time.perf_counter() - t0, time.process_time() - c0
            best = {"ours_wall": min(best["ours_wall"], ours_wall), "ours_cpu": min(best["ours_cpu"], ours_cpu),
                    "raw_wall": min(best["raw_wall"], raw_wall), "raw_cpu": min(best["raw_cpu"], raw_cpu)}
    finally:
        backend.close()
    raw = n * nstep
    ours = (sim.physics_steps - before) / repeats  # a candidate that dies is no longer stepped
    return {
        "candidates": n, "control_steps_per_candidate": horizon, "threads": threads,
        "tracker_physics_steps_per_s": ours / best["ours_wall"],
        "raw_physics_steps_per_s": raw / best["raw_wall"],
        "ratio": (ours / best["ours_wall"]) / (raw / best["raw_wall"]),
        "cpu_ratio": (ours / best["ours_cpu"]) / (raw / best["raw_cpu"]),
    }
