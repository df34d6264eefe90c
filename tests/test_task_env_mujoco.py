"""TrackingEnv end to end on MuJoCo: a tiny generated sequence (default skeleton standing still
next to a box), the real scene, reference and CPU backend."""

import dataclasses
import math

import numpy as np
import pytest
import torch

from repho.assets.config import SceneConfig
from repho.assets.scene import build_scene
from repho.sim.config import SimConfig
from repho.sim.mujoco_cpu import MujocoCPUBackend
from repho.task.config import ActionConfig, TaskConfig
from repho.task.env import BODY_HINGES, TrackingEnv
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


@pytest.mark.parametrize("mode", ["relative", "absolute"])
def test_fingers_following_the_reference_take_the_body_hinges_only(setup, mode):
    _, scene, ref, _ = setup
    action = ActionConfig(mode=mode, scale=0.25 if mode == "relative" else math.pi)
    cfgs = {f: dataclasses.replace(CFG, action=dataclasses.replace(action, fingers=f)) for f in ("policy", "reference")}
    envs = {f: TrackingEnv(MujocoCPUBackend(scene, 2, SimConfig(num_threads=1)), ref, c) for f, c in cfgs.items()}
    assert (envs["policy"].action_dim, envs["reference"].action_dim) == (153, BODY_HINGES)
    frames = np.array([4, 20])
    body = 0.2 * torch.randn(2, BODY_HINGES, generator=torch.Generator().manual_seed(0))
    for f, env in envs.items():
        env.reset(np.arange(2), frames, ref.kinematic_states(frames, 1), 1)
    # the same PD targets spelled out in 153 dims: the fingers' part is the next reference frame
    fingers = ref.hinge_at(torch.as_tensor(frames + 1), torch.ones(2, dtype=torch.long)).reshape(2, -1)[:, BODY_HINGES:]
    full = torch.cat([body, torch.zeros_like(fingers) if mode == "relative" else fingers / action.scale], dim=1)
    out_ref = envs["reference"].step(body)
    out_pol = envs["policy"].step(full)
    np.testing.assert_allclose(out_ref.info["state"], out_pol.info["state"], atol=1e-9)
    for env in envs.values():
        env.backend.close()
