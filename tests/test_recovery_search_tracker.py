"""SearchTracker's rollout cache: exact continuation of a search the budget cut, and the rewind of a
search when a target or a contact point (the cost's Eq. 10 term) it read changes."""

from __future__ import annotations

import dataclasses

import numpy as np

from repho.assets.scene import build_scene
from repho.control.candidates import make_simulator
from repho.control.config import TrackerConfig
from repho.control.start_velocity import StartVelocities
from repho.data.example import generate_example
from repho.presets import resolve
from repho.recovery.search_tracker import SearchTracker, cache_from_arrays
from repho.sim.config import SimConfig
from repho.sim.factory import make_backend
from repho.sim.state import StateLayout
from repho.task.reference import StateTargets, build_reference
from repho.utils.array_dict import section

T = 16
TC = TrackerConfig(samples=16, elites=4, window=3, lookahead=3, rounds=1)


def _tracker(tc: TrackerConfig = TC, first: int = 0, start_velocity_windows: tuple[int, ...] = ()) -> SearchTracker:
    cfg = resolve("cpu")
    seq = generate_example().slice(first, first + T)
    scene = build_scene(seq, cfg.scene)
    ref = build_reference(seq, scene, cfg.task)
    sim = make_simulator(make_backend(scene, tc.samples, SimConfig()), scene, ref, cfg.task, tc, cfg.sim.substeps)
    layout = StateLayout.from_scene(scene)
    return SearchTracker(sim, tc, ref, StateTargets(scene), layout.qvel, lambda s: s,
                         cfg.task.contact_point_distance, seed=0,
                         start_velocities=StartVelocities(ref, layout, start_velocity_windows))


def _start(tracker: SearchTracker) -> np.ndarray:
    return tracker.reference.kinematic_states(np.array([0]), 1)[0]


def test_a_search_cut_by_the_budget_continues_to_the_uninterrupted_result():
    fresh = _tracker()
    whole = fresh.rollout(0, _start(fresh), 1, 9)
    cut = _tracker()
    first = cut.rollout(0, _start(cut), 1, 9, budget_s=0.0)
    assert first.rollout.frames.tolist() == [0] and not first.terminated
    cut.rollout(0, _start(cut), 1, 9, budget_s=0.4)  # cut somewhere (or not at all)
    again = cut.rollout(0, _start(cut), 1, 9)
    assert cut.cache.continued >= 1
    np.testing.assert_array_equal(again.rollout.frames, whole.rollout.frames)
    np.testing.assert_array_equal(again.rollout.states, whole.rollout.states)
    hits = cut.cache.hits
    assert cut.rollout(0, _start(cut), 1, 9) is again and cut.cache.hits == hits + 1


def test_a_target_change_invalidates_only_searches_that_read_it():
    tracker = _tracker()
    run = tracker.rollout(0, _start(tracker), 1, 3)  # reads frames 0..3 + 6 look-ahead + 1 = 10
    far = tracker.reference.kinematic_states(np.array([14]), 1)
    tracker.set_tracking_target(1, np.array([14]), far, 1)
    assert tracker.rollout(0, _start(tracker), 1, 3) is run
    tracker.set_tracking_target(-1, np.array([2]), far, 1)  # the other direction's target
    assert tracker.rollout(0, _start(tracker), 1, 3) is run
    near = tracker.reference.kinematic_states(np.array([8]), 1)
    near[:3] += 0.05
    tracker.set_tracking_target(1, np.array([8]), near, 1)
    rerun = tracker.rollout(0, _start(tracker), 1, 3)
    assert rerun is not run and tracker.stats.rollouts == 2 and tracker.cache.rewound == 1


def test_a_search_from_a_kinematic_state_starts_with_the_other_velocities_one_from_a_physical_state_without():
    tracker = _tracker(start_velocity_windows=(0, 9))
    run = tracker.rollout(0, _start(tracker), 1, 3)
    (first,) = tracker.cache.entries.values()
    assert first.search.start_alternatives.shape == (2, run.rollout.states.shape[1])
    physical = run.rollout.states[-1]  # a simulated state: its velocities are its own
    tracker.rollout(int(run.rollout.frames[-1]), physical, 1, 3)
    later = [e for e in tracker.cache.entries.values() if e is not first]
    assert len(later) == 1 and later[0].search.start_alternatives is None


