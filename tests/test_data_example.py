"""The built-in example: a plausible walk-lift-carry-put-down made by code."""

from dataclasses import dataclass

import mujoco
import numpy as np
import pytest

from repho.assets.config import SceneConfig
from repho.assets.scene import Scene, build_scene
from repho.cli.main import main
from repho.data.example import ExampleConfig, _wrist_on_face, generate_example
from repho.data.sequence import load
from repho.data.skeleton import JOINT_NAMES
from repho.sim.state import StateLayout, reference_states

J = {n: i for i, n in enumerate(JOINT_NAMES)}


@pytest.fixture(scope="module")
def seq():
    return generate_example()


def test_duration_and_labels(seq):
    assert 5.0 <= seq.duration <= 8.5
    assert seq.fps == 30.0
    held = seq.contact[:, 0]
    assert np.array_equal(seq.contact[:, 0], seq.contact[:, 1])
    # One contiguous holding interval, neither at the start nor at the end.
    edges = np.flatnonzero(np.diff(held.astype(int)))
    assert len(edges) == 2 and not held[0] and not held[-1]


def test_box_rests_on_ground_when_not_held(seq):
    half_height = 0.5 * (seq.object_vertices[:, 2].max() - seq.object_vertices[:, 2].min())
    free = ~seq.contact[:, 0]
    assert np.allclose(seq.object_pos[free, 2], half_height, atol=1e-9)
    assert seq.object_pos[seq.contact[:, 0], 2].max() > 0.8  # lifted to carrying height


def test_feet_never_below_ground_and_planted_most_of_the_time(seq):
    pos = seq.joint_positions()
    assert pos[:, [J["L_Toe"], J["R_Toe"], J["L_Ankle"], J["R_Ankle"]], 2].min() > -2e-3
    for ankle in (J["L_Ankle"], J["R_Ankle"]):
        speed = np.linalg.norm(np.diff(pos[:, ankle], axis=0), axis=1)
        assert np.mean(speed < 1e-3) > 0.6  # planted (no sliding) on most frames


def test_palms_on_box_faces_while_holding(seq):
    pos = seq.joint_positions()
    cfg = ExampleConfig()
    for side, wrist in ((0, J["L_Wrist"]), (1, J["R_Wrist"])):
        offset, _ = _wrist_on_face(side, cfg)
        held = seq.contact[:, side]
        err = np.linalg.norm(pos[held, wrist] - (seq.object_pos[held] + offset), axis=1)
        assert err.max() < 5e-3
        # The wrist sits outside the box side face by the palm thickness, never inside it.
        lateral = (pos[held, wrist, 1] - seq.object_pos[held, 1]) * (1 if side == 0 else -1)
        assert lateral.min() > 0.5 * cfg.box_size[1]


def test_seed_changes_the_sequence_and_zero_is_default():
    a = generate_example(ExampleConfig(seed=0))
    b = generate_example(ExampleConfig(seed=3))
    assert a.num_frames != b.num_frames or not np.allclose(a.object_pos, b.object_pos)
    assert np.array_equal(a.root_pos, generate_example().root_pos)


def test_cli_writes_native_file(tmp_path, capsys):
    out = tmp_path / "example.npz"
    assert main(["example", "--out", str(out)]) == 0
    seq = load(out)
    assert seq.object_name == "box" and seq.contact is not None


def test_no_hand_joint_inside_the_box_while_holding(seq):
    pos = seq.joint_positions()
    half_width = 0.5 * (seq.object_vertices[:, 1].max() - seq.object_vertices[:, 1].min())
    held = seq.contact[:, 0]
    local = np.einsum("tji,tkj->tki", seq.object_rot[held], pos[held] - seq.object_pos[held, None])
    left = [J["L_Wrist"]] + list(range(22, 37))
    right = [J["R_Wrist"]] + list(range(37, 52))
    assert local[:, left, 1].min() >= half_width + 0.005
    assert local[:, right, 1].max() <= -(half_width + 0.005)
    # ... and the nearest one touches (within the 1 cm contact distance of S.2 plus a finger radius).
    assert local[:, left, 1].min() <= half_width + 0.02


TRUNK = ("Pelvis", "Torso", "Spine", "Chest")
FEET = ("L_Ankle_geom", "R_Ankle_geom", "L_Toe_geom", "R_Toe_geom")


