"""Resetting some envs observes only those envs, with the same numbers as observing all of them."""

import numpy as np
import torch

from repho.task.config import TaskConfig
from repho.task.env import TrackingEnv
from repho.task.observations import observe

from task_kinematic_backend import KinematicBackend, kinematic_reference, standing_sequence

CFG = TaskConfig()


def test_partial_reset_observation_matches_full_observation():
    reference = kinematic_reference(standing_sequence(40), CFG)
    env = TrackingEnv(KinematicBackend(reference, 5), reference, CFG)
    frames = np.array([0, 7, 20, 30, 38])
    env.reset(np.arange(5), frames, reference.kinematic_states(frames, 1), 1)
    handed_out = env.step(torch.zeros((5, 153))).info["state"]
    before = handed_out.copy()
    ids = np.array([1, 3])
    new = np.array([12, 25])
    obs = env.reset(ids, new, reference.kinematic_states(new, -1), -1)
    # the env's copy of the states follows the reset rows; an array handed out earlier is untouched
    np.testing.assert_array_equal(env._state, env.backend.get_state())
    np.testing.assert_array_equal(handed_out, before)
    assert obs.shape == (2, env.obs_dim)
    full = observe(env._phys(env._sim_frame()), env._futures(), CFG.observation)
    torch.testing.assert_close(obs, full[torch.as_tensor(ids)])
    assert env.frame.tolist()[1] == 12 and env.direction.tolist()[3] == -1
