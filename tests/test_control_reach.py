"""The reach feed-forward: a palm the reference says holds the object is moved (first order, at the
reference pose) to the asked signed distance from the object's surface, by its own arm only, and
nothing moves where the reference does not hold."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from _example_kinematics import example_kinematics

from repho.assets.scene import build_scene
from repho.control.config import TrackerConfig
from repho.control.hand_space import arm_hinges
from repho.control.reach import EliteReach, palm_displacements, palm_gap, reach_offsets
from repho.data.example import generate_example
from repho.errors import RephoError
from repho.sim.state import STATE_SPEC

GAP = -0.025
"""The default target, metres."""


@pytest.fixture(scope="module")
def example():
    return example_kinematics()


def _object_moved(model, states, shift):
    """The states with the object translated by ``shift`` (3,): its hands now float or sink."""
    adr = model.jnt_qposadr[model.body("object").jntadr[0]]
    d = mujoco.MjData(model)
    out = states.copy()
    for t in range(states.shape[0]):
        mujoco.mj_setState(model, d, states[t], STATE_SPEC)
        d.qpos[adr:adr + 3] += shift
        mujoco.mj_getState(model, d, out[t], STATE_SPEC)
    return out


def _with_hinge_offsets(model, layout, states, offsets):
    d = mujoco.MjData(model)
    out = states.copy()
    for t in range(states.shape[0]):
        mujoco.mj_setState(model, d, states[t], STATE_SPEC)
        d.qpos[np.asarray(layout.hinge_qpos).reshape(-1)] += offsets[t]
        mujoco.mj_getState(model, d, out[t], STATE_SPEC)
    return out


def test_palm_gap_is_signed_and_points_from_the_palm_to_the_object():
    xml = """<mujoco><worldbody><geom type="sphere" size="0.1"/>
             <body pos="{x} 0 0"><geom type="box" size="0.1 0.1 0.1"/></body></worldbody></mujoco>"""
    for x, expected in ((0.3, 0.1), (0.15, -0.05)):
        model = mujoco.MjModel.from_xml_string(xml.format(x=x))
        data = mujoco.MjData(model)
        mujoco.mj_kinematics(model, data)
        dist, direction, point = palm_gap(model, data, [0], [1])
        assert dist == pytest.approx(expected)
        np.testing.assert_allclose(direction, [1.0, 0.0, 0.0], atol=1e-9)
        np.testing.assert_allclose(point, [0.1, 0.0, 0.0], atol=1e-9)


def test_reach_brings_floating_palms_to_the_asked_gap(example):
    scene, layout, states, contact = example
    held = np.flatnonzero(contact.all(axis=1))
    assert held.size > 10
    frames = held[:: max(1, held.size // 8)]
    moved = _object_moved(scene.model, states[frames], np.array([0.0, 0.0, 0.04]))  # box 4 cm up
    before, _ = palm_displacements(scene.model, moved, contact[frames], GAP, 1.0)
    offsets = reach_offsets(scene.model, layout, moved, contact[frames], GAP, 1.0, 0.0)
    after, _ = palm_displacements(scene.model, _with_hinge_offsets(scene.model, layout, moved, offsets),
                                  contact[frames], GAP, 1.0)
    far = np.linalg.norm(before, axis=-1)
    near = np.linalg.norm(after, axis=-1)
    assert far.mean() > 0.02  # the test moved the palms off their gap
    assert near.mean() < 0.35 * far.mean()
    arms = np.union1d(arm_hinges(0), arm_hinges(1))
    assert np.all(offsets[:, np.setdiff1d(np.arange(offsets.shape[1]), arms)] == 0.0)


def test_only_holding_hands_are_moved_and_the_shift_is_capped(example):
    scene, layout, states, contact = example
    held = np.flatnonzero(contact.all(axis=1))[:4]
    moved = _object_moved(scene.model, states[held], np.array([0.0, 0.0, 0.08]))
    left_only = np.zeros((held.size, 2), dtype=bool)
    left_only[:, 0] = True
    offsets = reach_offsets(scene.model, layout, moved, left_only, GAP, 0.02, 0.0)
    assert np.all(offsets[:, arm_hinges(1)] == 0.0)
    assert np.abs(offsets[:, arm_hinges(0)]).max() > 0
    shift, _ = palm_displacements(scene.model, moved, left_only, GAP, 0.02)
    assert np.linalg.norm(shift, axis=-1).max() <= 0.02 + 1e-12
    none = reach_offsets(scene.model, layout, moved, np.zeros_like(left_only), GAP, 0.1, 2.0)
    assert np.all(none == 0.0)


def test_smoothing_turns_a_grasp_onset_into_a_ramp(example):
    scene, layout, states, contact = example
    held = np.flatnonzero(contact.all(axis=1))[:12]
    moved = _object_moved(scene.model, states[held], np.array([0.0, 0.0, 0.05]))
    onset = np.zeros((held.size, 2), dtype=bool)
    onset[6:] = True
    sharp = reach_offsets(scene.model, layout, moved, onset, GAP, 0.1, 0.0)
    smooth = reach_offsets(scene.model, layout, moved, onset, GAP, 0.1, 2.0)
    assert np.all(sharp[:6] == 0.0) and np.abs(smooth[5]).max() > 0
    assert np.abs(np.diff(smooth, axis=0)).max() < np.abs(np.diff(sharp, axis=0)).max()


def test_reach_settings_are_validated():
    with pytest.raises(RephoError, match="reach_max_shift"):
        TrackerConfig(reach_max_shift=-0.1)
    with pytest.raises(RephoError, match="reach_smoothing_frames"):
        TrackerConfig(reach_smoothing_frames=-1.0)
    with pytest.raises(RephoError, match="reach_closed_loop needs reach_surface"):
        TrackerConfig(reach_closed_loop=True)


def test_the_closed_loop_reach_of_a_state_is_the_unsmoothed_reach_of_that_state(example):
    scene, layout, states, contact = example
    held = np.flatnonzero(contact.all(axis=1))[:3]
    moved = _object_moved(scene.model, states[held], np.array([0.03, 0.0, 0.04]))
    elite = EliteReach(scene.model, layout, GAP, 0.1)
    both = elite.offsets(moved, np.array([True, True]))
    np.testing.assert_allclose(both, reach_offsets(scene.model, layout, moved, contact[held], GAP, 0.1, 0.0),
                               atol=1e-12)
    assert np.abs(both).max() > 0
    np.testing.assert_array_equal(elite.offsets(moved, np.array([True, True])), both)  # a function of the states
    assert np.all(elite.offsets(moved, np.array([False, False])) == 0.0)
    right = elite.offsets(moved, np.array([False, True]))
    assert np.all(right[:, arm_hinges(0)] == 0.0) and np.abs(right[:, arm_hinges(1)]).max() > 0


def test_a_closed_loop_search_replays_open_loop_bit_exactly():
    from repho.control.candidates import make_simulator
    from repho.control.result import replay_controls
    from repho.control.search import SamplingTracker, new_search, result_of
    from repho.presets import resolve
    from repho.sim.config import SimConfig
    from repho.sim.factory import make_backend
    from repho.task.reference import build_reference

    cfg = resolve("cpu")
    seq = generate_example().slice(84, 92)  # the hands take the box at frame 86
    scene = build_scene(seq, cfg.scene)
    ref = build_reference(seq, scene, cfg.task)
    tc = TrackerConfig(samples=8, elites=2, window=3, lookahead=3, rounds=1, reach_surface=True, reach_closed_loop=True)
    backend = make_backend(scene, tc.samples, SimConfig())
    try:
        sim = make_simulator(backend, scene, ref, cfg.task, tc, cfg.sim.substeps)
        assert sim.reach_bias is None and sim.elite_reach is not None
        start = ref.kinematic_states(np.array([0]), 1)[0]
        assert sim.elite_bias(start[None], 0, 1) is None  # frame 1 holds nothing
        assert np.abs(sim.elite_bias(start[None], 3, 1)).max() > 0
        result = result_of(SamplingTracker(sim, tc).run(new_search(start, 0, 7, 1, 0)))
    finally:
        backend.close()
    assert result.frames.size == 8
    replay = make_backend(scene, 1, SimConfig())
    try:
        np.testing.assert_array_equal(replay_controls(replay, result.states[0], result.targets), result.states)
    finally:
        replay.close()
