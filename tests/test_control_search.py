"""The sampling tracker on a few frames of the built-in example: it tracks, it is exact, it resumes."""

from __future__ import annotations

import copy
import dataclasses
import functools

import numpy as np
import pytest

from repho.control.candidates import BatchOutcome, make_simulator
from repho.control.config import TrackerConfig
from repho.control.offsets import interpolation_matrix, shifted_mean
from repho.control.result import replay_controls
from repho.control.search import (END, START, YIELDED, Boundary, Node, SamplingTracker, _merge, farthest_node,
                                  new_search, result_of, rewind, warm_starts)
from repho.control.state_io import load_search_state, save_search_state, search_state_arrays, search_state_from_arrays
from repho.errors import RephoError
from repho.sim.config import SimConfig
from repho.sim.factory import make_backend
from repho.task.reference import StateTargets
from sim_fixtures import example_slice_problem

FRAMES = 10
FIRST = 8
"""First frame of the example taken: the first step's swing starts there. Before it both feet stand
while the pelvis barely moves, and on frames 0-9 seeds 0 and 1 chose the same controls."""
SMALL = TrackerConfig(samples=16, elites=4, window=3, lookahead=3, rounds=2)


def _problem():
    return example_slice_problem(FIRST, FRAMES)


def _tracker(tc: TrackerConfig = SMALL, threads: int = 0, task=None):
    cfg, seq, scene, ref = _problem()
    backend = make_backend(scene, tc.samples, SimConfig(num_threads=threads))
    sim = make_simulator(backend, scene, ref, task or cfg.task, tc, cfg.sim.substeps)
    return SamplingTracker(sim, tc), backend


def _start(direction=1, seed=0):
    _, seq, _, ref = _problem()
    start, end = (0, FRAMES - 1) if direction == 1 else (FRAMES - 1, 0)
    return new_search(ref.kinematic_states(np.array([start]), direction)[0], start, end, direction, seed)


@functools.lru_cache(maxsize=None)
def _tracked(direction=1, seed=0, threads=0):
    tracker, backend = _tracker(threads=threads)
    try:
        state = tracker.run(_start(direction, seed))
    finally:
        backend.close()
    return result_of(state)


@pytest.mark.parametrize("direction", [1, -1])
def test_tracks_a_short_clip_to_its_end_in_both_directions(direction):
    r = _tracked(direction)
    assert r.finished and r.stopped == END
    assert r.frames[0] == (0 if direction == 1 else FRAMES - 1) and r.frames[-1] == (FRAMES - 1 if direction == 1 else 0)
    assert r.states.shape[0] == FRAMES and r.targets.shape == (FRAMES - 1, 153)
    _, _, scene, ref = _problem()
    got = StateTargets(scene)(r.states)
    d = 0 if direction == 1 else 1
    err = np.linalg.norm(got.body_pos[:, :22] - ref.body_pos[d, r.frames, :22].numpy(), axis=-1).mean()
    assert err < 0.1  # metres; S.6 (iv) allows 0.5


def test_open_loop_replay_reproduces_the_trajectory_bit_exactly():
    r = _tracked()
    _, _, scene, _ = _problem()
    backend = make_backend(scene, 1, SimConfig())
    try:
        states = replay_controls(backend, r.states[0], r.targets)
    finally:
        backend.close()
    np.testing.assert_array_equal(states, r.states)


def test_same_seed_same_result_with_one_and_two_threads():
    one, two = _tracked(threads=1), _tracked(threads=2)
    np.testing.assert_array_equal(one.states, two.states)
    np.testing.assert_array_equal(one.targets, two.targets)
    other = _tracked(seed=1)
    assert not np.array_equal(other.targets, one.targets)


def test_resume_from_a_saved_boundary_gives_the_uninterrupted_result(tmp_path):
    tracker, backend = _tracker()
    try:
        state = tracker.run(_start(), max_frames=4)  # "interrupted" after two windows
        assert not state.stopped == END
        path = save_search_state(state, tmp_path / "search_state.npz")
    finally:
        backend.close()
    tracker, backend = _tracker()  # a fresh process would build everything anew
    try:
        resumed = load_search_state(path)
        resumed.stopped = ""
        resumed = tracker.run(resumed)
    finally:
        backend.close()
    r = result_of(resumed)
    np.testing.assert_array_equal(r.states, _tracked().states)
    np.testing.assert_array_equal(r.targets, _tracked().targets)