def test_a_search_asked_for_from_one_of_its_start_alternatives_is_the_search_that_holds_it():
    """A recovery buffer holds the start a search began from, which may be an alternative; asked
    for from there (the result pass), the search that chose it goes on, no new one starts."""
    tracker = _tracker(start_velocity_windows=(0, 9))
    kinematic = _start(tracker)
    cut = tracker.rollout(0, kinematic, 1, 9, budget_s=0.0)
    (entry,) = tracker.cache.entries.values()
    alternative = entry.search.start_alternatives[0]
    again = tracker.rollout(0, alternative, 1, 9)
    assert list(tracker.cache.entries.values()) == [entry] and tracker.cache.continued == 1
    assert len(again.rollout.frames) > len(cut.rollout.frames)


def _moved(tracker: SearchTracker, frame: int) -> np.ndarray:
    state = tracker.reference.kinematic_states(np.array([frame]), 1)
    state[:, :3] += 0.05
    return state


def test_a_search_whose_target_changed_is_rewound_to_before_the_change_and_continued():
    """Window 3, look-ahead 3: the boundary at frame 3 read frames up to 7 (6 ahead of frame 0, plus
    one for the velocities), the one at 6 up to 10. A change at frame 11 keeps frames 0..6, and
    what follows is the continuation over the new target; a change at frame 5 leaves the start
    alone, and the rewound search is then the fresh search over the new target."""
    tracker = _tracker()
    run = tracker.rollout(0, _start(tracker), 1, 12)
    assert run.rollout.frames[-1] == 12
    tracker.set_tracking_target(1, np.array([11]), _moved(tracker, 11), 1)
    again = tracker.rollout(0, _start(tracker), 1, 12)
    assert tracker.cache.rewound == 1 and again.rollout.frames[-1] == 12
    np.testing.assert_array_equal(again.rollout.states[:7], run.rollout.states[:7])
    np.testing.assert_array_equal(again.rollout.rewards[:6], run.rollout.rewards[:6])
    assert again.rollout.rewards[10] != run.rollout.rewards[10]  # the step onto frame 11, scored anew
    steps = tracker.stats.control_steps
    tracker.set_tracking_target(1, np.array([5]), _moved(tracker, 5), 1)
    rewound = tracker.rollout(0, _start(tracker), 1, 12)
    fresh = _tracker()
    fresh.set_tracking_target(1, np.array([11]), _moved(fresh, 11), 1)
    fresh.set_tracking_target(1, np.array([5]), _moved(fresh, 5), 1)
    whole = fresh.rollout(0, _start(fresh), 1, 12)
    np.testing.assert_array_equal(rewound.rollout.states, whole.rollout.states)
    assert tracker.stats.control_steps - steps == fresh.stats.control_steps


def test_a_search_handed_its_own_states_as_targets_keeps_its_place():
    """Alg. 3 line 66 on a search: its own states at frames 1-4, more than the look-ahead behind
    where it stands (frame 12), change nothing it goes on to read; a state it did not reach there,
    or its own state near where it stands, does."""
    tracker = _tracker()
    run = tracker.rollout(0, _start(tracker), 1, 12)
    own = np.arange(1, 5)
    tracker.set_tracking_target(1, own, run.rollout.states[own], 1)
    assert tracker.rollout(0, _start(tracker), 1, 12) is run and tracker.cache.rewound == 0
    tracker.set_tracking_target(1, np.array([10]), run.rollout.states[[10]], 1)
    assert tracker.rollout(0, _start(tracker), 1, 12) is not run and tracker.cache.rewound == 1
    other = tracker.rollout(0, _start(tracker), 1, 12)
    tracker.set_tracking_target(1, np.array([2]), _moved(tracker, 2), 1)
    assert tracker.rollout(0, _start(tracker), 1, 12) is not other and tracker.cache.rewound == 2


