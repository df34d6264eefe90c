"""The simulated humanoid as MJCF elements: 52 bodies, a free root, 51 x 3 hinges, 153 PD actuators.

Layout (``docs/architecture.md``): bodies are named by :data:`repho.data.skeleton.JOINT_NAMES` and
nested as the SMPL-H tree (children in index order); body j sits at ``skeleton_offsets[j]`` from its
parent with its frame aligned to the world in the rest pose; it has hinges ``<name>_x``, ``_y``,
``_z`` about its local x, y, z axes (local rotation ``Rx Ry Rz``). Actuators are ``<position>``
servos ordered SMPL-H joint 1..51 x (x, y, z), ``ctrlrange`` = the hinge range. Geoms come from
:mod:`repho.assets.humanoid_geoms`, their masses from density x volume
(:class:`repho.assets.config.SegmentDensities`).

Sensors: a ``contact`` sensor per hand (subtree of the wrist = palm + 15 finger bodies, against the
object body only, so a finger resting on its own palm is no contact; ``reduce="netforce"``: 3
values, the net contact force on the hand, whose norm is the hand force the paper reads from
IsaacGym's hand force sensor); optionally frame sensors of every body and a
max-contact-force sensor over the whole humanoid (see :class:`repho.assets.config.SceneConfig`).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import mujoco
import numpy as np

from repho.assets.config import PDGains, SceneConfig
from repho.assets.contact_params import default_timeconst, geom_margin
from repho.assets.humanoid_geoms import GeomSpec, body_geoms
from repho.data.default_skeleton import standing_pelvis_height
from repho.data.rest_pose import upright_problem
from repho.data.skeleton import JOINT_NAMES, NUM_JOINTS, PARENTS
from repho.errors import input_error

AXES = ("x", "y", "z")
"""Hinge suffixes, in rotation order (local rotation = Rx @ Ry @ Rz)."""
ROOT_JOINT = "Pelvis_root"
"""Name of the humanoid's free joint."""
HAND_SENSORS = ("L_hand_force", "R_hand_force")
"""Names of the left and right hand contact-force sensors (3 values each, world frame)."""
MAX_CONTACT_SENSOR = "human_max_contact"
"""Name of the max-contact-force sensor over the humanoid (3 values: normal, 2 tangential)."""
FRAME_SENSOR_KINDS = (("pos", "framepos"), ("quat", "framequat"), ("linvel", "framelinvel"),
                      ("angvel", "frameangvel"))
"""(suffix, MuJoCo sensor) of the per-body frame sensors, named ``<body>_<suffix>``."""
HUMAN_GEOM_GROUP = 1
"""MuJoCo visual group of the human geoms."""

_GROUP_OF_KIND = {
    "Hip": "legs", "Knee": "legs", "Ankle": "legs", "Toe": "toes",
    "Torso": "spine", "Spine": "spine", "Chest": "spine", "Neck": "neck", "Head": "neck",
    "Thorax": "arms", "Shoulder": "arms", "Elbow": "arms", "Wrist": "wrists",
}


@dataclass(frozen=True)
class HumanoidMJCF:
    """The humanoid's MJCF pieces, to be placed in a ``<mujoco>`` document by the scene."""

    body: ET.Element
    """The ``<body name="Pelvis">`` element with the free joint and the whole tree."""
    actuators: tuple[ET.Element, ...]
    """153 ``<position>`` elements in SMPL-H joint 1..51 x (x, y, z) order."""
    sensors: tuple[ET.Element, ...]
    """Sensor elements (hand forces first, then the optional ones)."""
    excludes: tuple[tuple[str, str], ...]
    """Body pairs whose geoms overlap in the rest pose (written as ``<contact><exclude>``)."""
    mass: float
    """Total mass, kg (density x geom volume, from MuJoCo's compiler)."""


def joint_group(joint: int) -> str:
    """Gain group of SMPL-H joint ``joint`` (a field name of :class:`repho.assets.config.JointGains`)."""
    if joint >= 22:
        return "fingers"
    return _GROUP_OF_KIND[JOINT_NAMES[joint].split("_", 1)[-1]]


def joint_gains(joint: int, cfg: SceneConfig) -> PDGains:
    """PD gains of SMPL-H joint ``joint``."""
    return getattr(cfg.gains, joint_group(joint))