def test_a_candidate_that_trips_an_s6_rule_is_never_kept():
    out = BatchOutcome(cost=np.array([0.0, 1.0, 2.0, 3.0]), alive=np.array([False, True, False, True]),
                       failed_rule=np.array(["joints", "", "object", ""], dtype=object),
                       targets=np.zeros((4, 1, 153)), states=np.zeros((4, 1, 5)), hand_contact=np.zeros((4, 1, 2), bool),
                       step_cost=np.zeros((4, 1)), counters=np.zeros((4, 2), int), root_cost=np.zeros(4))
    pool = _merge(None, out, np.arange(4), np.zeros((4, 2, 153)), keep=4)
    assert pool.size == 2 and list(pool.cost) == [1.0, 3.0]


def _outcome(cost, root, alive=None):
    n = len(cost)
    alive = np.ones(n, bool) if alive is None else np.asarray(alive)
    return BatchOutcome(cost=np.asarray(cost, float), alive=alive, failed_rule=np.where(alive, "", "joints").astype(object),
                        targets=np.zeros((n, 1, 153)), states=np.arange(n, dtype=float)[:, None, None],
                        hand_contact=np.zeros((n, 1, 2), bool), step_cost=np.zeros((n, 1)),
                        counters=np.zeros((n, 2), int), root_cost=np.asarray(root, float))


def test_anchored_elites_are_the_best_by_the_root_heavy_cost_among_the_rest():
    # candidate:    0    1    2    3    4    5
    cost = [1.0, 2.0, 3.0, 4.0, 5.0, 0.5]
    root = [1.0, 1.0, 0.0, 0.5, 0.0, 9.0]
    out = _outcome(cost, root, alive=[True, True, True, True, True, False])  # 5 is dead, cheapest by cost
    pool = _merge(None, out, np.arange(6), np.zeros((6, 2, 153)), keep=4, anchored=2, extra_root=10.0)
    # by cost: 0, 1; then among 2, 3, 4 by cost + 10 x root: 2 -> 3.0, 4 -> 5.0, 3 -> 9.0
    assert pool.outcome.states[:, 0, 0].tolist() == [0.0, 1.0, 2.0, 4.0]
    plain = _merge(None, out, np.arange(6), np.zeros((6, 2, 153)), keep=4)
    assert plain.outcome.states[:, 0, 0].tolist() == [0.0, 1.0, 2.0, 3.0]
    assert _merge(None, out, np.arange(6), np.zeros((6, 2, 153)), keep=4, anchored=0,
                  extra_root=10.0).outcome.states[:, 0, 0].tolist() == [0.0, 1.0, 2.0, 3.0]


def test_merging_batch_by_batch_keeps_what_one_selection_over_all_would():
    rng = np.random.default_rng(3)
    cost, root = rng.uniform(0, 1, 60), rng.uniform(0, 0.1, 60)
    alive = rng.uniform(size=60) > 0.2
    whole = _outcome(cost, root, alive)
    once = _merge(None, whole, np.arange(60), np.zeros((60, 2, 153)), keep=8, anchored=3, extra_root=7.0)
    pool = None
    for lo in range(0, 60, 12):
        part = _outcome(cost[lo:lo + 12], root[lo:lo + 12], alive[lo:lo + 12])
        part = dataclasses.replace(part, states=whole.states[lo:lo + 12])
        pool = _merge(pool, part, np.arange(lo, lo + 12), np.zeros((12, 2, 153)), keep=8, anchored=3, extra_root=7.0)
    np.testing.assert_array_equal(pool.outcome.states, once.outcome.states)
    np.testing.assert_array_equal(pool.elite, once.elite)