def test_its_state_arrays_restore_targets_versions_and_every_search():
    tracker = _tracker()
    kept = tracker.rollout(0, _start(tracker), 1, 3)  # reads frames 0..10
    nine = tracker.reference.kinematic_states(np.array([9]), 1)[0]
    tracker.rollout(9, nine, 1, 3)
    tracker.set_tracking_target(1, np.array([12]), _moved(tracker, 12), 1)  # changes the search from frame 9 only
    arrays = tracker.state_arrays()
    assert sorted(arrays["cache/keys"]) == sorted(tracker.cache.entries)
    fresh = _tracker()
    fresh.load_state_arrays(arrays, "<test>")
    assert fresh.version == tracker.version and fresh.cache.hits == tracker.cache.hits
    np.testing.assert_array_equal(fresh.reference.body_pos, tracker.reference.body_pos)
    np.testing.assert_array_equal(fresh.reference.distance, tracker.reference.distance)
    again = fresh.rollout(0, _start(fresh), 1, 3)
    assert fresh.stats.rollouts == tracker.stats.rollouts and fresh.cache.hits == tracker.cache.hits + 1
    for name in ("frames", "states", "cps", "rewards"):
        np.testing.assert_array_equal(getattr(again.rollout, name), getattr(kept.rollout, name))
    np.testing.assert_array_equal(again.joints, kept.joints)
    # the changed search is rewound alike in both
    np.testing.assert_array_equal(fresh.rollout(9, nine, 1, 3).rollout.states,
                                  tracker.rollout(9, nine, 1, 3).rollout.states)
    assert fresh.cache.rewound == tracker.cache.rewound == 1


def test_a_contact_table_change_invalidates_only_searches_that_read_it():
    tracker = _tracker()
    run = tracker.rollout(0, _start(tracker), 1, 3)  # reads frames 0..10
    table = tracker.reference.contact_points[0].cpu().numpy().copy()
    assert (table == -1).all()
    tracker.set_contact_table(1, table)  # the same table: nothing changed
    assert tracker.rollout(0, _start(tracker), 1, 3) is run
    far = table.copy()
    far[14, :16] = 5  # left hand paired at frame 14 only: not read by that search
    tracker.set_contact_table(1, far)
    assert tracker.rollout(0, _start(tracker), 1, 3) is run
    near = far.copy()
    near[2, :16] = 5
    tracker.set_contact_table(1, near)
    rerun = tracker.rollout(0, _start(tracker), 1, 3)
    assert rerun is not run and tracker.stats.rollouts == 2


def test_the_search_cost_pays_for_hands_away_from_their_contact_points():
    """Eq. 10 in the search's cost: on frames where the left hand is labelled in contact, pairing its
    joints with an object point raises the candidates' cost by the term's weight x E^cp, nothing else."""
    cfg = resolve("cpu")
    seq = generate_example().slice(84, 94)  # the example's hands are labelled in contact from frame 86
    scene = build_scene(seq, cfg.scene)
    ref = build_reference(seq, scene, cfg.task)
    assert bool(ref.contact[2:, 0].all())
    sim = make_simulator(make_backend(scene, 2, SimConfig()), scene, ref, cfg.task, TC, cfg.sim.substeps)
    start = ref.kinematic_states(np.array([0, 0]), 1)
    offsets = np.zeros((2, 6, 153))
    plain = sim.run(start, np.zeros((2, 2), dtype=np.int64), 0, 1, offsets, 3)
    table = np.full((ref.num_frames, 32), -1, dtype=np.int64)
    table[:, :16] = 0  # every left-hand joint paired with object point 0, at every frame
    ref.set_contact_points(1, table)
    paired = sim.run(start, np.zeros((2, 2), dtype=np.int64), 0, 1, offsets, 3)
    np.testing.assert_array_equal(paired.states, plain.states)  # the cost does not change the physics
    extra = paired.step_cost - plain.step_cost
    assert (extra[:, 1:] > 0).all()  # frames 2.. (steps 1, 2) are labelled: the hands are cm from point 0
    assert (extra < cfg.control.cost.contact_point * 1.0).all()  # E^cp < 1 m^2 here