def hinge_range(joint: int, cfg: SceneConfig) -> float:
    """Symmetric hinge limit of SMPL-H joint ``joint``, radians."""
    deg = cfg.finger_range_deg if joint >= 22 else cfg.body_range_deg
    return math.radians(deg)


def _fmt(values) -> str:
    return " ".join(f"{float(v):.10g}" for v in np.ravel(values))


def human_contact_attrs(cfg: SceneConfig) -> dict[str, str]:
    """Contact attributes shared by every human geom (Table S.1 offsets, friction; see scene.py)."""
    contype, conaffinity = ("1", "1") if cfg.self_collision else ("2", "1")
    return {
        "contype": contype, "conaffinity": conaffinity, "condim": "3", "priority": "1",
        "margin": f"{geom_margin(cfg.rest_offset):.6g}", "friction": f"{cfg.friction:.6g} 0.005 0.0001",
        "solref": f"{default_timeconst(1.0, cfg.timestep):.6g} 1",
    }


def _geom_element(spec: GeomSpec, name: str, cfg: SceneConfig, contact: dict[str, str]) -> ET.Element:
    attrs = {"name": name, "type": spec.type, "size": _fmt(spec.size),
             "density": f"{getattr(cfg.densities, spec.group):.6g}", "group": str(HUMAN_GEOM_GROUP)}
    if spec.fromto is not None:
        attrs["fromto"] = _fmt(spec.fromto)
    else:
        attrs["pos"] = _fmt(spec.pos)
    attrs.update(contact)
    return ET.Element("geom", attrs)


def _build_tree(offsets: np.ndarray, cfg: SceneConfig, pelvis_height: float) -> ET.Element:
    contact = human_contact_attrs(cfg)
    children: dict[int, list[int]] = {j: [] for j in range(NUM_JOINTS)}
    for j, p in enumerate(PARENTS):
        if p >= 0:
            children[p].append(j)

    def make(j: int) -> ET.Element:
        name = JOINT_NAMES[j]
        pos = (0.0, 0.0, pelvis_height) if j == 0 else offsets[j]
        body = ET.Element("body", {"name": name, "pos": _fmt(pos)})
        if j == 0:
            body.append(ET.Element("freejoint", {"name": ROOT_JOINT}))
        else:
            lim = hinge_range(j, cfg)
            for axis, vec in zip(AXES, ("1 0 0", "0 1 0", "0 0 1")):
                body.append(ET.Element("joint", {
                    "name": f"{name}_{axis}", "type": "hinge", "axis": vec, "range": f"{-lim:.10g} {lim:.10g}",
                    "limited": "true", "armature": f"{cfg.armature:.6g}", "damping": "0",
                }))
        for k, spec in enumerate(body_geoms(offsets, j)):
            body.append(_geom_element(spec, f"{name}_geom{k}" if k else f"{name}_geom", cfg, contact))
        for c in children[j]:
            body.append(make(c))
        return body

    return make(0)


def _actuators(cfg: SceneConfig) -> list[ET.Element]:
    out = []
    for j in range(1, NUM_JOINTS):
        g = joint_gains(j, cfg)
        lim = hinge_range(j, cfg)
        for axis in AXES:
            hinge = f"{JOINT_NAMES[j]}_{axis}"
            out.append(ET.Element("position", {
                "name": hinge, "joint": hinge, "kp": f"{g.kp:.6g}", "kv": f"{g.kv:.6g}",
                "ctrlrange": f"{-lim:.10g} {lim:.10g}", "ctrllimited": "true",
            }))
    return out


def _sensors(cfg: SceneConfig, hand_contact_body: str | None) -> list[ET.Element]:
    touch = {} if hand_contact_body is None else {"body2": hand_contact_body}
    out = [
        ET.Element("contact", {"name": sensor, "subtree1": wrist, **touch, "data": "force", "reduce": "netforce",
                               "num": "1"})
        for sensor, wrist in zip(HAND_SENSORS, ("L_Wrist", "R_Wrist"))
    ]
    if cfg.max_contact_sensor:
        out.append(ET.Element("contact", {"name": MAX_CONTACT_SENSOR, "subtree1": "Pelvis", "data": "force",
                                          "reduce": "maxforce", "num": "1"}))
    if cfg.body_frame_sensors:
        for name in JOINT_NAMES:
            for suffix, kind in FRAME_SENSOR_KINDS:
                out.append(ET.Element(kind, {"name": f"{name}_{suffix}", "objtype": "xbody", "objname": name}))
    return out