def test_root_cost_is_what_a_higher_root_weight_adds():
    """The batched simulator's ``root_cost``: raising ``cost.root_position`` by w raises every
    candidate's cost by w x root_cost (same states), the relation the anchored elites stand on."""
    cfg, _, scene, ref = _problem()
    outs = []
    for weight in (SMALL.cost.root_position, SMALL.cost.root_position + 300.0):
        tc = SMALL.replace(cost=dataclasses.replace(SMALL.cost, root_position=weight))
        backend = make_backend(scene, tc.samples, SimConfig())
        try:
            sim = make_simulator(backend, scene, ref, cfg.task, tc, cfg.sim.substeps)
            starts = np.repeat(ref.kinematic_states(np.array([0]), 1), 4, axis=0)
            offsets = np.random.default_rng(1).normal(0.0, 0.15, (4, 5, 153))
            outs.append(sim.run(starts, np.zeros((4, 2), int), 0, 1, offsets, window=2))
        finally:
            backend.close()
    low, high = outs
    np.testing.assert_array_equal(low.states, high.states)
    np.testing.assert_array_equal(low.root_cost, high.root_cost)
    assert (low.root_cost > 0).all()
    np.testing.assert_allclose(high.cost, low.cost + 300.0 * low.root_cost, rtol=1e-5)


def test_a_search_with_anchored_elites_tracks_and_replays_exactly():
    """The result may be the plain search's (it follows the best elite by the cost itself), but the
    elites kept are not, and what is chosen replays exactly."""
    tracker, backend = _tracker(SMALL.replace(anchored_elites=2, anchored_root_position=1e6))
    plain_tracker, plain_backend = _tracker()
    try:
        state = tracker.run(_start())
        plain = plain_tracker.run(_start(), max_frames=3)
    finally:
        backend.close()
        plain_backend.close()
    r = result_of(state)
    assert r.finished
    first = [node.states[-1] for node in state.nodes if node.frame == 3]
    plain_first = [node.states[-1] for node in plain.nodes]
    assert len(first) == len(plain_first) == SMALL.elites
    assert any(not any(np.array_equal(a, b) for b in plain_first) for a in first)
    _, _, scene, _ = _problem()
    backend = make_backend(scene, 1, SimConfig())
    try:
        np.testing.assert_array_equal(replay_controls(backend, r.states[0], r.targets), r.states)
    finally:
        backend.close()


def test_tight_s6_rules_hold_on_every_chosen_state():
    """With S.6 (iv) tightened to 6 cm, every committed frame keeps the joints within it."""
    cfg, _, scene, ref = _problem()
    term = dataclasses.replace(cfg.task.termination, joints_threshold=0.06)
    task = dataclasses.replace(cfg.task, termination=term)
    tracker, backend = _tracker(SMALL.replace(max_backtracks=2), task=task)
    try:
        r = result_of(tracker.run(_start()))
    finally:
        backend.close()
    got = StateTargets(scene)(r.states[1:])
    dist = np.linalg.norm(got.body_pos - ref.body_pos[0, r.frames[1:]].numpy(), axis=-1).mean(axis=-1)
    assert len(dist) > 0 and (dist <= 0.06).all()


@functools.lru_cache(maxsize=1)
def _impossible_search():
    """A search whose first window nothing survives (S.6 (iv) at 0.1 mm), given up."""
    cfg, _, _, _ = _problem()
    term = dataclasses.replace(cfg.task.termination, joints_threshold=1e-4)  # nothing can stay that close
    task = dataclasses.replace(cfg.task, termination=term)
    tracker, backend = _tracker(SMALL.replace(retries=1, max_backtracks=1), task=task)
    try:
        return tracker.run(_start())
    finally:
        backend.close()


def test_an_impossible_window_stops_with_a_clear_reason():
    state = _impossible_search()
    assert state.stopped.startswith("no candidate survived the window after frame 0")
    assert "joints" in state.stopped
    r = result_of(state)
    assert not r.finished and r.states.shape[0] == 1


def _node(parent, frame, cost):
    return Node(parent=parent, frame=frame, targets=np.zeros((3, 153)), states=np.full((3, 2), float(frame)),
                hand_contact=np.zeros((3, 2), dtype=bool), step_cost=np.full(3, cost), counters=np.zeros(2),
                knots=np.zeros((2, 153)), horizon=9)


