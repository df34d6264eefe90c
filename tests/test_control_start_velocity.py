"""Start states with other velocity estimates (control/start_velocity.py): what they are, and that a
search holding them chooses among them and stays exact."""

from __future__ import annotations

import numpy as np
import pytest

from repho.control.candidates import make_simulator
from repho.control.config import TrackerConfig
from repho.control.result import replay_controls
from repho.control.search import START, SamplingTracker, new_search, result_of, rewind, start_id
from repho.control.start_velocity import StartVelocities
from repho.control.state_io import search_state_arrays, search_state_from_arrays
from repho.errors import RephoError
from repho.sim.config import SimConfig
from repho.sim.factory import make_backend
from repho.sim.state import StateLayout, qvel_from_qpos, reference_states
from sim_fixtures import example_slice_problem

FRAMES = 10
FIRST = 8
SMALL = TrackerConfig(samples=16, elites=4, window=3, lookahead=3, rounds=2)


def _problem():
    cfg, seq, scene, ref = example_slice_problem(FIRST, FRAMES)
    return cfg, seq, scene, ref, StateLayout.from_scene(scene)


@pytest.mark.parametrize("window", [1, 5, 9])
def test_velocities_from_positions_are_the_references_own(window):
    _, seq, _, _, layout = _problem()
    ref = reference_states(seq, layout, velocity_window=window)
    np.testing.assert_allclose(qvel_from_qpos(layout, ref.qpos, seq.fps, window), ref.qvel, atol=1e-9)


def test_a_window_of_zero_frames_is_at_rest():
    _, seq, _, _, layout = _problem()
    ref = reference_states(seq, layout)
    assert not qvel_from_qpos(layout, ref.qpos, seq.fps, 0).any()


@pytest.mark.parametrize("direction", [1, -1])
def test_alternatives_of_a_kinematic_state_keep_its_positions_and_take_each_fits_velocities(direction):
    _, seq, _, ref, layout = _problem()
    frame = 0 if direction == 1 else FRAMES - 1
    given = ref.kinematic_states(np.array([frame]), direction)[0]
    start = given.copy()
    start[layout.qpos][2] += 0.01  # what the start fix does: the positions moved, the velocities kept
    alts = StartVelocities(ref, layout, (0, 9)).alternatives(given, start, frame, direction)
    assert alts.shape == (2, given.shape[0])
    for alt in alts:
        np.testing.assert_array_equal(alt[layout.qpos], start[layout.qpos])
    assert not alts[0][layout.qvel].any()
    fit = reference_states(seq, layout, velocity_window=9).qvel[frame]
    np.testing.assert_allclose(alts[1][layout.qvel], direction * fit, atol=1e-9)


def test_a_physical_state_and_a_fit_equal_to_the_start_give_no_alternatives():
    _, _, _, ref, layout = _problem()
    given = ref.kinematic_states(np.array([0]), 1)[0]
    moved = given.copy()
    moved[layout.qvel][0] += 0.1  # a state the simulator made: its velocities are its own
    assert StartVelocities(ref, layout, (0, 9)).alternatives(moved, moved, 0, 1) is None
    assert StartVelocities(ref, layout, ()).alternatives(given, given, 0, 1) is None
    # the reference's own estimate (central differences, window 1) is the start state itself
    assert StartVelocities(ref, layout, (1,)).alternatives(given, given, 0, 1) is None


def _kicked_search(seed=0):
    """A search from frame 0 whose start state is thrown sideways at 3 m/s, the same state at rest beside it."""
    _, _, _, ref, layout = _problem()
    rest = ref.kinematic_states(np.array([0]), 1)[0]
    rest[layout.qvel] = 0.0
    kicked = rest.copy()
    kicked[layout.qvel.start + layout.root_dof + 1] = 3.0
    return new_search(kicked, 0, FRAMES - 1, 1, seed, start_alternatives=rest[None]), kicked, rest


def _run(state):
    cfg, _, scene, ref, _ = _problem()
    backend = make_backend(scene, SMALL.samples, SimConfig())
    try:
        sim = make_simulator(backend, scene, ref, cfg.task, SMALL, cfg.sim.substeps)
        return SamplingTracker(sim, SMALL).run(state)
    finally:
        backend.close()


def test_the_search_starts_from_the_state_its_cost_prefers_and_replays_from_it_exactly():
    state, kicked, rest = _kicked_search()
    assert state.stack[0].nodes == [START, start_id(1)]
    r = result_of(_run(state))
    assert r.finished
    np.testing.assert_array_equal(r.states[0], rest)  # not the kicked start
    _, _, scene, _, _ = _problem()
    backend = make_backend(scene, 1, SimConfig())
    try:
        np.testing.assert_array_equal(replay_controls(backend, r.states[0], r.targets), r.states)
    finally:
        backend.close()


def test_start_alternatives_survive_saving_and_rewinding():
    state = _run(_kicked_search()[0])
    back = search_state_from_arrays(search_state_arrays(state), "test")
    np.testing.assert_array_equal(back.start_alternatives, state.start_alternatives)
    assert back.stack[0].nodes == state.stack[0].nodes
    np.testing.assert_array_equal(result_of(back).states, result_of(state).states)
    rewind(back, 1, SMALL.horizon)  # a target right after the start changed: only the start boundary is left
    assert len(back.stack) == 1 and back.stack[0].nodes == [START, start_id(1)] and not back.nodes


@pytest.mark.parametrize("windows", [(-1,), (0, 1, 3, 5)])
def test_start_velocity_windows_are_counts_of_frames_fewer_than_the_samples(windows):
    with pytest.raises(RephoError, match="start_velocity_windows"):
        TrackerConfig(samples=4, elites=2, start_velocity_windows=windows)
