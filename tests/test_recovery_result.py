"""The result: inference from frame 0, S.6 failure against the input, restart from the buffer, fallback."""

from __future__ import annotations

import numpy as np
import torch
from recovery_toy_env import ToyRecoveryEnv

from repho.recovery.buffers import FORWARD, init_direction
from repho.recovery.inference import InferenceRollout
from repho.recovery.result import (CUT, END, FALLBACK, KinematicCheck, RecoveryResult, Segment, longest_simulated,
                                   longest_start, path_result, recover_result, restart_point, with_later_piece)
from repho.recovery.rollout import Rollout
from repho.recovery.tracker import PolicyTracker
from repho.rl.config import PPOConfig
from repho.rl.ppo import PPOAgent
from repho.task.config import TerminationConfig

T = 30


def setup():
    torch.manual_seed(0)
    env = ToyRecoveryEnv(1, T, terminations=False)
    agent = PPOAgent(env.obs_dim, env.action_dim, PPOConfig(num_envs=1, horizon=4, minibatch_size=4,
                                                            actor_hidden=(8,), critic_hidden=(8,)))
    kin_states = env.kinematic.copy()
    bufs = init_direction(kin_states, FORWARD)
    joints = np.tile([0.0, 0.0, 1.0], (T, 52, 1))
    kin = KinematicCheck(joints=joints, object_points=np.zeros((T, 4, 3)), contact=np.zeros((T, 2), dtype=bool))
    return env, agent, kin_states, bufs, kin


def _tracker(env, agent):
    return PolicyTracker({FORWARD: env}, {FORWARD: agent}, T)


def test_whole_sequence_simulated_when_nothing_fails():
    env, agent, kin_states, bufs, kin = setup()
    res = recover_result(_tracker(env, agent), bufs, kin_states, kin, TerminationConfig(), min_restart_length=5)
    assert res.simulated.all() and res.fraction_simulated == 1.0
    assert res.segments == (Segment(0, T - 1, True, "end_of_sequence"),)


def test_failure_then_restart_from_buffer_with_fallback_between():
    env, agent, kin_states, bufs, kin = setup()
    kin.joints[10:15, :, 0] = 2.0  # the input jumps 2 m away on frames 10-14: rule (iv) fires at 10
    bufs.self_.length[12, 0] = 40  # a good state after the failure, but frame 12 still fails
    bufs.self_.length[16, 1] = 3  # too short (L_valid,1 = 5 here)
    bufs.self_.length[17, 2] = 6
    bufs.self_.state[17, 2] = kin_states[17] + 0.01
    assert restart_point(bufs, 10, 5) == (12, 0)
    res = recover_result(_tracker(env, agent), bufs, kin_states, kin, TerminationConfig(), min_restart_length=5)
    assert res.segments == (
        Segment(0, 9, True, "joints"),
        Segment(10, 16, False, FALLBACK),  # restart at 12 fails at once (12 is off too), next is 17
        Segment(17, T - 1, True, "end_of_sequence"),
    )
    assert res.simulated.tolist() == [True] * 10 + [False] * 7 + [True] * (T - 17)
    np.testing.assert_allclose(res.states[13], kin_states[13])  # fallback keeps K
    np.testing.assert_allclose(res.states[17], kin_states[17] + 0.01)  # restarted from the slot
    js = res.to_json()
    assert js["simulated_frames"] == int(res.simulated.sum()) and js["segments"][0]["ended_by"] == "joints"


def test_no_restart_point_gives_fallback_to_the_end():
    env, agent, kin_states, bufs, kin = setup()
    kin.joints[20:, :, 0] = 2.0
    res = recover_result(_tracker(env, agent), bufs, kin_states, kin, TerminationConfig(), min_restart_length=5)
    assert res.segments == (Segment(0, 19, True, "joints"), Segment(20, T - 1, False, FALLBACK))


def test_restart_length_zero_goes_on_at_the_next_frame_from_the_input():
    """The baseline's rule (pipeline/baseline_search.py): with buffers that hold only the input,
    min_restart_length 0 restarts at the frame after each failure, from K there."""
    env, agent, kin_states, bufs, kin = setup()
    kin.joints[10:13, :, 0] = 2.0  # frames 10-12 fail whatever is simulated
    assert restart_point(bufs, 10, 0) == (11, 0) and restart_point(bufs, 10, 5) is None
    res = recover_result(_tracker(env, agent), bufs, kin_states, kin, TerminationConfig(), min_restart_length=0)
    assert res.segments == (
        Segment(0, 9, True, "joints"),
        Segment(10, 12, False, FALLBACK),  # restarts at 11 and 12 fail at once
        Segment(13, T - 1, True, "end_of_sequence"),
    )
    np.testing.assert_allclose(res.states[13], kin_states[13])  # restarted from the input