def test_the_result_after_a_backtrack_is_the_trajectory_that_reached_farthest():
    state = new_search(np.zeros(2), 0, 30, 1, seed=0)
    state.nodes = [_node(START, 3, 1.0), _node(START, 3, 2.0),  # window 0-3, two elites
                   _node(0, 6, 5.0), _node(1, 6, 1.0)]          # window 3-6 from each
    state.stack = [Boundary(0, [START]), Boundary(3, [0, 1])]   # backtracked from 6 to 3
    assert farthest_node(state) == 3  # at frame 6, total cost 2 + 1 beats 1 + 5
    r = result_of(state)
    assert r.frames.tolist() == list(range(7)) and r.states[-1, 0] == 6.0
    state.stack.append(Boundary(6, [2, 3]))  # the boundary is the farthest: its best elite
    assert farthest_node(state) == 2


def test_a_window_no_candidate_survives_is_recorded_with_the_rules_that_stopped_it():
    state = copy.deepcopy(_impossible_search())
    assert state.stall_frame == 0 and set(state.stall_deaths) == {"joints"}
    assert state.stall_deaths["joints"] > 0
    r = result_of(state)
    assert (r.stall_frame, r.stall_deaths) == (state.stall_frame, state.stall_deaths)
    again = search_state_from_arrays(search_state_arrays(state), "<test>")
    assert (again.stall_frame, again.stall_deaths) == (state.stall_frame, state.stall_deaths)
    rewind(state, 0, 3)
    assert state.stall_frame == -1 and state.stall_deaths == {}


def test_the_s6_margins_add_to_every_candidates_cost():
    """With the joints margin on from 0 m, each step of a candidate costs more by w x its mean
    joint distance squared: the same batch, the same states, a higher cost everywhere."""
    cfg, _, scene, ref = _problem()
    costs = []
    for margin in (0.0, 100.0):
        tc = SMALL.replace(cost=dataclasses.replace(SMALL.cost, joints_margin=margin, margin_onset=0.0))
        backend = make_backend(scene, tc.samples, SimConfig())
        try:
            sim = make_simulator(backend, scene, ref, cfg.task, tc, cfg.sim.substeps)
            starts = np.repeat(ref.kinematic_states(np.array([0]), 1), 4, axis=0)
            offsets = np.random.default_rng(0).normal(0.0, 0.1, (4, 4, 153))
            out = sim.run(starts, np.zeros((4, 2), int), 0, 1, offsets, window=2)
        finally:
            backend.close()
        costs.append(out)
    off, on = costs
    np.testing.assert_array_equal(off.states, on.states)
    assert off.alive.all() and (on.step_cost > off.step_cost).all() and (on.cost > off.cost).all()


def test_a_search_stopped_at_each_backtrack_goes_on_to_the_uninterrupted_result():
    """``stop_at_backtrack`` stops right after each backtrack (YIELDED); run again from there each
    time, the search ends exactly where the uninterrupted one does."""
    cfg, _, _, _ = _problem()
    term = dataclasses.replace(cfg.task.termination, joints_threshold=0.04)  # 2 backtracks, then it gives up
    task = dataclasses.replace(cfg.task, termination=term)
    tracker, backend = _tracker(SMALL.replace(max_backtracks=2), task=task)
    try:
        whole = result_of(tracker.run(_start()))
        state, yields = _start(), 0
        while True:
            state = tracker.run(state, stop_at_backtrack=True)
            if state.stopped != YIELDED:
                break
            yields += 1
            assert state.backtracks == yields
            state.stopped = ""
        pieces = result_of(state)
    finally:
        backend.close()
    assert yields == whole.backtracks == 2
    np.testing.assert_array_equal(pieces.states, whole.states)
    np.testing.assert_array_equal(pieces.targets, whole.targets)
    assert pieces.stopped == whole.stopped


def test_anchored_elites_need_an_elite_that_follows_the_cost_itself():
    with pytest.raises(RephoError, match="anchored_elites"):
        TrackerConfig(elites=4, anchored_elites=4)
    with pytest.raises(RephoError, match="anchored_elites"):
        TrackerConfig(anchored_elites=-1)
    with pytest.raises(RephoError, match="anchored_root_position"):
        TrackerConfig(anchored_root_position=-1.0)
    assert TrackerConfig(elites=4, anchored_elites=3).anchored_elites == 3


def _planned_node(knots):
    """A 3-step window chosen with ``knots`` over a 6-step horizon."""
    return dataclasses.replace(_node(START, 3, 0.0), knots=knots, horizon=6)


