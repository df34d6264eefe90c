"""TrackingEnv end to end on MuJoCo: a tiny generated sequence (default skeleton standing still
next to a box), the real scene, reference and CPU backend."""

import numpy as np
import pytest
import torch

from repho.assets.config import SceneConfig
from repho.assets.scene import build_scene
from repho.sim.config import SimConfig
from repho.sim.mujoco_cpu import MujocoCPUBackend
from repho.task.config import TaskConfig
from repho.task.env import TrackingEnv
from repho.task.observations import observation_dim, observation_layout
from repho.task.reference import StateTargets, build_reference

from task_kinematic_backend import standing_sequence

CFG = TaskConfig.cpu()


@pytest.fixture(scope="module")
def setup():
    seq = standing_sequence(40).replace(contact=None)  # labels computed from the hand joints
    scene = build_scene(seq, SceneConfig())
    ref = build_reference(seq, scene, CFG)
    backend = MujocoCPUBackend(scene, 4, SimConfig(num_threads=1))
    yield seq, scene, ref, TrackingEnv(backend, ref, CFG)
    backend.close()


def test_reference_matches_simulator_kinematics(setup):
    seq, scene, ref, env = setup
    assert not ref.contact.any()  # hands hang far from the box
    frames = np.array([0, 5, 10, 30])
    obs = env.reset(np.arange(4), frames, ref.kinematic_states(frames, 1), 1)
    assert obs.shape == (4, observation_dim(CFG.observation)) and torch.isfinite(obs).all()
    layout = {name: (a, b) for name, a, b in observation_layout(CFG.observation)}
    for feature in ("k1/body_pos_diff", "k1/hinge_diff", "k1/object_pos_diff", "k1/distance_diff"):
        a, b = layout[feature]
        assert obs[:, a:b].abs().max() < 1e-4, feature  # MuJoCo FK of the reset state == reference FK
    targets = StateTargets(scene)(ref.kinematic_states(frames, 1))
    np.testing.assert_allclose(targets.body_pos, ref.body_pos[0, frames].numpy(), atol=1e-5)


def test_forward_and_backward_steps(setup):
    _, _, ref, env = setup
    env.reset(np.arange(2), np.array([5, 10]), ref.kinematic_states(np.array([5, 10]), 1), 1)
    env.reset(np.arange(2, 4), np.array([30, 1]), ref.kinematic_states(np.array([30, 1]), -1), -1)
    for _ in range(3):
        out = env.step(torch.zeros((4, 153)))  # relative mode: PD targets = the reference hinges
    assert out.info["frame"].tolist() == [8, 13, 27, 0]
    assert out.truncated.tolist() == [False, False, False, True]  # env 3 reached frame 0 backward
    assert not out.terminated.any() and not out.info["nonfinite"].any()
    assert torch.isfinite(out.reward).all() and (out.reward > 0).all() and (out.reward <= 1).all()
    assert (out.info["reward_terms"]["h"][:3] > 0.9).all()
    assert out.info["state"].shape == (4, env.backend.state_dim)
    assert env.backend.frame().body_pos[:, 0, 2].min() > 0.8  # still standing


def test_replace_targets_from_simulated_states(setup):
    _, scene, ref, env = setup
    env.reset(np.arange(4), np.full(4, 3), ref.kinematic_states(np.full(4, 3), 1), 1)
    out = env.step(torch.full((4, 153), 0.5))  # push every hinge away from the reference
    states = out.info["state"][:1]
    before = ref.frames(torch.tensor([4]), torch.tensor([-1]))
    ref.replace_targets(-1, np.array([4]), StateTargets(scene)(states), source_direction=1)
    after = ref.frames(torch.tensor([4]), torch.tensor([-1]))
    forward = ref.frames(torch.tensor([4]), torch.tensor([1]))
    torch.testing.assert_close(after.body_pos[0], env.backend.frame().body_pos[0], atol=1e-5, rtol=0)
    assert not torch.allclose(after.hinge, before.hinge)
    torch.testing.assert_close(forward.body_pos, before.body_pos)  # the other direction is untouched