@dataclass(frozen=True)
class InScene:
    """The reference posed in its MuJoCo scene, frame by frame."""

    scene: Scene
    """The scene of the example."""
    dist: np.ndarray
    """(T, G) signed distance of each humanoid collision geom to the box, metres (< 0: inside)."""
    names: list[str]
    """(G,) body of each of those geoms."""
    com: np.ndarray
    """(T, 3) centre of mass of the humanoid."""
    feet_x: np.ndarray
    """(T, 2) rearmost and foremost x of the foot and toe geoms (flat feet: world-aligned boxes)."""
    palm_centre: np.ndarray
    """(T, 2, 3) centre of the left and right palm box geoms."""
    palm_normal: np.ndarray
    """(T, 2, 3) unit normal of each palm box's palm-side face (the wrist body's -z axis)."""
    box_com: np.ndarray
    """(T, 3) centre of mass of the box."""
    margin: float
    """Contact margin of a palm-box pair (MuJoCo takes the larger geom margin): the rest offset."""


@pytest.fixture(scope="module")
def in_scene(seq):
    scene = build_scene(seq, SceneConfig())
    model = scene.model
    data = mujoco.MjData(model)
    qpos = reference_states(seq, StateLayout.from_scene(scene)).qpos
    box = [g for g in range(model.ngeom) if model.geom_bodyid[g] == scene.object_body]
    human = [g for g in range(model.ngeom) if model.geom_bodyid[g] not in (0, scene.object_body)]
    feet = [model.geom(n).id for n in FEET]
    dist = np.empty((seq.num_frames, len(human)))
    com = np.empty((seq.num_frames, 3))
    feet_x = np.empty((seq.num_frames, 2))
    palms = [model.body(n).geomadr[0] for n in ("L_Wrist", "R_Wrist")]
    palm_centre = np.empty((seq.num_frames, 2, 3))
    palm_normal = np.empty((seq.num_frames, 2, 3))
    box_com = np.empty((seq.num_frames, 3))
    fromto = np.zeros(6)
    for k in range(seq.num_frames):
        data.qpos[:] = qpos[k]
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        for i, h in enumerate(human):
            dist[k, i] = min(mujoco.mj_geomDistance(model, data, h, b, 0.2, fromto) for b in box)
        com[k] = data.subtree_com[scene.joint_body[0]]
        x = data.geom_xpos[feet, 0]
        half = model.geom_size[feet, 0]
        feet_x[k] = (x - half).min(), (x + half).max()
        palm_centre[k] = data.geom_xpos[palms]
        palm_normal[k] = -data.geom_xmat[palms].reshape(2, 3, 3)[:, :, 2]
        box_com[k] = data.xipos[scene.object_body]
    names = [model.body(model.geom_bodyid[h]).name for h in human]
    margin = float(max(model.geom_margin[palms].max(), model.geom_margin[box].max()))
    return InScene(scene, dist, names, com, feet_x, palm_centre, palm_normal, box_com, margin)


def test_no_humanoid_geom_inside_the_box_on_any_frame(seq, in_scene):
    dist, names = in_scene.dist, in_scene.names
    deepest = -dist.min(axis=1)  # (T,) deepest penetration per frame, metres
    frame = int(deepest.argmax())
    worst = names[int(dist[frame].argmin())]
    assert deepest.max() < 5e-3, f"frame {frame}: {worst} {1000 * deepest.max():.1f} mm inside the box"
    # ... and the palms really touch while holding: within the object's 1.5 cm contact margin.
    held = seq.contact[:, 0]
    palms = [i for i, n in enumerate(names) if n in ("L_Wrist", "R_Wrist")]
    assert dist[np.ix_(held, palms)].max() < 0.015


def test_box_is_carried_close_to_the_body(seq, in_scene):
    dist, names = in_scene.dist, in_scene.names
    carried = seq.contact[:, 0] & (seq.object_pos[:, 2] > seq.object_pos[:, 2].max() - 0.01)
    trunk = [i for i, n in enumerate(names) if n in TRUNK]
    assert carried.sum() > 20
    assert dist[np.ix_(carried, trunk)].min(axis=1).max() < 0.05  # at most 5 cm in front of the belly