def test_a_tracking_target_update_drops_the_reach_feed_forward_there_and_the_state_keeps_it_dropped():
    tc = dataclasses.replace(TC, reach_surface=True)
    tracker = _tracker(tc, first=84)  # the example's hands take the box at frame 86
    held = np.flatnonzero(np.abs(tracker.sim.reach_bias).sum(axis=1) > 1e-6)
    assert held.size >= 2, "the hands should reach for the box"
    f, g = int(held[0]), int(held[-1])

    def offset(frame):
        return tracker.sim.nominal_targets(frame, 1) - tracker.reference.hinge[0, frame].reshape(-1).double().numpy()

    before, other = offset(f), offset(g)
    tracker.set_tracking_target(1, np.array([f]), tracker.reference.kinematic_states(np.array([f]), 1), 1)
    np.testing.assert_allclose(offset(f), before - tracker.sim.reach_bias[f], atol=1e-12)
    np.testing.assert_array_equal(offset(g), other)
    assert tracker.reference.replaced[0, f] and not tracker.reference.replaced[1, f]  # the backward target kept
    fresh = _tracker(tc, first=84)
    fresh.load_state_arrays(tracker.state_arrays(), "<test>")
    np.testing.assert_array_equal(fresh.reference.replaced, tracker.reference.replaced)
    restored = fresh.sim.nominal_targets(f, 1) - fresh.reference.hinge[0, f].reshape(-1).double().numpy()
    np.testing.assert_array_equal(restored, offset(f))  # the restored search leaves it out at f too


def test_a_rollout_with_no_time_returns_what_the_search_found_without_searching():
    tracker = _tracker()
    cut = tracker.rollout(0, _start(tracker), 1, 12, budget_s=0.3)
    steps = tracker.stats.control_steps
    again = tracker.rollout(0, _start(tracker), 1, 12, budget_s=0.0)
    assert tracker.stats.control_steps == steps
    np.testing.assert_array_equal(again.rollout.states, cut.rollout.states)


def test_a_search_the_budget_stopped_says_where_it_was_stuck_and_the_cache_keeps_it():
    tracker = _tracker()
    tracker.rollout(0, _start(tracker), 1, 12, budget_s=0.0)
    (entry,) = tracker.cache.entries.values()
    entry.search.stall_frame, entry.search.stall_deaths = 3, {"joints": 2, "object": 5}
    run = tracker.rollout(0, _start(tracker), 1, 12, budget_s=0.0)
    assert run.stuck == "last window with no survivor after frame 3 (object 5, joints 2)"
    entry.run = run  # as a finished search's is
    again = cache_from_arrays(section(tracker.state_arrays(), "cache"), "<test>")
    assert next(iter(again.entries.values())).run.stuck == run.stuck


def test_the_held_rollout_is_the_farthest_cached_search_as_it_stands_even_after_its_targets_changed():
    tracker = _tracker()
    assert tracker.held_rollout(0, 1) is None
    short = tracker.rollout(0, _start(tracker), 1, 3)
    run = tracker.rollout(0, _start(tracker), 1, 12)  # another search (max_steps differs), farther
    held = tracker.held_rollout(0, 1)
    assert len(short.rollout.frames) < len(held.rollout.frames)
    np.testing.assert_array_equal(held.rollout.states, run.rollout.states)
    np.testing.assert_array_equal(held.joints, run.joints)
    tracker.set_tracking_target(1, np.array([5]), _moved(tracker, 5), 1)
    steps, rewound = tracker.stats.control_steps, tracker.cache.rewound
    still = tracker.held_rollout(0, 1)  # nothing is rewound or searched
    np.testing.assert_array_equal(still.rollout.states, run.rollout.states)
    assert tracker.stats.control_steps == steps and tracker.cache.rewound == rewound
    assert tracker.held_rollout(0, -1) is None and tracker.held_rollout(1, 1) is None
