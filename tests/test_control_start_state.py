"""Start states made valid: out of the floor, onto it, object lifted out of it and out of the body."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from repho.assets.config import SceneConfig
from repho.assets.scene import GROUND_GEOM, OBJECT_BODY, build_scene
from repho.control.start_state import (FLOOR_WEIGHT, HAND_WEIGHT, TOLERANCE, Proximity, kept,
                                       separating_translation, valid_start_state)
from repho.data.example import generate_example
from repho.sim.state import STATE_SPEC, StateLayout, reference_states


@pytest.fixture(scope="module")
def example():
    seq = generate_example().slice(0, 2)
    scene = build_scene(seq, SceneConfig())
    layout = StateLayout.from_scene(scene)
    return scene, layout, reference_states(seq, layout).states[0]


@pytest.mark.parametrize("dz", [-0.08, 0.03])
def test_humanoid_is_put_on_the_ground(example, dz):
    scene, layout, state = example
    fixed0, _ = valid_start_state(scene.model, layout, state)
    moved = state.copy()
    z = layout.qpos.start + layout.root_qpos + 2
    moved[z] += dz
    fixed, report = valid_start_state(scene.model, layout, moved)
    # back in touch with the ground (the example's frame itself floats less than TOLERANCE: left alone)
    assert fixed[z] == pytest.approx(fixed0[z], abs=TOLERANCE)
    assert report.human_shift == pytest.approx(fixed0[z] - moved[z], abs=TOLERANCE)


def test_a_floating_body_far_above_the_ground_is_left_alone(example):
    scene, layout, state = example
    moved = state.copy()
    z = layout.qpos.start + layout.root_qpos + 2
    moved[z] += 0.5
    fixed, report = valid_start_state(scene.model, layout, moved)
    assert report.human_shift == 0.0 and fixed[z] == moved[z]


def test_object_is_lifted_out_of_the_floor(example):
    scene, layout, state = example
    moved = state.copy()
    oz = layout.qpos.start + layout.object_qpos + 2
    moved[oz] = -0.05
    fixed, report = valid_start_state(scene.model, layout, moved)
    assert report.object_shift > 0.05
    again, second = valid_start_state(scene.model, layout, fixed)
    assert abs(second.object_shift) < 1e-6 and np.array_equal(again[oz], fixed[oz])


@pytest.mark.parametrize("dz", [-0.08, 0.03])
def test_a_fixed_state_comes_back_unchanged(example, dz):
    scene, layout, state = example
    raw = state.copy()
    raw[layout.qpos.start + layout.root_qpos + 2] += dz
    fixed, report = valid_start_state(scene.model, layout, raw)
    again, second = valid_start_state(scene.model, layout, fixed)
    assert abs(report.human_shift) > 0.02
    np.testing.assert_array_equal(again, fixed)
    assert second.human_shift == 0.0 and second.object_shift == 0.0


# ------------------------------------------------------------------ human-object penetration
def _kinematics(scene, state):
    data = mujoco.MjData(scene.model)
    mujoco.mj_setState(scene.model, data, state, STATE_SPEC)
    mujoco.mj_kinematics(scene.model, data)
    return data


def _nearest(scene, state, geoms_a, geoms_b):
    """(distance, unit normal a -> b) of the nearest pair of ``geoms_a`` x ``geoms_b``."""
    data, fromto, best = _kinematics(scene, state), np.zeros(6), (np.inf, None)
    for a in geoms_a:
        for b in geoms_b:
            dist = mujoco.mj_geomDistance(scene.model, data, int(a), int(b), 2.0, fromto)
            if dist < best[0]:
                best = (dist, (fromto[3:] - fromto[:3]) / dist)
    return best


def _geoms(scene):
    model = scene.model
    obj = model.body(OBJECT_BODY).id
    human = np.flatnonzero((model.geom_bodyid != obj) & (model.geom_bodyid != 0))
    return human, np.flatnonzero(model.geom_bodyid == obj), [model.geom(GROUND_GEOM).id]


def _placed(example, pos, distance):
    """The state with the object moved from ``pos`` along the normal of its nearest human geom
    until that pair is ``distance`` apart (negative: penetrating); and that normal."""
    scene, layout, state = example
    human, obj, _ = _geoms(scene)
    placed = state.copy()
    o = slice(layout.qpos.start + layout.object_qpos, layout.qpos.start + layout.object_qpos + 3)
    placed[o] = pos
    dist, normal = _nearest(scene, placed, human, obj)
    placed[o] -= normal * (dist - distance)
    return placed, normal, o


def test_an_object_pushed_into_the_torso_is_moved_out_along_its_normal(example):
    scene, layout, _ = example
    human, obj, ground = _geoms(scene)
    moved, normal, o = _placed(example, [0.4, 0.0, 1.1], -0.05)  # in front of the chest, 5 cm into it
    assert _nearest(scene, moved, human, obj)[0] == pytest.approx(-0.05, abs=1e-3)
    assert normal[0] > 0.9  # the body's front faces +x
    fixed, report = valid_start_state(scene.model, layout, moved)
    assert _nearest(scene, fixed, human, obj)[0] >= -TOLERANCE
    shift = fixed[o] - moved[o]
    assert np.dot(shift, normal) / np.linalg.norm(shift) > 0.95
    assert 0.045 < np.linalg.norm(shift) < 0.07
    rest = np.ones(len(fixed), dtype=bool)
    rest[o] = False
    np.testing.assert_array_equal(fixed[rest], moved[rest])  # orientation, velocities and the human kept
    assert report.human_object_penetration <= TOLERANCE and report.separation_steps >= 1


@pytest.mark.parametrize("distance", [0.0005, 0.005, 0.01])
@pytest.mark.parametrize("side", [-1.0, 1.0])
def test_a_hand_touching_the_object_inside_the_margin_is_left_alone(example, distance, side):
    scene, layout, _ = example
    human, obj, _ = _geoms(scene)
    assert distance < scene.model.geom_margin[obj].min()  # inside the object's contact margin
    touching, _, _ = _placed(example, [0.0, side * 0.42, 0.8], distance)  # beside a hanging hand
    assert _nearest(scene, touching, human, obj)[0] == pytest.approx(distance, abs=1e-6)
    fixed, report = valid_start_state(scene.model, layout, touching)
    np.testing.assert_array_equal(fixed, touching)
    assert report.object_translation == (0.0, 0.0, 0.0) and report.separation_steps == 0
    assert report.human_object_penetration_before == 0.0 and report.human_object_penetration == 0.0


@pytest.mark.parametrize("pos, depth", [([0.4, 0.0, 1.1], -0.05), ([0.4, 0.0, 0.16], -0.05),
                                        ([0.0, -0.42, 0.8], -0.03)])
def test_a_separated_state_comes_back_unchanged(example, pos, depth):
    scene, layout, _ = example
    moved, _, _ = _placed(example, pos, depth)
    fixed, report = valid_start_state(scene.model, layout, moved)
    again, second = valid_start_state(scene.model, layout, fixed)
    assert report.object_translation_norm > 0.02
    np.testing.assert_array_equal(again, fixed)
    assert second.object_translation == (0.0, 0.0, 0.0) and second.separation_steps == 0
    assert second.human_object_penetration == report.human_object_penetration


def test_an_object_wedged_between_the_knees_is_left_balanced_and_reported(example):
    scene, layout, _ = example
    human, obj, _ = _geoms(scene)
    moved, _, o = _placed(example, [0.3, 0.0, 0.25], -0.15)  # both shins 12 cm inside the box's sides
    fixed, report = valid_start_state(scene.model, layout, moved)
    assert report.human_object_penetration > 0.1  # no single translation along the normals frees it
    assert report.human_object_penetration == pytest.approx(-_nearest(scene, fixed, human, obj)[0], abs=1e-9)
    assert report.object_translation_norm < 0.01
    again, second = valid_start_state(scene.model, layout, fixed)
    np.testing.assert_array_equal(again, fixed)
    assert second.separation_steps == 0


def test_an_object_pushed_into_the_legs_and_the_floor_ends_above_the_floor(example):
    scene, layout, _ = example
    human, obj, ground = _geoms(scene)
    moved, _, o = _placed(example, [0.4, 0.0, 0.16], -0.05)  # in front of the shins
    moved[o.stop - 1] = 0.16  # and 3 cm into the floor (half height 0.19)
    assert _nearest(scene, moved, obj, ground)[0] < -0.02 and _nearest(scene, moved, human, obj)[0] < -0.02
    fixed, report = valid_start_state(scene.model, layout, moved)
    assert _nearest(scene, fixed, obj, ground)[0] >= -TOLERANCE
    assert _nearest(scene, fixed, human, obj)[0] >= -TOLERANCE
    assert report.object_shift > 0.02


def test_the_report_says_what_changed(example):
    scene, layout, _ = example
    human, obj, _ = _geoms(scene)
    moved, _, o = _placed(example, [0.4, 0.0, 0.16], -0.05)
    moved[o.stop - 1] = 0.16
    fixed, report = valid_start_state(scene.model, layout, moved)
    np.testing.assert_allclose(report.object_translation, fixed[o] - moved[o], atol=1e-12)
    assert report.object_translation_norm == pytest.approx(np.linalg.norm(fixed[o] - moved[o]), abs=1e-12)
    assert report.human_object_penetration_before == pytest.approx(-_nearest(scene, moved, human, obj)[0], abs=1e-9)
    assert report.human_object_penetration == pytest.approx(max(0.0, -_nearest(scene, fixed, human, obj)[0]),
                                                            abs=1e-9)
    out = report.to_json()
    assert out["object_translation_m"] == [round(v, 5) for v in report.object_translation]
    assert out["object_translation_norm_m"] == round(report.object_translation_norm, 5)
    assert out["human_object_penetration_before_m"] == round(report.human_object_penetration_before, 5)
    assert out["human_object_penetration_m"] == round(report.human_object_penetration, 5)
    assert out["body_object_penetration_m"] == round(report.body_object_penetration, 5)
    assert set(out) == {"human_shift_m", "object_shift_m", "object_translation_m", "object_translation_norm_m",
                        "human_object_penetration_before_m", "human_object_penetration_m",
                        "body_object_penetration_before_m", "body_object_penetration_m", "separation_steps"}


# ------------------------------------------------------------------ the least-squares step
def _ones(n):
    return np.ones(n)


def test_one_constraint_is_met_exactly():
    n = np.array([[0.6, 0.0, 0.8]])
    t = separating_translation(np.array([-0.05]), n, _ones(1), 1.0, 1.0)
    np.testing.assert_allclose(t, 0.05 * n[0], atol=1e-9)


def test_repeated_constraints_do_not_add_up():
    n = np.tile([[1.0, 0.0, 0.0]], (4, 1))
    t = separating_translation(np.full(4, -0.05), n, _ones(4), 1.0, 1.0)
    np.testing.assert_allclose(t, [0.05, 0.0, 0.0], atol=1e-9)


def test_a_constraint_that_is_apart_stops_the_move_where_it_touches():
    # pushed +x out of one geom, towards another 2 cm away on the far side: wedged, balanced
    n = np.array([[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]])
    t = separating_translation(np.array([-0.05, 0.02]), n, _ones(2), 1.0, 1.0)
    np.testing.assert_allclose(t, [0.035, 0.0, 0.0], atol=1e-9)  # both 1.5 cm in: the forces balance
    free = separating_translation(np.array([-0.05, 0.08]), n, _ones(2), 1.0, 1.0)
    np.testing.assert_allclose(free, [0.05, 0.0, 0.0], atol=1e-9)  # room enough: out and not touching


def test_a_hand_gives_way_to_the_body():
    # a body geom pushes +x by 5 cm, a hand on the far side is 1 cm away: the body wins
    n = np.array([[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]])
    t = separating_translation(np.array([-0.05, 0.01]), n, np.array([1.0, HAND_WEIGHT]), 1.0, 1.0)
    # minimum of (0.05 - x)^2 + w (x - 0.01)^2
    assert t[0] == pytest.approx((0.05 + HAND_WEIGHT * 0.01) / (1 + HAND_WEIGHT), abs=1e-9)


def test_nearly_opposing_normals_do_not_send_the_object_away():
    # a box between two hands whose normals tilt 1 degree: the least squares alone moves it ~3 m
    tilt = np.radians(1.0)
    n = np.array([[np.cos(tilt), np.sin(tilt), 0.0], [-np.cos(tilt), np.sin(tilt), 0.0]])
    depth = np.array([-0.05, -0.05])
    assert np.linalg.norm(separating_translation(depth, n, _ones(2), 1.0, 10.0)) > 1.0
    t = separating_translation(depth, n, _ones(2), 1.0, 0.05)
    assert np.linalg.norm(t) == pytest.approx(0.05, rel=1e-3)


def test_the_floor_wins_over_the_body():
    t = separating_translation(np.array([-0.05]), np.array([[0.0, 0.0, -1.0]]), _ones(1), 0.0, 1.0)
    assert abs(t[2]) < 0.05 * 2 / FLOOR_WEIGHT
    assert np.allclose(separating_translation(np.zeros((0,)), np.zeros((0, 3)), _ones(0), 0.3, 1.0), 0.0)


def _proximity(distance, hand):
    n = len(distance)
    return Proximity(np.arange(n), np.array(hand), np.array(distance, dtype=float), np.tile([1.0, 0.0, 0.0], (n, 1)))


def test_a_step_is_kept_when_it_pushes_the_body_geom_out():
    before = _proximity([-0.03, -0.06], [False, True])  # elbow 3 cm in, a finger 6 cm
    assert before.target() == 0  # the body first
    assert kept(before, _proximity([0.0, -0.06], [False, True]), 0.03)
    assert not kept(before, _proximity([-0.025, -0.01], [False, True]), 0.03)  # the finger, not the elbow
    assert not kept(before, _proximity([0.0, -0.12], [False, True]), 0.03)  # not at any price to the hand


def test_a_step_that_slides_the_object_along_the_hand_is_not_kept():
    before = _proximity([-0.03, -0.02], [True, True])
    assert before.target() == 0
    assert not kept(before, _proximity([-0.026, -0.017], [True, True]), 0.03)  # 13 % of the step
    assert kept(before, _proximity([-0.01, -0.015], [True, True]), 0.03)