def test_box_weight_and_lift_are_humanly_possible(seq, in_scene):
    assert 8.0 <= in_scene.scene.object_mass <= 15.0  # kg, density 500 x volume
    z = seq.object_pos[:, 2]
    ground = z.min()
    leaves = int(np.flatnonzero(z > ground + 1e-3)[0])
    arrives = int(np.flatnonzero(z > z.max() - 1e-3)[0])
    assert (arrives - leaves) / seq.fps >= 1.0  # seconds from the ground to carrying height
    # The box moves smoothly: no jump when the hands take it or let go of it.
    accel = np.linalg.norm(np.diff(seq.object_pos, 2, axis=0), axis=1) * seq.fps**2
    assert accel.max() < 6.0  # m/s^2


def test_centre_of_mass_over_the_feet_while_both_feet_are_down(seq, in_scene):
    pos = seq.joint_positions()
    ankle_speed = np.linalg.norm(np.diff(pos[:, [J["L_Ankle"], J["R_Ankle"]]], axis=0), axis=-1)
    both_down = np.r_[True, (ankle_speed < 1e-4).all(axis=1)]
    held = seq.contact[:, 0]
    assert both_down[held].mean() > 0.5  # the squat, lift and put-down are among these frames
    m_human, m_box = in_scene.scene.human_mass, in_scene.scene.object_mass
    com_x = np.where(held, (m_human * in_scene.com[:, 0] + m_box * seq.object_pos[:, 0]) / (m_human + m_box),
                     in_scene.com[:, 0])
    behind_toes = in_scene.feet_x[both_down, 1] - com_x[both_down]
    before_heels = com_x[both_down] - in_scene.feet_x[both_down, 0]
    # Statically balanced with a margin (the lift's accelerations shift the pressure centre a little).
    assert behind_toes.min() > 0.03 and before_heels.min() > 0.03


GRIP_LINE_TOLERANCE = 0.01
"""How far (m) the palm-to-palm line may pass from the box's centre of mass (issue #14: "within
about 1 cm"); further away, gravity twists the box about that line and the soft friction lets it turn."""
PALM_TILT_TOLERANCE = np.deg2rad(2.0)
"""How far (rad) a palm's face may tilt from the box face it holds: flat on it."""
ARM_BODIES = ("Thorax", "Shoulder", "Elbow", "Wrist", "Index", "Middle", "Pinky", "Ring", "Thumb")
"""Body name parts (after ``L_`` / ``R_``) of the collar, arm and hand segments."""


def test_grip_line_through_the_box_centre_and_palms_flat_on_the_faces(seq, in_scene):
    held = seq.contact[:, 0]
    a, b = in_scene.palm_centre[held, 0], in_scene.palm_centre[held, 1]
    u = (b - a) / np.linalg.norm(b - a, axis=1, keepdims=True)
    r = in_scene.box_com[held] - a
    off_line = np.linalg.norm(r - np.sum(r * u, axis=1, keepdims=True) * u, axis=1)
    assert off_line.max() < GRIP_LINE_TOLERANCE, f"grip line {100 * off_line.max():.1f} cm from the box centre"
    # Each palm faces its side face (left hand on the +y face, right hand on the -y face).
    face_normal = seq.object_rot[held][:, :, 1]  # the box's y axis, world frame
    for side, sign in ((0, -1.0), (1, 1.0)):
        cos = np.sum(in_scene.palm_normal[held, side] * sign * face_normal, axis=1)
        assert cos.min() > np.cos(PALM_TILT_TOLERANCE)


def test_palms_within_the_rest_offset_and_no_arm_geom_inside_the_box_while_holding(seq, in_scene):
    held = seq.contact[:, 0]
    arm = [i for i, n in enumerate(in_scene.names) if n[:2] in ("L_", "R_") and n[2:].rstrip("123") in ARM_BODIES]
    palms = [i for i, n in enumerate(in_scene.names) if n in ("L_Wrist", "R_Wrist")]
    dist = in_scene.dist[held]
    frame, geom = np.unravel_index(int(dist[:, arm].argmin()), dist[:, arm].shape)
    assert dist[:, arm].min() > 0.0, f"{in_scene.names[arm[geom]]} {-1000 * dist[frame, arm[geom]]:.1f} mm inside"
    assert dist[:, palms].max() < in_scene.margin  # the palms touch: inside the contact margin
