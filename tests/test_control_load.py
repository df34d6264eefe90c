"""The load feed-forward: kp x offset = J^T f at the wrists, only where the object is held aloft."""

from __future__ import annotations

import mujoco
import numpy as np

from repho.assets.config import SceneConfig
from repho.assets.scene import build_scene
from repho.control.load import GRAVITY, hinge_kp, load_offsets
from repho.data.example import generate_example
from repho.sim.state import STATE_SPEC, StateLayout, reference_states


def test_offsets_carry_the_weight_where_the_reference_holds_the_object_up():
    seq = generate_example()
    scene = build_scene(seq, SceneConfig())
    model, layout = scene.model, StateLayout.from_scene(scene)
    states = reference_states(seq, layout).states
    still = np.repeat(seq.object_pos[:1], seq.num_frames, axis=0)  # no acceleration: weight only
    held = seq.object_pos.copy()
    contact = np.asarray(seq.contact, dtype=bool)
    lifted = held[:, 2] > held[:, 2].min() + 0.05
    out = load_offsets(model, layout, states, contact, held, seq.fps, 0.05)
    assert np.all(out[~(contact.any(axis=1) & lifted)] == 0.0)
    t = int(np.flatnonzero(contact.all(axis=1) & lifted)[len(np.flatnonzero(contact.all(axis=1) & lifted)) // 2])
    # independent: MuJoCo's own mapping of a force at each wrist to joint torques
    d = mujoco.MjData(model)
    mujoco.mj_setState(model, d, states[t], STATE_SPEC)
    mujoco.mj_forward(model, d)
    acc = np.gradient(np.gradient(held, 1 / seq.fps, axis=0), 1 / seq.fps, axis=0)[t]
    force = float(model.body_subtreemass[model.body("object").id]) * (acc + [0, 0, GRAVITY]) / 2
    qfrc = np.zeros(model.nv)
    for name in ("L_Wrist", "R_Wrist"):
        b = model.body(name).id
        mujoco.mj_applyFT(model, d, force, np.zeros(3), d.xpos[b], b, qfrc)
    np.testing.assert_allclose(out[t] * hinge_kp(model), qfrc[np.asarray(layout.hinge_dof).reshape(-1)], atol=1e-6)
    legs_and_fingers = np.r_[0:6, 9:15, 18:24, 27:33, 63:153]  # hips, knees, ankles, toes, fingers
    assert np.all(out[t, legs_and_fingers] == 0.0) and np.abs(out[t]).max() > 1e-3
    still_out = load_offsets(model, layout, states, contact, still, seq.fps, 0.05)
    assert np.all(still_out == 0.0)  # never lifted: the ground carries it
