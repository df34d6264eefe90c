"""Start states made valid: out of the floor, onto it, object lifted out of it."""

from __future__ import annotations

import numpy as np
import pytest

from repho.assets.config import SceneConfig
from repho.assets.scene import build_scene
from repho.control.start_state import TOLERANCE, valid_start_state
from repho.data.example import generate_example
from repho.sim.state import StateLayout, reference_states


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
