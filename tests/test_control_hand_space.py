"""Task-space directions of the hands: a hinge offset along one moves its palm by what was asked
(first order, at the reference pose), only where the reference holds the object; the squeeze
brings the palms together; the search samples along them only when switched on."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from _example_kinematics import example_kinematics

from repho.assets.scene import build_scene
from repho.control.config import TrackerConfig
from repho.control.hand_space import (
    arm_hinges,
    direction_sigmas,
    hand_directions,
    knot_frames,
    palm_to_hinges,
    sample_task_offsets,
)
from repho.control.load import WRISTS
from repho.data.example import generate_example
from repho.errors import RephoError
from repho.sim.state import STATE_SPEC

STEP = 0.01
"""Metres asked of a palm in the finite-difference checks."""


@pytest.fixture(scope="module")
def example():
    scene, layout, states, contact = example_kinematics()
    return scene, layout, states, contact, hand_directions(scene.model, layout, states, contact)


def _palms(model, layout, state, hinge_offset):
    d = mujoco.MjData(model)
    mujoco.mj_setState(model, d, state, STATE_SPEC)
    d.qpos[np.asarray(layout.hinge_qpos).reshape(-1)] += hinge_offset
    mujoco.mj_kinematics(model, d)
    mujoco.mj_comPos(model, d)
    return np.array([d.xipos[model.body(name).id] for name in WRISTS])


def test_damped_least_squares_inverts_a_well_conditioned_jacobian():
    rng = np.random.default_rng(0)
    dofs = np.arange(153)
    hinges = arm_hinges(1)
    jac = np.zeros((3, 153))
    jac[:, hinges] = rng.standard_normal((3, hinges.size))
    rows = palm_to_hinges(jac, hinges, dofs, damping=1e-4)
    np.testing.assert_allclose(jac @ rows.T, np.eye(3), atol=1e-6)
    assert np.all(rows[:, np.setdiff1d(dofs, hinges)] == 0.0)
    damped = palm_to_hinges(jac, hinges, dofs, damping=1.0)
    assert np.linalg.norm(damped) < np.linalg.norm(rows)  # the regulariser shortens the step


def test_arm_hinges_are_the_collar_shoulder_and_elbow_of_each_side():
    # SMPL-H 13/14 thorax (collar), 16/17 shoulder, 18/19 elbow; actuator (j - 1) * 3 + axis
    assert arm_hinges(0).tolist() == [36, 37, 38, 45, 46, 47, 51, 52, 53]
    assert arm_hinges(1).tolist() == [39, 40, 41, 48, 49, 50, 54, 55, 56]


def test_each_direction_moves_its_palm_by_what_was_asked(example):
    scene, layout, states, contact, dirs = example
    both = np.flatnonzero(np.abs(dirs[:, 6]).sum(axis=1) > 0)
    assert both.size > 0
    t = int(both[both.size // 2])
    before = _palms(scene.model, layout, states[t], 0.0)
    for k in range(6):
        moved = _palms(scene.model, layout, states[t], STEP * dirs[t, k]) - before
        hand, axis = divmod(k, 3)
        np.testing.assert_allclose(moved[hand], STEP * np.eye(3)[axis], atol=0.15 * STEP)
        np.testing.assert_allclose(moved[1 - hand], 0.0, atol=1e-12)  # the other arm is not touched
    line = (before[1] - before[0]) / np.linalg.norm(before[1] - before[0])
    squeezed = _palms(scene.model, layout, states[t], STEP * dirs[t, 6])
    assert np.linalg.norm(squeezed[1] - squeezed[0]) == pytest.approx(np.linalg.norm(before[1] - before[0]) - 2 * STEP,
                                                                      abs=0.3 * STEP)
    np.testing.assert_allclose(squeezed[0] - before[0], STEP * line, atol=0.15 * STEP)


def test_directions_exist_only_where_the_reference_holds(example):
    _, _, _, contact, dirs = example
    assert np.all(dirs[~contact[:, 0], 0:3] == 0.0)
    assert np.all(dirs[~contact[:, 1], 3:6] == 0.0)
    assert np.all(dirs[~contact.all(axis=1), 6] == 0.0)
    held = contact[:, 0]
    assert np.all(np.abs(dirs[held, 0:3]).sum(axis=2) > 0)
    assert np.all(dirs[:, :, :36] == 0.0) and np.all(dirs[:, :, 57:] == 0.0)  # arms only


def test_knot_frames_follow_the_steps_and_the_direction():
    assert knot_frames(10, 1, 2, 9, 100).tolist() == [11, 19]
    assert knot_frames(10, -1, 2, 9, 100).tolist() == [9, 1]
    assert knot_frames(10, 1, 3, 9, 100).tolist() == [11, 15, 19]
    assert knot_frames(97, 1, 2, 9, 100).tolist() == [98, 99]  # clipped at the clip's end
    assert knot_frames(10, 1, 1, 9, 100).tolist() == [11]


def test_sampled_offsets_lie_along_the_directions_and_scale_with_sigma():
    rng = np.random.default_rng(1)
    dirs = np.zeros((2, 7, 153))
    dirs[:, 6, 40] = 2.0
    sigma = direction_sigmas(0.0, 0.03)
    out = sample_task_offsets(rng, dirs, sigma, 4000)
    assert out.shape == (4000, 2, 153)
    assert np.all(np.delete(out, 40, axis=2) == 0.0)
    assert np.std(out[:, 0, 40]) == pytest.approx(0.06, rel=0.05)
    assert np.all(sample_task_offsets(rng, dirs, direction_sigmas(0.0, 0.0), 3) == 0.0)


def test_negative_sigmas_are_refused():
    with pytest.raises(RephoError, match="hand_sigma"):
        TrackerConfig(hand_sigma=-0.01)
    with pytest.raises(RephoError, match="squeeze_sigma"):
        TrackerConfig(squeeze_sigma=-0.01)


def _first_batch(tc: TrackerConfig):
    """The offsets of the first batch of candidates a search at a held frame of the example simulates."""
    from repho.control.candidates import make_simulator
    from repho.control.search import SamplingTracker, new_search
    from repho.presets import resolve
    from repho.sim.config import SimConfig
    from repho.sim.factory import make_backend
    from repho.task.reference import build_reference

    cfg = resolve("cpu")
    full = generate_example()
    held = np.flatnonzero(np.asarray(full.contact, dtype=bool).all(axis=1))
    seq = full.slice(int(held[len(held) // 2]), int(held[len(held) // 2]) + 6)
    scene = build_scene(seq, cfg.scene)
    ref = build_reference(seq, scene, cfg.task)
    backend = make_backend(scene, tc.samples, SimConfig(num_threads=1))
    try:
        sim = make_simulator(backend, scene, ref, cfg.task, tc, cfg.sim.substeps)
        seen = []
        run = sim.run
        sim.run = lambda states, counters, frame, direction, offsets, window, bias=None: (
            seen.append(offsets.copy()) or run(states, counters, frame, direction, offsets, window, bias))
        tracker = SamplingTracker(sim, tc)
        state = new_search(ref.kinematic_states(np.array([0]), 1)[0], 0, 5, 1, 0)
        tracker.window(state)
    finally:
        backend.close()
    return seen[0]


def test_the_search_samples_along_the_hands_only_when_switched_on():
    small = TrackerConfig(samples=8, elites=2, window=2, lookahead=1, rounds=1, hand_sigma=0.0, squeeze_sigma=0.0)
    off = _first_batch(small)
    on = _first_batch(small.replace(hand_sigma=0.02, squeeze_sigma=0.02))
    arms = np.union1d(arm_hinges(0), arm_hinges(1))
    rest = np.setdiff1d(np.arange(153), arms)
    np.testing.assert_array_equal(on[..., rest], off[..., rest])  # the joint noise is drawn first, unchanged
    np.testing.assert_array_equal(on[:1], off[:1])  # the start elite's own plan stays unperturbed
    assert np.abs(on[1:][..., arms] - off[1:][..., arms]).min() > 0.0