def test_warm_starts_carry_each_plan_scaled_by_the_decay_and_the_start_plan_as_it_is():
    rng = np.random.default_rng(0)
    knots = rng.normal(size=(2, 153))
    weights = interpolation_matrix(2, 6)
    start = rng.normal(size=(2, 153))
    whole = warm_starts([None, _planned_node(knots)], start, weights, 1.0)
    np.testing.assert_array_equal(whole[0], start)
    np.testing.assert_array_equal(whole[1], shifted_mean(knots[None], weights, 3, weights)[0])
    half = warm_starts([None, _planned_node(knots)], start, weights, 0.5)
    np.testing.assert_array_equal(half[0], start)
    np.testing.assert_allclose(half[1], 0.5 * whole[1])
    np.testing.assert_array_equal(warm_starts([_planned_node(knots)], start, weights, 0.0)[0], np.zeros((2, 153)))


def _noiseless_targets(decay):
    """PD targets and nominal targets of a search without noise whose first window follows a
    constant 0.05 rad start plan."""
    zero = dataclasses.replace(SMALL.sigmas, legs=0.0, toes=0.0, spine=0.0, neck=0.0, arms=0.0, wrists=0.0)
    tracker, backend = _tracker(SMALL.replace(warm_decay=decay, sigmas=zero, hand_sigma=0.0))
    try:
        _, _, _, ref = _problem()
        state = new_search(ref.kinematic_states(np.array([0]), 1)[0], 0, FRAMES - 1, 1, 0,
                           start_plan=np.full((SMALL.knots, 153), 0.05))
        r = result_of(tracker.run(state, max_frames=6))
        nominal = np.stack([tracker.sim.nominal_targets(int(f), 1) for f in r.frames[1:]])
    finally:
        backend.close()
    return r.targets, nominal


def test_with_no_carried_plan_each_window_after_the_first_samples_around_the_reference():
    w = SMALL.window
    targets, nominal = _noiseless_targets(0.0)
    np.testing.assert_allclose(targets[:w], nominal[:w] + 0.05, atol=1e-12)  # the start plan
    np.testing.assert_array_equal(targets[w:], nominal[w:])                   # nothing carried
    carried, nominal = _noiseless_targets(1.0)
    np.testing.assert_allclose(carried, nominal + 0.05, atol=1e-12)           # carried whole


def test_warm_decay_outside_zero_to_one_is_a_config_error():
    with pytest.raises(RephoError, match="warm_decay"):
        TrackerConfig(warm_decay=1.5)


class _CountingBackend:
    """Counts the env steps it simulates; ``every``: steps all envs whatever it is asked (the search
    before it skipped the candidates out of the running)."""

    def __init__(self, inner, every: bool):
        self.inner, self.every, self.stepped = inner, every, 0
        self.num_envs, self.scene, self.state_dim = inner.num_envs, inner.scene, inner.state_dim

    def step(self, targets, env_ids=None):
        ids = None if self.every else env_ids
        self.inner.step(targets, ids)
        self.stepped += self.num_envs if ids is None else len(ids)

    def __getattr__(self, name):
        return getattr(self.inner, name)


def test_candidates_out_of_the_running_are_not_simulated_and_the_search_is_unchanged():
    """A candidate dropped in its window, or failed in its look-ahead, is no longer stepped: the
    search is the one that steps them (bit-exact), with fewer env steps simulated, and its
    control-step count is the steps simulated."""
    cfg, _, scene, ref = _problem()
    term = dataclasses.replace(cfg.task.termination, joints_threshold=0.06)  # many candidates die
    task = dataclasses.replace(cfg.task, termination=term)
    tc = SMALL.replace(max_backtracks=2)
    runs = []
    for every in (False, True):
        backend = make_backend(scene, tc.samples, SimConfig(num_threads=0))
        counting = _CountingBackend(backend, every)
        try:
            state = SamplingTracker(make_simulator(counting, scene, ref, task, tc, cfg.sim.substeps), tc).run(_start())
        finally:
            backend.close()
        runs.append((state, result_of(state), counting.stepped))
    (skip, a, skip_steps), (every, b, every_steps) = runs
    np.testing.assert_array_equal(a.targets, b.targets)
    np.testing.assert_array_equal(a.states, b.states)
    assert skip.windows == every.windows and skip.backtracks == every.backtracks
    assert skip_steps == skip.control_steps < every_steps