def _path(n: int, start: int = 0) -> InferenceRollout:
    """A forward rollout over frames start..start+n-1 whose joints match the toy input, states 1.0 + frame."""
    frames = np.arange(start, start + n)
    states = np.tile(frames.astype(float)[:, None] + 1.0, (1, 4))
    rollout = Rollout(FORWARD, frames, states, np.full((n, 32), -1, dtype=np.int32), np.ones(n - 1))
    return InferenceRollout(rollout, np.tile([0.0, 0.0, 1.0], (n, 52, 1)), np.zeros((n, 4, 3)),
                            np.zeros((n, 2), dtype=bool), terminated=True, nonfinite=False, causes=("object",))


def test_a_held_path_is_a_result_up_to_its_first_failure_against_the_input():
    _, _, _, _, kin = setup()
    kin_states = np.zeros((T, 4))
    res = path_result(_path(20), kin_states, kin, TerminationConfig())
    assert res.segments == (Segment(0, 19, True, "object"), Segment(20, T - 1, False, FALLBACK))
    assert res.simulated.tolist() == [True] * 20 + [False] * (T - 20)
    np.testing.assert_array_equal(res.states[:20, 0], np.arange(20) + 1.0)
    assert (res.states[20:] == 0).all()  # fallback keeps K
    kin.joints[12:, :, 0] = 2.0  # the input jumps 2 m away from frame 12: rule (iv) fires there
    res = path_result(_path(20), kin_states, kin, TerminationConfig())
    assert res.segments == (Segment(0, 11, True, "joints"), Segment(12, T - 1, False, FALLBACK))
    assert longest_simulated(res) == 12


def test_the_longest_simulated_segment_is_what_sr_f_counts():
    segments = (Segment(0, 9, True, "joints"), Segment(10, 11, False, FALLBACK), Segment(12, 29, True, "end_of_sequence"))
    res = RecoveryResult(np.zeros((T, 4)), np.ones(T, bool), np.zeros((T, 2), bool), segments)
    assert longest_simulated(res) == 18
    none = RecoveryResult(np.zeros((T, 4)), np.zeros(T, bool), np.zeros((T, 2), bool), (Segment(0, T - 1, False, FALLBACK),))
    assert longest_simulated(none) == 0


def test_the_longest_start_is_the_largest_l_after_frame_0_when_it_beats_the_held_frames():
    bufs = init_direction(np.zeros((T, 4)), FORWARD)
    bufs.self_.length[0, 0] = 25  # frame 0's own search: never a later start
    bufs.self_.length[T - 1, 2] = 99  # the last frame: nothing to track from there
    bufs.self_.length[8, 2], bufs.self_.length[5, 1], bufs.self_.length[12, 2] = 20, 12, 20
    assert longest_start(bufs, 19) == (8, 2)  # the largest L, the earliest frame on a tie
    assert longest_start(bufs, 20) is None  # not more than the frames held from frame 0


def test_a_later_piece_replaces_the_frames_from_its_start_with_one_fallback_frame_between():
    _, _, _, _, kin = setup()
    kin_states = np.zeros((T, 4))
    held = path_result(_path(20), kin_states, kin, TerminationConfig())  # 0-19, then fallback
    res = with_later_piece(held, _path(T - 12, start=12), kin_states, kin, TerminationConfig())
    assert res.segments == (Segment(0, 10, True, CUT), Segment(11, 11, False, FALLBACK), Segment(12, T - 1, True, END))
    assert res.simulated.tolist() == [True] * 11 + [False] + [True] * (T - 12)
    np.testing.assert_array_equal(res.states[12:, 0], np.arange(12, T) + 1.0)
    assert (res.states[11] == 0).all()  # the frame between keeps K
    # a later piece that fails against the input: its frames before the failure, fallback after
    kin.joints[25:, :, 0] = 2.0
    res = with_later_piece(held, _path(T - 22, start=22), kin_states, kin, TerminationConfig())
    assert res.segments == (Segment(0, 19, True, "object"), Segment(20, 21, False, FALLBACK),
                            Segment(22, 24, True, "joints"), Segment(25, T - 1, False, FALLBACK))
