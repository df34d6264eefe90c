"""The scene: counts and index maps, Table S.1 values in the compiled model, integrator, export."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import mujoco
import numpy as np
import pytest
import trimesh

from repho.assets.config import CoacdConfig, SceneConfig
from repho.assets.contact_params import damping_ratio_from_restitution
from repho.assets.scene import build_scene, export_mjcf
from repho.data.default_skeleton import DEFAULT_PELVIS_HEIGHT, DEFAULT_SKELETON_OFFSETS
from repho.data.sequence import HOISequence
from repho.data.skeleton import JOINT_NAMES

SHARED = Path(__file__).resolve().parents[2] / "shared" / "data"
FAST_COACD = CoacdConfig(preprocess_resolution=20, resolution=500, mcts_iterations=20)


@pytest.fixture(autouse=True)
def _cache(tmp_path, monkeypatch):
    monkeypatch.setenv("REPHO_CACHE", str(tmp_path / "cache"))


def _seq(mesh: trimesh.Trimesh, name: str = "box", z: float = 0.3) -> HOISequence:
    t = 2
    return HOISequence(
        fps=30.0, skeleton_offsets=DEFAULT_SKELETON_OFFSETS.copy(),
        root_pos=np.tile([0.0, 0.0, DEFAULT_PELVIS_HEIGHT], (t, 1)), joint_rot=np.zeros((t, 52, 3)),
        object_name=name, object_pos=np.tile([0.8, 0.0, z], (t, 1)), object_rot=np.tile(np.eye(3), (t, 1, 1)),
        object_vertices=np.asarray(mesh.vertices), object_faces=np.asarray(mesh.faces),
    )


@pytest.fixture(scope="module")
def box_scene(tmp_path_factory):
    mp = pytest.MonkeyPatch()
    mp.setenv("REPHO_CACHE", str(tmp_path_factory.mktemp("cache")))
    try:
        yield build_scene(_seq(trimesh.creation.box((0.4, 0.3, 0.3)), z=0.165), SceneConfig())
    finally:
        mp.undo()


def test_counts_and_index_maps(box_scene):
    s, m = box_scene, box_scene.model
    assert m.nu == 153 and m.nbody == 1 + 52 + 1 and m.nq == 7 + 153 + 7 and m.nv == 6 + 153 + 6
    assert [m.body(b).name for b in s.joint_body] == list(JOINT_NAMES)
    for j in (1, 20, 51):
        for a, axis in enumerate("xyz"):
            jid = m.joint(f"{JOINT_NAMES[j]}_{axis}").id
            assert s.hinge_qpos[j - 1, a] == m.jnt_qposadr[jid] and s.hinge_dof[j - 1, a] == m.jnt_dofadr[jid]
    # actuator i drives hinge_qpos.flat[i]
    assert np.array_equal(m.jnt_qposadr[m.actuator_trnid[:, 0]], s.hinge_qpos.ravel())
    assert s.root_qpos == 0 and s.root_dof == 0
    assert m.body(s.object_body).name == "object" and s.object_qpos == 160 and s.object_dof == 159
    assert s.hand_touch_adr.shape == (2,) and s.sensor_adr["L_hand_force"] == s.hand_touch_adr[0]
    assert 60 < s.human_mass < 80
    assert s.object_mass == pytest.approx(500 * 0.4 * 0.3 * 0.3)


def test_table_s1_values_in_model(box_scene):
    m = box_scene.model
    assert m.opt.timestep == pytest.approx(1 / 60)
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST and m.opt.iterations == 4
    ground = m.geom("ground").id
    obj = [g for g in range(m.ngeom) if m.geom_bodyid[g] == box_scene.object_body]
    human = [g for g in range(m.ngeom) if 1 <= m.geom_bodyid[g] <= 52]
    assert np.all(m.geom_friction[[ground] + obj + human, 0] == pytest.approx(0.9))
    assert m.geom_margin[obj[0]] == pytest.approx(0.015)
    assert m.geom_margin[ground] == 0 and np.all(m.geom_margin[human] == 0)
    # restitution 0.1 -> 0.591, raised to min_damping_ratio 0.6
    assert damping_ratio_from_restitution(0.1) < 0.6 and m.geom_solref[obj[0], 1] == pytest.approx(0.6)
    # object-ground pair: average restitution (0.7 + 0.1) / 2 -> 0.280 -> 0.6; margin = 0 + 0.015
    assert m.npair == len(obj)
    assert m.pair_solref[0, 1] == pytest.approx(0.6)
    low = build_scene(_seq(trimesh.creation.box((0.4, 0.3, 0.3))), SceneConfig(min_damping_ratio=0.0)).model
    assert low.pair_solref[0, 1] == pytest.approx(damping_ratio_from_restitution(0.4), abs=1e-5)
    assert m.pair_margin[0] == pytest.approx(0.015) and m.pair_friction[0, 0] == pytest.approx(0.9)


def test_object_rests_at_its_rest_offset(box_scene):
    m = box_scene.model
    d = mujoco.MjData(m)
    d.qpos[box_scene.object_qpos:box_scene.object_qpos + 3] = [3.0, 3.0, 0.2]
    for _ in range(90):
        mujoco.mj_step(m, d)
    zs = []
    for _ in range(60):
        mujoco.mj_step(m, d)
        zs.append(d.qpos[box_scene.object_qpos + 2])
    assert np.mean(zs) - 0.15 == pytest.approx(0.015, abs=0.002)  # box half height 0.15 + rest offset
    assert np.ptp(zs) < 5e-4  # at rest, no hopping


def _hold(scene, integrator: str, steps: int = 120) -> tuple[bool, float]:
    m = scene.model
    m.opt.integrator = integrator
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    q0 = d.qpos[scene.hinge_qpos.ravel()].copy()
    ok = True
    for _ in range(steps):  # ctrl = 0: PD servos hold the rest pose
        mujoco.mj_step(m, d)
        ok &= bool(np.all(np.isfinite(d.qvel)) and np.abs(d.qvel).max() < 1e3)
    ok &= d.warning[mujoco.mjtWarning.mjWARN_BADQACC].number == 0
    return ok, float(np.abs(d.qpos[scene.hinge_qpos.ravel()] - q0).max())


def test_implicitfast_holds_pose_where_euler_blows_up(box_scene):
    ok, dev = _hold(box_scene, mujoco.mjtIntegrator.mjINT_IMPLICITFAST)
    assert ok and dev < 0.3
    ok_euler, _ = _hold(box_scene, mujoco.mjtIntegrator.mjINT_EULER)
    box_scene.model.opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert not ok_euler


def test_hull_object_in_place_and_export_round_trip(tmp_path):
    a = trimesh.creation.box((0.4, 0.1, 0.1))
    b = trimesh.creation.box((0.1, 0.1, 0.4))
    b.apply_translation((0.15, 0.0, 0.25))
    seq = _seq(trimesh.util.concatenate([a, b]), name="lshape")
    scene = build_scene(seq, SceneConfig(coacd=FAST_COACD))
    m = scene.model
    assert scene.object_geometry.kind == "hulls"
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    pts = []
    for g in range(m.ngeom):
        if m.geom_bodyid[g] == scene.object_body:
            mid = m.geom_dataid[g]
            v = m.mesh_vert[m.mesh_vertadr[mid]:m.mesh_vertadr[mid] + m.mesh_vertnum[mid]]
            pts.append(v @ d.geom_xmat[g].reshape(3, 3).T + d.geom_xpos[g])
    pts = np.vstack(pts)
    world = seq.object_vertices_world(np.array([0]))[0]
    assert np.allclose(pts.min(0), world.min(0), atol=0.02) and np.allclose(pts.max(0), world.max(0), atol=0.02)
    out = export_mjcf(scene, tmp_path / "export" / "scene.xml")
    files = sorted(p.name for p in (tmp_path / "export" / "scene_meshes").iterdir())
    assert len(files) == len(scene.object_geometry.hull_files)
    loaded = mujoco.MjModel.from_xml_path(str(out))
    assert (loaded.nbody, loaded.nu, loaded.ngeom, loaded.nsensordata) == (m.nbody, m.nu, m.ngeom, m.nsensordata)
    assert "/" not in open(out).read().split('file="')[1][:1]  # relative mesh paths


def test_primitive_scene_exports_without_meshes(box_scene, tmp_path):
    out = export_mjcf(box_scene, tmp_path / "s.xml")
    assert mujoco.MjModel.from_xml_path(str(out)).nu == 153
    assert not (tmp_path / "s_meshes").exists()


@pytest.mark.shared_data
@pytest.mark.skipif(not SHARED.exists(), reason="../shared/data is absent")
def test_largebox_scene_from_shared_mesh():
    mesh = trimesh.load(SHARED / "interact" / "objects" / "largebox" / "largebox.obj", process=False, force="mesh")
    coarse = CoacdConfig(threshold=0.1, preprocess_resolution=15, resolution=300, mcts_iterations=10)  # ~2 s
    cfg = dataclasses.replace(SceneConfig(), coacd=coarse)
    scene = build_scene(_seq(mesh, name="largebox", z=0.25), cfg)
    assert scene.object_geometry.kind == "hulls" and len(scene.object_geometry.hull_files) <= 64
    assert 1.0 < scene.object_mass < 60.0
    assert scene.model.nu == 153


def test_hand_force_sensor_reads_the_weight_on_the_palm():
    scene = build_scene(_seq(trimesh.creation.box((0.06, 0.06, 0.06)), z=0.03), SceneConfig())
    m = scene.model
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    palm = m.geom("L_Wrist_geom").id
    top = d.geom_xpos[palm][2] + m.geom_size[palm][2]
    a = scene.object_qpos
    d.qpos[a:a + 3] = [d.geom_xpos[palm][0], d.geom_xpos[palm][1], top + 0.03 + 0.016]
    left, right = [], []
    for _ in range(60):
        d.qpos[:7], d.qvel[:6] = m.qpos0[:7], 0.0  # pin the root: only the arm's PD holds the box
        mujoco.mj_step(m, d)
        left.append(np.linalg.norm(d.sensordata[scene.hand_touch_adr[0]:scene.hand_touch_adr[0] + 3]))
        right.append(np.linalg.norm(d.sensordata[scene.hand_touch_adr[1]:scene.hand_touch_adr[1] + 3]))
    weight = scene.object_mass * 9.81
    assert np.mean(left[-15:]) == pytest.approx(weight, rel=0.2)
    assert max(right) == 0.0


def test_hand_sensors_ignore_the_hands_own_fingers():
    """The example's pose has its pinkies touching the wrist geoms (self-contact, with the default
    finger-palm collisions): the hand sensors count contact with the object only, so they read 0 N
    while the hands hold nothing."""
    from repho.data.example import generate_example
    from repho.sim.state import StateLayout, reference_states

    seq = generate_example()
    scene = build_scene(seq, SceneConfig())
    m, d = scene.model, mujoco.MjData(scene.model)
    states = reference_states(seq, StateLayout.from_scene(scene))
    d.qpos[:] = states.qpos[0]
    d.ctrl[:] = states.hinges[0].reshape(-1)
    hands = {m.body(n).id for n in JOINT_NAMES if n.startswith(("L_", "R_")) and
             any(k in n for k in ("Wrist", "Index", "Middle", "Ring", "Pinky", "Thumb"))}
    self_touch = 0
    for _ in range(10):
        mujoco.mj_step(m, d)
        self_touch += sum(m.geom_bodyid[c.geom1] in hands and m.geom_bodyid[c.geom2] in hands
                          for c in d.contact[: d.ncon])
        for adr in scene.hand_touch_adr:
            assert np.linalg.norm(d.sensordata[adr:adr + 3]) == 0.0
    assert self_touch > 0  # the case the sensors must ignore does occur
