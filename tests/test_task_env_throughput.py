"""Env step cost against raw physics at 256 envs (slow).

Requirement (issue 3): the env step, observations, rewards and terminations included, reaches at
least 0.8 of the raw physics throughput (backend step + frame) at 256 envs. Measured inside the
same loop (time spent in the backend / total env step time), so load from other processes, which
slows physics and task code alike, does not bias the ratio as separate timed loops would.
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


class TimedBackend:
    """Wraps a backend and accumulates the wall time spent in its step / frame / get_state."""

    def __init__(self, inner):
        self.inner, self.seconds = inner, 0.0
        self.num_envs, self.scene, self.state_dim = inner.num_envs, inner.scene, inner.state_dim

    def _timed(self, fn, *args):
        t = time.perf_counter()
        out = fn(*args)
        self.seconds += time.perf_counter() - t
        return out

    def step(self, targets, env_ids=None):
        return self._timed(self.inner.step, targets, env_ids)

    def frame(self, env_ids=None):
        return self._timed(self.inner.frame, env_ids)

    def get_state(self, env_ids=None):
        return self._timed(self.inner.get_state, env_ids)

    def set_state(self, env_ids, states, contact_forces=True):
        return self.inner.set_state(env_ids, states, contact_forces)


@pytest.mark.slow
def test_env_reaches_most_of_raw_physics_throughput():
    e, steps = 256, 20
    seq = standing_sequence(400)
    scene = build_scene(seq, SceneConfig())
    cfg = TaskConfig.cpu()
    ref = build_reference(seq, scene, cfg)
    inner = MujocoCPUBackend(scene, e, SimConfig())
    backend = TimedBackend(inner)
    env = TrackingEnv(backend, ref, cfg)
    frames = np.random.default_rng(0).integers(0, 300, e)
    states = ref.kinematic_states(frames, 1)
    actions = torch.zeros((e, 153))
    ratios = []
    for _ in range(3):
        env.reset(np.arange(e), frames, states, 1)
        backend.seconds = 0.0
        t = time.perf_counter()
        for _ in range(steps):
            env.step(actions)
        total = time.perf_counter() - t
        ratios.append(backend.seconds / total)
        print(f"256 envs: env {steps * e / total:.0f} env-steps/s, physics share {ratios[-1]:.2f}")
    inner.close()
    assert max(ratios) >= 0.8
