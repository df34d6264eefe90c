"""The grip feed-forward: kp x offset = J^T f at the palms along the grip line, only where the
object lies between the palms of two hands in contact; in the physics it presses the palms."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from repho.assets.config import SceneConfig
from repho.assets.scene import build_scene
from repho.control.grip import grip_offsets, object_between
from repho.control.load import WRISTS, hinge_kp
from repho.data.example import generate_example
from repho.sim.state import STATE_SPEC, StateLayout, reference_states


@pytest.fixture(scope="module")
def example():
    seq = generate_example()
    scene = build_scene(seq, SceneConfig())
    layout = StateLayout.from_scene(scene)
    return seq, scene, layout, reference_states(seq, layout).states


def _kinematics(model, states, t):
    d = mujoco.MjData(model)
    mujoco.mj_setState(model, d, states[t], STATE_SPEC)
    mujoco.mj_forward(model, d)
    return d


def test_object_between_sees_the_box_on_the_line_and_not_beside_it(example):
    seq, scene, _, states = example
    d = _kinematics(scene.model, states, 0)
    centre = d.xipos[scene.model.body("object").id]
    side = np.array([0.0, 1.0, 0.0])
    assert object_between(scene.model, d, centre - side, centre + side)
    assert not object_between(scene.model, d, centre - side + [0, 0, 2.0], centre + side + [0, 0, 2.0])
    assert not object_between(scene.model, d, centre - side, centre - 0.5 * side)  # stops short of it
    assert not object_between(scene.model, d, centre, centre)


def test_offsets_press_the_palms_together_along_the_grip_line(example):
    seq, scene, layout, states = example
    model = scene.model
    contact = np.asarray(seq.contact, dtype=bool)
    force = 120.0
    out, gripped = grip_offsets(model, layout, states, contact, force)
    assert gripped.any() and np.all(contact[gripped].all(axis=1))
    assert np.all(out[~gripped] == 0.0)
    t = int(np.flatnonzero(gripped)[gripped.sum() // 2])
    d = _kinematics(model, states, t)
    wrists = [model.body(name).id for name in WRISTS]
    palms = [d.xipos[w].copy() for w in wrists]
    qfrc = np.zeros(model.nv)
    for h, other in ((0, 1), (1, 0)):
        line = palms[other] - palms[h]
        mujoco.mj_applyFT(model, d, force * line / np.linalg.norm(line), np.zeros(3), palms[h], wrists[h], qfrc)
    np.testing.assert_allclose(out[t] * hinge_kp(model), qfrc[np.asarray(layout.hinge_dof).reshape(-1)], atol=1e-6)
    legs_and_fingers = np.r_[0:6, 9:15, 18:24, 27:33, 63:153]
    assert np.all(out[t, legs_and_fingers] == 0.0) and np.abs(out[t]).max() > 1e-3
    one_hand = contact.copy()
    one_hand[:, 1] = False
    assert not grip_offsets(model, layout, states, one_hand, force)[1].any()
    assert np.all(grip_offsets(model, layout, states, contact, 0.0)[0] == 0.0)


def _palm_normal_force(model, d, wrists):
    """Summed normal force of the contacts between the two hand subtrees and the object, N."""
    obj = model.body("object").id
    total = 0.0
    frc = np.zeros(6)
    for i in range(d.ncon):
        c = d.contact[i]
        bodies = {int(model.geom_bodyid[c.geom1]), int(model.geom_bodyid[c.geom2])}
        if obj not in bodies:
            continue
        other = (bodies - {obj}).pop() if len(bodies) > 1 else obj
        root = other
        while root not in wrists and root != 0:
            root = int(model.body_parentid[root])
        if root in wrists:
            mujoco.mj_contactForce(model, d, i, frc)
            total += abs(frc[0])
    return total


def test_in_the_physics_the_grip_presses_the_palms_harder_on_the_box(example):
    """The reference pose as PD targets at a held frame, the root and the object held in place (their
    free joints reset every step): with a 150 N grip the palms press the box harder by about the
    grip on each palm."""
    seq, scene, layout, states = example
    model = scene.model
    contact = np.asarray(seq.contact, dtype=bool)
    force = 150.0
    out, gripped = grip_offsets(model, layout, states, contact, force)
    t = int(np.flatnonzero(gripped)[0] + 20)
    wrists = {model.body(name).id for name in WRISTS}
    hinges = np.asarray(layout.hinge_qpos).reshape(-1)
    frozen_q = np.r_[layout.root_qpos:layout.root_qpos + 7, layout.object_qpos:layout.object_qpos + 7]
    frozen_v = np.r_[layout.root_dof:layout.root_dof + 6, layout.object_dof:layout.object_dof + 6]
    pressed = []
    for bias in (np.zeros(model.nu), out[t]):
        d = mujoco.MjData(model)
        mujoco.mj_setState(model, d, states[t], STATE_SPEC)
        targets, keep = d.qpos[hinges].copy(), d.qpos[frozen_q].copy()
        for _ in range(200):
            d.ctrl[:] = targets + bias
            mujoco.mj_step(model, d)
            d.qpos[frozen_q], d.qvel[frozen_v] = keep, 0.0
        mujoco.mj_forward(model, d)
        pressed.append(_palm_normal_force(model, d, wrists))
    assert pressed[1] > pressed[0] + force, pressed


def test_a_negative_grip_force_is_refused():
    from repho.control.config import TrackerConfig
    from repho.errors import RephoError

    with pytest.raises(RephoError, match="grip_force"):
        TrackerConfig(grip_force=-1.0)
