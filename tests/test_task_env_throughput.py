"""Env step cost against raw physics at 256 envs (slow; meaningful on an otherwise idle machine).

Requirement (issue 3): the env step, observations, rewards and terminations included, reaches at
least 0.8 of the raw physics throughput (backend step + frame) at 256 envs.
"""

import time

import numpy as np
import pytest
import torch

from repho.assets.config import SceneConfig
from repho.assets.scene import build_scene
from repho.sim.config import SimConfig
from repho.sim.mujoco_cpu import MujocoCPUBackend
from repho.task.config import TaskConfig
from repho.task.env import TrackingEnv
from repho.task.reference import build_reference

from task_kinematic_backend import standing_sequence


@pytest.mark.slow
def test_env_reaches_most_of_raw_physics_throughput():
    e, steps = 256, 20
    seq = standing_sequence(400)
    scene = build_scene(seq, SceneConfig())
    cfg = TaskConfig.cpu()
    ref = build_reference(seq, scene, cfg)
    backend = MujocoCPUBackend(scene, e, SimConfig())
    env = TrackingEnv(backend, ref, cfg)
    frames = np.random.default_rng(0).integers(0, 300, e)
    states = ref.kinematic_states(frames, 1)
    targets = ref.hinge[0, torch.as_tensor(frames)].reshape(e, -1)
    actions = torch.zeros((e, 153))

    def raw() -> float:
        backend.set_state(np.arange(e), states)
        t = time.perf_counter()
        for _ in range(steps):
            backend.step(targets)
            backend.frame()
        return time.perf_counter() - t

    def full() -> float:
        env.reset(np.arange(e), frames, states, 1)
        t = time.perf_counter()
        for _ in range(steps):
            env.step(actions)
        return time.perf_counter() - t

    raw(), full()
    t_raw = min(raw() for _ in range(3))
    t_env = min(full() for _ in range(3))
    backend.close()
    ratio = t_raw / t_env
    print(f"256 envs: physics {steps * e / t_raw:.0f} env-steps/s, env {steps * e / t_env:.0f} env-steps/s, ratio {ratio:.2f}")
    assert ratio >= 0.8
