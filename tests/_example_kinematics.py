"""The built-in example as kinematic states in its scene (shared by the hands' task-space and reach tests)."""

from __future__ import annotations

import functools

import numpy as np

from repho.assets.config import SceneConfig
from repho.assets.scene import build_scene
from repho.data.example import generate_example
from repho.sim.state import StateLayout, reference_states


@functools.lru_cache(maxsize=1)
def example_kinematics():
    """(scene, layout, states (T, S), contact (T, 2) bool) of the built-in example, built once."""
    seq = generate_example()
    scene = build_scene(seq, SceneConfig())
    layout = StateLayout.from_scene(scene)
    states = reference_states(seq, layout).states
    states.setflags(write=False)
    contact = np.asarray(seq.contact, dtype=bool)
    contact.setflags(write=False)
    return scene, layout, states, contact
