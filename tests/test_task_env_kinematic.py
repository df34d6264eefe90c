"""TrackingEnv wiring on a kinematic stand-in backend (perfect tracking, no MuJoCo)."""

import numpy as np
import pytest
import torch

from repho.task.config import TaskConfig, TerminationConfig
from repho.task.env import TrackingEnv
from repho.task.observations import observation_dim

from task_kinematic_backend import KinematicBackend, kinematic_reference, standing_sequence

CFG = TaskConfig()


@pytest.fixture(scope="module")
def reference():
    return kinematic_reference(standing_sequence(40), CFG)


def make_env(reference, e=4, cfg=CFG, **kw):
    backend = KinematicBackend(reference, e)
    return TrackingEnv(backend, reference, cfg, **kw), backend


def test_reference_shapes_and_directions(reference):
    assert reference.num_frames == 40 and reference.num_points == CFG.num_object_points
    f = torch.tensor([0, 39])
    fwd = reference.frames(f, torch.tensor([1, 1]))
    bwd = reference.frames(f, torch.tensor([-1, -1]))
    torch.testing.assert_close(fwd.body_pos, bwd.body_pos)
    torch.testing.assert_close(fwd.object_linvel, -bwd.object_linvel)
    assert fwd.distance.shape == (2, 52) and (fwd.distance > 0).all()
    s = reference.kinematic_states(np.array([3, 5]), -1)
    assert s.tolist() == [[3.0, -1.0], [5.0, -1.0]]


def test_forward_step_tracks_and_truncates_at_end(reference):
    env, backend = make_env(reference)
    backend.hand_force[:] = 1.0  # both hands touching: contact reward 1
    obs = env.reset(np.arange(4), np.array([0, 10, 37, 38]), reference.kinematic_states(np.array([0, 10, 37, 38]), 1), 1)
    assert obs.shape == (4, observation_dim(CFG.observation))
    out = env.step(torch.zeros((4, 153)))
    assert out.info["frame"].tolist() == [1, 11, 38, 39]
    assert torch.allclose(out.info["reward_terms"]["h"], torch.ones(4), atol=1e-5)
    assert torch.allclose(out.info["reward_terms"]["o"], torch.ones(4), atol=1e-5)
    assert torch.allclose(out.reward, torch.ones(4), atol=1e-4)
    assert out.truncated.tolist() == [False, False, False, True]
    assert not out.terminated.any() and out.info["termination"]["end"].tolist() == [False, False, False, True]
    assert out.info["state"].shape == (4, 2)


def test_backward_rollout_moves_down_the_frames(reference):
    env, _ = make_env(reference, e=2)
    frames = np.array([20, 1])
    env.reset(np.arange(2), frames, reference.kinematic_states(frames, -1), -1)
    out = env.step(torch.zeros((2, 153)))
    assert out.info["frame"].tolist() == [19, 0]
    assert out.truncated.tolist() == [False, True]


def test_contact_loss_terminates_after_ten_frames(reference):
    env, backend = make_env(reference, e=1)
    backend.hand_force[:] = 0.0  # left hand required from frame 20 but never touches
    env.reset([0], [19], reference.kinematic_states(np.array([19]), 1), 1)
    fired = []
    for _ in range(12):
        out = env.step(torch.zeros((1, 153)))
        fired.append(bool(out.info["termination"]["contact"][0]))
        assert out.info["reward_terms"]["E_c"][0] == 1.0
    assert fired.index(True) == 10  # frames 20..30 missing: the 11th missing frame fails


def test_nonfinite_is_done_zeroed_counted_and_saved(reference, tmp_path):
    env, backend = make_env(reference, e=3, nonfinite_dir=tmp_path)
    env.reset(np.arange(3), np.array([0, 0, 0]), reference.kinematic_states(np.zeros(3, int), 1), 1)
    backend.state[1, 1] = float("nan")
    out = env.step(torch.zeros((3, 153)))
    assert out.info["nonfinite"].tolist() == [False, True, False]
    assert out.terminated[1] and out.done[1] and out.reward[1] == 0 and (out.obs[1] == 0).all()
    assert torch.isfinite(out.obs).all() and torch.isfinite(out.reward).all()
    assert env.nonfinite_count == 1
    saved = np.load(next(tmp_path.glob("nonfinite_*.npz")))
    assert saved["env_ids"].tolist() == [1] and saved["state_before"].shape == (1, 2)


def test_time_limit_and_relative_actions(reference):
    cfg = TaskConfig(termination=TerminationConfig(max_episode_length=3), action=TaskConfig.cpu().action)
    env, backend = make_env(reference, e=1, cfg=cfg)
    env.reset([0], [0], reference.kinematic_states(np.array([0]), 1), 1)
    for _ in range(3):
        out = env.step(torch.ones((1, 153)))
    assert out.truncated[0] and out.info["termination"]["time_limit"][0]
    expected = reference.hinge[0, 3].reshape(1, -1) + 0.25
    torch.testing.assert_close(backend.last_targets, expected)
