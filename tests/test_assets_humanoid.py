"""The humanoid MJCF: bodies, hinges, actuators, gains, mass, standing height, sensors."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import mujoco
import numpy as np
import pytest

from repho.assets.config import SceneConfig
from repho.assets.humanoid import HAND_SENSORS, build_humanoid_mjcf, compile_mjcf, joint_group
from repho.data.default_skeleton import DEFAULT_SKELETON_OFFSETS
from repho.data.skeleton import JOINT_NAMES
from repho.errors import RephoError


def _model(cfg: SceneConfig) -> tuple[mujoco.MjModel, object]:
    h = build_humanoid_mjcf(DEFAULT_SKELETON_OFFSETS, cfg)
    root = ET.Element("mujoco")
    ET.SubElement(root, "compiler", {"angle": "radian", "autolimits": "true"})
    ET.SubElement(root, "worldbody").append(h.body)
    ET.SubElement(root, "actuator").extend(h.actuators)
    ET.SubElement(root, "sensor").extend(h.sensors)
    return mujoco.MjModel.from_xml_string(ET.tostring(root, encoding="unicode")), h


def test_layout_and_actuator_order():
    m, h = _model(SceneConfig())
    assert m.nbody == 53 and m.nu == 153 and m.njnt == 1 + 153
    assert [m.body(i).name for i in range(1, 53)] == [JOINT_NAMES[j] for j in _depth_first()]
    for i in range(153):
        j, a = 1 + i // 3, "xyz"[i % 3]
        assert m.actuator(i).name == f"{JOINT_NAMES[j]}_{a}"
        jid = m.actuator_trnid[i, 0]
        assert m.joint(jid).name == f"{JOINT_NAMES[j]}_{a}"
        assert np.allclose(m.jnt_axis[jid], np.eye(3)["xyz".index(a)])
    assert 60.0 < h.mass < 80.0


def _depth_first():
    from repho.data.skeleton import depth_first_order

    return depth_first_order()


def test_gains_ranges_armature():
    cfg = SceneConfig()
    m, _ = _model(cfg)
    expect = {"L_Hip": (800, 80), "Spine": (1000, 100), "L_Shoulder": (500, 50), "R_Wrist": (300, 30),
              "L_Index2": (100, 10), "R_Toe": (500, 50), "Head": (500, 50)}
    for name, (kp, kv) in expect.items():
        a = m.actuator(f"{name}_y").id
        assert m.actuator_gainprm[a, 0] == kp and m.actuator_biasprm[a, 1] == -kp and m.actuator_biasprm[a, 2] == -kv
    assert joint_group(JOINT_NAMES.index("L_Knee")) == "legs" and joint_group(30) == "fingers"
    hip, finger = m.joint("L_Hip_x").id, m.joint("L_Index1_x").id
    assert m.jnt_range[hip, 1] == pytest.approx(math.radians(cfg.body_range_deg)) and m.jnt_range[finger, 1] == pytest.approx(math.pi / 2)
    assert m.jnt_range[hip, 1] > 2 * math.pi  # continuous hinge angles can leave +-pi (config docstring)
    assert np.allclose(m.actuator_ctrlrange[m.actuator("L_Index1_x").id], [-math.pi / 2, math.pi / 2])
    assert np.all(m.dof_armature[6:] == cfg.armature)


def test_stands_on_ground_and_has_hand_sensors():
    m, _ = _model(SceneConfig())
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    lows = []
    for g in range(m.ngeom):
        if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX:
            half = m.geom_size[g]
            corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * half
            lows.append((d.geom_xpos[g] + corners @ d.geom_xmat[g].reshape(3, 3).T)[:, 2].min())
    assert min(lows) == pytest.approx(0.0, abs=1e-6)
    names = [m.sensor(i).name for i in range(m.nsensor)]
    assert names[:2] == list(HAND_SENSORS)
    assert m.sensor_dim[0] == 3


def test_optional_sensors_and_bad_offsets():
    m, _ = _model(SceneConfig(body_frame_sensors=False, max_contact_sensor=False))
    assert m.nsensor == 2
    with pytest.raises(RephoError):
        build_humanoid_mjcf(np.zeros((51, 3)), SceneConfig())


def test_scaled_skeleton_scales_mass():
    _, h = _model(SceneConfig())
    small = build_humanoid_mjcf(0.9 * DEFAULT_SKELETON_OFFSETS, SceneConfig())
    assert small.mass == pytest.approx(0.9**3 * h.mass, rel=1e-3)  # every geom size scales with the bones


def test_rest_pose_overlaps_are_excluded():
    offsets = DEFAULT_SKELETON_OFFSETS.copy()
    hips = [JOINT_NAMES.index("L_Hip"), JOINT_NAMES.index("R_Hip")]
    offsets[hips, 1] *= 0.5  # thighs 7.5 cm apart with ~6 cm radii: they overlap at rest
    h = build_humanoid_mjcf(offsets, SceneConfig())
    assert ("L_Hip", "R_Hip") in h.excludes
    assert build_humanoid_mjcf(offsets, SceneConfig(self_collision=False)).excludes == ()


def test_lying_skeleton_and_compile_errors_are_one_line_errors():
    lying = DEFAULT_SKELETON_OFFSETS.copy()
    for name in ("R_Knee", "R_Ankle"):  # the right leg along -y: its foot geoms would be sized sideways
        j = JOINT_NAMES.index(name)
        lying[j] = [0.0, -abs(lying[j, 2]), 0.0]
    with pytest.raises(RephoError, match=r"^clip\.pt: skeleton_offsets: rest pose is not upright: R_Ankle"):
        build_humanoid_mjcf(lying, SceneConfig(), where="clip.pt")
    with pytest.raises(RephoError) as info:
        compile_mjcf('<mujoco><worldbody><geom name="g" type="box" size="0 1 1"/></worldbody></mujoco>', "clip.pt", "scene")
    assert str(info.value).startswith("clip.pt: scene: MuJoCo could not compile the model (") and "\n" not in str(info.value)


def _hand_self_penetration(cfg: SceneConfig) -> float:
    """Deepest penetration (m) between two bodies of one hand over the example's reference poses."""
    from repho.assets.scene import build_scene
    from repho.data.example import generate_example
    from repho.sim.state import StateLayout, reference_states

    seq = generate_example()
    scene = build_scene(seq, cfg)
    model, data = scene.model, mujoco.MjData(scene.model)
    qpos = reference_states(seq, StateLayout.from_scene(scene)).qpos
    hand = {model.body(n).id for n in JOINT_NAMES if n.startswith(("L_", "R_")) and
            any(k in n for k in ("Wrist", "Index", "Middle", "Ring", "Pinky", "Thumb"))}
    deepest = 0.0
    for t in range(0, qpos.shape[0], 10):
        data.qpos[:] = qpos[t]
        mujoco.mj_forward(model, data)
        for c in data.contact[: data.ncon]:
            if {int(model.geom_bodyid[c.geom1]), int(model.geom_bodyid[c.geom2])} <= hand:
                deepest = max(deepest, -float(c.dist))
    return deepest


def test_finger_palm_collisions_can_be_turned_off():
    off = SceneConfig(finger_palm_collision=False)
    h = build_humanoid_mjcf(DEFAULT_SKELETON_OFFSETS, off)
    assert ("L_Wrist", "L_Pinky2") in h.excludes and ("R_Wrist", "R_Thumb3") in h.excludes
    assert ("L_Wrist", "R_Pinky2") not in h.excludes
    assert ("L_Wrist", "L_Pinky2") not in build_humanoid_mjcf(DEFAULT_SKELETON_OFFSETS, SceneConfig()).excludes
    assert _hand_self_penetration(off) == 0.0
    # the example's flat hands put the little finger's middle segment ~6 mm into the palm box
    assert _hand_self_penetration(SceneConfig()) > 0.003