def _standalone(body: ET.Element, excludes=()) -> str:
    root = ET.Element("mujoco", {"model": "humanoid"})
    ET.SubElement(root, "compiler", {"angle": "radian", "autolimits": "true"})
    world = ET.SubElement(root, "worldbody")
    world.append(body)
    if excludes:
        contact = ET.SubElement(root, "contact")
        for a, b in excludes:
            ET.SubElement(contact, "exclude", {"body1": a, "body2": b})
    return ET.tostring(root, encoding="unicode")


def compile_mjcf(xml: str, where: str, key: str) -> mujoco.MjModel:
    """Compile MJCF text; a MuJoCo error becomes one-line ``RephoError`` ``<where>: <key>: ...``."""
    try:
        return mujoco.MjModel.from_xml_string(xml)
    except ValueError as exc:
        problem = " ".join(str(exc).split())
        raise input_error(where, key, f"MuJoCo could not compile the model ({problem})") from None


def _rest_overlaps(xml: str, where: str) -> list[tuple[str, str]]:
    """Body pairs with penetrating geoms in the rest pose (parent-child pairs are filtered already)."""
    model = compile_mjcf(xml, where, "skeleton_offsets")
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    pairs = set()
    for c in data.contact[: data.ncon]:
        if c.dist < 0:
            b1, b2 = sorted((model.geom_bodyid[c.geom1], model.geom_bodyid[c.geom2]))
            pairs.add((model.body(b1).name, model.body(b2).name))
    return sorted(pairs, key=lambda p: (JOINT_NAMES.index(p[0]), JOINT_NAMES.index(p[1])))


def finger_palm_pairs() -> list[tuple[str, str]]:
    """(wrist, finger segment) body pairs of both hands: each finger's segments with their own palm
    (:attr:`repho.assets.config.SceneConfig.finger_palm_collision`)."""
    pairs = []
    for wrist in ("L_Wrist", "R_Wrist"):
        w = JOINT_NAMES.index(wrist)
        for j in range(NUM_JOINTS):
            k = PARENTS[j]
            while k >= 0 and k != w:
                k = PARENTS[k]
            if k == w:
                pairs.append((wrist, JOINT_NAMES[j]))
    return pairs


def build_humanoid_mjcf(skeleton_offsets: np.ndarray, cfg: SceneConfig, where: str = "<skeleton>",
                        hand_contact_body: str | None = None) -> HumanoidMJCF:
    """MJCF elements of the humanoid for a skeleton ``(52, 3)`` (offsets from the parent, metres).

    The pelvis is placed at the standing height of the rest pose (soles on z = 0). A skeleton that
    is not a finite, upright rest pose, or whose humanoid MuJoCo refuses, raises ``RephoError``
    naming ``where`` (the input file). With ``hand_contact_body`` the hand sensors count only
    contacts with that body (the object of the scene); without, every contact of the hand, its own
    fingers touching the palm included.
    """
    offsets = np.asarray(skeleton_offsets, dtype=np.float64)
    if offsets.shape != (NUM_JOINTS, 3) or not np.all(np.isfinite(offsets)):
        raise input_error(where, "skeleton_offsets", f"must be a finite (52, 3) array, got shape {offsets.shape}")
    upright = upright_problem(offsets)
    if upright is not None:
        raise input_error(where, "skeleton_offsets", upright)
    body = _build_tree(offsets, cfg, standing_pelvis_height(offsets))
    excludes = ()
    if cfg.self_collision:
        excludes = tuple(_rest_overlaps(_standalone(body), where))
        if not cfg.finger_palm_collision:
            excludes += tuple(p for p in finger_palm_pairs() if p not in excludes)
    model = compile_mjcf(_standalone(body, excludes), where, "skeleton_offsets")
    mass = float(model.body_subtreemass[model.body("Pelvis").id])
    return HumanoidMJCF(body=body, actuators=tuple(_actuators(cfg)), sensors=tuple(_sensors(cfg, hand_contact_body)),
                        excludes=excludes, mass=mass)
