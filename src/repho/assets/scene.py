"""The simulated scene of one sequence: humanoid + object + ground, with Table S.1 mapped to MuJoCo.

Table S.1 (IsaacGym / PhysX values) row by row, and what each becomes here:

| Table S.1 row | value | MuJoCo |
|---|---|---|
| Sim dt | 1/60 s | ``<option timestep>`` = ``cfg.timestep`` (see the next two rows) |
| Control dt | 1/30 s | ``SimConfig.substeps`` physics steps of ``cfg.timestep`` per control step |
| Number of substeps | 2 | IsaacGym splits each 1/60 s sim step into 2 substeps, so PhysX steps at 1/120 s, 4 times per control step. The ``paper`` preset does exactly that (``SceneConfig.paper``: timestep 1/120, ``SimConfig.paper``: 4 substeps); the ``cpu`` preset steps MuJoCo at 1/60 s, 2 times (half the cost, stable with implicitfast; PD replays of OMOMO clips stay upright about half as long, ``SceneConfig.cpu``). The contact time constants follow the timestep |
| Number of envs | 1024 | not a scene value: ``SimConfig`` / presets |
| Number of pos iterations | 4 | ``<option iterations>`` = 4 (Newton solver iterations) |
| Number of vel iterations | 0 | nothing to map: MuJoCo's solver has no separate velocity pass |
| Contact offset | 0.02 | not representable: PhysX generates contacts up to 0.02 m before they touch; MuJoCo 4 creates a contact only when it is active (distance < pair margin), ``gap`` has no effect (tested) |
| Rest offset | 0.0 | human and ground geom ``margin`` = 0 (a pair rests at the sum of its margins, as PhysX rests at the sum of rest offsets) |
| Object contact rest offset | 0.015 | object geom ``margin`` = 0.015: contacts with the object settle 1.5 cm apart, as in the paper's setup |
| Max depenetration velocity | 100 m/s | no MuJoCo setting: penetration is removed by the soft-contact spring over ~timeconst (>= 2 dt), i.e. at ~d / 0.033 s, far below 100 m/s, so the cap never binds |
| Ground restitution | 0.7 | object-ground contacts: explicit ``<pair>`` per object geom with PhysX's default "average" combine, e = (0.7 + 0.1) / 2 = 0.4 -> solref dampratio 0.280 (``damping_ratio_from_restitution``), raised to ``min_damping_ratio`` 0.6 (below it a resting object hops; measured rebound e = 0.22), timeconst from the object's stiffness (``min_timeconst`` bound). Human-ground contacts use the human's critically damped default instead (PhysX's average would give e = 0.35; at MuJoCo's stability-bounded spring frequency of 1 / (2 dt) that lets a falling humanoid sink ~10 cm into the ground, seen) |
| Object & ground friction | 0.9 | ``friction`` 0.9 on every geom (human included) |
| Object contact restitution | 0.1 | object geom solref dampratio = 0.5912, raised to ``min_damping_ratio`` 0.6 (human-object contacts) |
| Object contact damping | 1000 | not mapped separately: solref has one damping ratio and it is set by the restitution row (with the objects' 2-20 kg the PhysX damping gives zeta = d / (2 sqrt(k m)) = 0.65-2.0, an equally non-bouncing contact) |
| Object contact stiffness | 30000 N/m | object solref timeconst = 1 / (zeta sqrt(k / m_object)), raised to the stable bound 2 dt / min(zeta, 1) (``solref_timeconst``) |
| Object density | 500 | object geom ``density`` |
| Object max convex hulls | 64 | CoACD ``max_convex_hull`` (:mod:`repho.assets.objects`) |

Which geom's parameters govern a contact: MuJoCo ``priority`` object 2 > human 1 > ground 0, so
human-object contacts use the object's friction/solref/solimp (Table S.1's object rows) and
human-ground and human-human contacts the human's (friction 0.9, critically damped); object-ground
contacts come from the explicit pairs above.
Integrator: ``implicitfast`` (explicit Euler integrates the actuators' kv damping explicitly, which
blows up the light finger and wrist bodies within 2-3 steps at 1/60 s; tested).
"""

from __future__ import annotations

import shutil
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from repho.assets.config import SceneConfig
from repho.assets.contact_params import (
    damping_ratio_from_restitution,
    default_timeconst,
    geom_margin,
    solref_timeconst,
)
from repho.assets.humanoid import (
    AXES,
    FRAME_SENSOR_KINDS,
    HAND_SENSORS,
    ROOT_JOINT,
    build_humanoid_mjcf,
    compile_mjcf,
)
from repho.assets.objects import ObjectGeometry, object_geometry
from repho.data.default_skeleton import standing_pelvis_height
from repho.data.rotations import matrix_to_quat
from repho.data.sequence import HOISequence
from repho.data.skeleton import JOINT_NAMES, NUM_JOINTS
from repho.utils.atomic import write_text_atomic

OBJECT_BODY = "object"
"""Name of the object body."""
OBJECT_JOINT = "object_root"
"""Name of the object's free joint."""
GROUND_GEOM = "ground"
"""Name of the ground plane geom."""
OBJECT_GEOM_GROUP = 2
"""MuJoCo visual group of the object geoms."""


@dataclass(frozen=True, eq=False)
class Scene:
    """A compiled scene and the index maps between SMPL-H order and MuJoCo (``docs/architecture.md``)."""

    xml: str
    """MJCF text (loadable with ``mujoco.MjModel.from_xml_string``; mesh files by absolute path)."""
    model: mujoco.MjModel
    """The compiled model."""
    joint_body: np.ndarray
    """(52,) MuJoCo body id of each SMPL-H joint."""
    hinge_qpos: np.ndarray
    """(51, 3) qpos address of the x, y, z hinge of SMPL-H joints 1..51."""
    hinge_dof: np.ndarray
    """(51, 3) dof (qvel) address of the same hinges."""
    root_qpos: int
    """qpos[a:a+7] = humanoid root position, quaternion wxyz."""
    root_dof: int
    """qvel[b:b+6] = humanoid root linear, angular velocity."""
    object_body: int
    """MuJoCo body id of the object."""
    object_qpos: int
    """qpos[a:a+7] = object position, quaternion wxyz (of the object frame of the sequence)."""
    object_dof: int
    """qvel[b:b+6] = object linear, angular velocity."""
    hand_touch_adr: np.ndarray
    """(2,) sensordata address of the left / right hand contact-force sensor: 3 values each, the
    net contact force on the hand (wrist + fingers) in world axes; its norm is the hand force."""
    sensor_adr: dict[str, int]
    """sensordata address of every sensor by name (``<body>_pos/_quat/_linvel/_angvel``,
    ``object_pos``..., ``human_max_contact`` (3 values: normal, tangential), hand sensors)."""
    object_vertices: np.ndarray
    """(V, 3) object mesh vertices in the object frame (for distances)."""
    object_geometry: ObjectGeometry
    """How the object collides (primitive, convex mesh or CoACD hulls) and its hull files."""
    human_mass: float
    """Total humanoid mass, kg."""
    object_mass: float
    """Object mass, kg."""


def _fmt(values) -> str:
    return " ".join(f"{float(v):.9g}" for v in np.ravel(values))


def _ground(cfg: SceneConfig) -> ET.Element:
    return ET.Element("geom", {
        "name": GROUND_GEOM, "type": "plane", "size": "0 0 1", "rgba": "0.8 0.85 0.8 1",
        "contype": "1", "conaffinity": "3", "condim": "3", "priority": "0",
        "friction": f"{cfg.friction:.6g} 0.005 0.0001", "margin": f"{geom_margin(cfg.rest_offset):.6g}",
        "solref": f"{default_timeconst(1.0, cfg.timestep):.6g} 1",
    })


def ground_object_solref(mass: float, cfg: SceneConfig) -> tuple[float, float]:
    """(timeconst, dampratio) of object-ground contacts: PhysX's average restitution combine."""
    zeta = max(damping_ratio_from_restitution(0.5 * (cfg.ground_restitution + cfg.object_restitution)),
               cfg.min_damping_ratio)
    return solref_timeconst(cfg.object_contact_stiffness, mass, zeta, cfg.timestep), zeta


def _ground_pairs(object_geoms: list[str], mass: float, cfg: SceneConfig) -> list[ET.Element]:
    tc, zeta = ground_object_solref(mass, cfg)
    mu = f"{cfg.friction:.6g}"
    return [ET.Element("pair", {
        "geom1": GROUND_GEOM, "geom2": g, "condim": "3", "friction": f"{mu} {mu} 0.005 0.0001 0.0001",
        "solref": f"{tc:.6g} {zeta:.6g}",
        "margin": f"{geom_margin(cfg.rest_offset) + geom_margin(cfg.object_rest_offset):.6g}",
    }) for g in object_geoms]


def _object_body(seq: HOISequence, geo: ObjectGeometry, cfg: SceneConfig) -> tuple[ET.Element, list[ET.Element], float]:
    mass = geo.volume * cfg.object_density
    zeta = max(damping_ratio_from_restitution(cfg.object_restitution), cfg.min_damping_ratio)
    tc = solref_timeconst(cfg.object_contact_stiffness, mass, zeta, cfg.timestep)
    quat = matrix_to_quat(seq.object_rot[0])
    body = ET.Element("body", {"name": OBJECT_BODY, "pos": _fmt(seq.object_pos[0]), "quat": _fmt(quat)})
    body.append(ET.Element("freejoint", {"name": OBJECT_JOINT}))
    common = {
        "contype": "1", "conaffinity": "3", "condim": "3", "priority": "2", "group": str(OBJECT_GEOM_GROUP),
        "density": f"{cfg.object_density:.6g}", "friction": f"{cfg.friction:.6g} 0.005 0.0001",
        "margin": f"{geom_margin(cfg.object_rest_offset):.6g}", "solref": f"{tc:.6g} {zeta:.6g}",
        "rgba": "0.35 0.55 0.8 1",
    }
    assets: list[ET.Element] = []
    if geo.kind in ("box", "sphere"):
        body.append(ET.Element("geom", {"name": "object_geom", "type": geo.kind, "size": _fmt(geo.size),
                                        "pos": _fmt(geo.pos), "quat": _fmt(geo.quat), **common}))
    else:
        for i, f in enumerate(geo.hull_files):
            mesh = f"object_hull_{i:03d}"
            assets.append(ET.Element("mesh", {"name": mesh, "file": str(f)}))
            body.append(ET.Element("geom", {"name": f"{mesh}_geom", "type": "mesh", "mesh": mesh, **common}))
    return body, assets, mass


def _where(seq: HOISequence) -> str:
    """The input file of ``seq`` for error messages (its object name when it has none)."""
    return seq.source or seq.object_name


def _scene_xml(seq: HOISequence, cfg: SceneConfig, geo: ObjectGeometry) -> tuple[str, float]:
    human = build_humanoid_mjcf(seq.skeleton_offsets, cfg, where=_where(seq), hand_contact_body=OBJECT_BODY)
    root = ET.Element("mujoco", {"model": f"repho_{seq.object_name}"})
    ET.SubElement(root, "compiler", {"angle": "radian", "autolimits": "true"})
    ET.SubElement(root, "option", {"timestep": f"{cfg.timestep:.9g}", "integrator": cfg.integrator,
                                   "iterations": str(cfg.solver_iterations)})
    ET.SubElement(root, "visual").append(ET.Element("global", {"offwidth": "1280", "offheight": "720"}))
    obj, meshes, mass = _object_body(seq, geo, cfg)
    if meshes:
        asset = ET.SubElement(root, "asset")
        asset.extend(meshes)
    world = ET.SubElement(root, "worldbody")
    world.append(ET.Element("light", {"name": "sun", "pos": "0 0 4", "dir": "0 0 -1", "directional": "true"}))
    world.append(_ground(cfg))
    start = seq.root_pos[0]
    human.body.set("pos", _fmt([start[0], start[1], standing_pelvis_height(seq.skeleton_offsets)]))
    world.append(human.body)
    world.append(obj)
    contact = ET.SubElement(root, "contact")
    contact.extend(_ground_pairs([g.get("name") for g in obj.findall("geom")], mass, cfg))
    for a, b in human.excludes:
        contact.append(ET.Element("exclude", {"body1": a, "body2": b}))
    ET.SubElement(root, "actuator").extend(human.actuators)
    sensors = ET.SubElement(root, "sensor")
    sensors.extend(human.sensors)
    if cfg.body_frame_sensors:
        for suffix, kind in FRAME_SENSOR_KINDS:
            sensors.append(ET.Element(kind, {"name": f"{OBJECT_BODY}_{suffix}", "objtype": "xbody",
                                             "objname": OBJECT_BODY}))
    ET.indent(root)
    return ET.tostring(root, encoding="unicode"), human.mass


def scene_from_xml(xml: str, object_vertices: np.ndarray, geo: ObjectGeometry, human_mass: float,
                   where: str = "<scene>") -> Scene:
    """Compile ``xml`` and build the index maps (used by :func:`build_scene`)."""
    model = compile_mjcf(xml, where, "scene")

    def jnt(name: str) -> int:
        return int(model.joint(name).id)

    hinge_ids = np.array([[jnt(f"{JOINT_NAMES[j]}_{a}") for a in AXES] for j in range(1, NUM_JOINTS)])
    sensor_adr = {model.sensor(i).name: int(model.sensor_adr[i]) for i in range(model.nsensor)}
    return Scene(
        xml=xml, model=model,
        joint_body=np.array([model.body(n).id for n in JOINT_NAMES], dtype=np.int64),
        hinge_qpos=model.jnt_qposadr[hinge_ids].astype(np.int64),
        hinge_dof=model.jnt_dofadr[hinge_ids].astype(np.int64),
        root_qpos=int(model.jnt_qposadr[jnt(ROOT_JOINT)]), root_dof=int(model.jnt_dofadr[jnt(ROOT_JOINT)]),
        object_body=int(model.body(OBJECT_BODY).id),
        object_qpos=int(model.jnt_qposadr[jnt(OBJECT_JOINT)]), object_dof=int(model.jnt_dofadr[jnt(OBJECT_JOINT)]),
        hand_touch_adr=np.array([sensor_adr[n] for n in HAND_SENSORS], dtype=np.int64),
        sensor_adr=sensor_adr, object_vertices=np.asarray(object_vertices), object_geometry=geo,
        human_mass=human_mass, object_mass=float(model.body_subtreemass[model.body(OBJECT_BODY).id]),
    )


def build_scene(seq: HOISequence, cfg: SceneConfig) -> Scene:
    """The scene of ``seq``: humanoid from ``seq.skeleton_offsets``, object from its mesh, ground.

    In ``qpos0`` the humanoid stands in its rest pose above ``root_pos[0]`` (x, y) and the object
    is at its frame-0 pose; the simulator sets the real start state.
    """
    geo = object_geometry(seq.object_vertices, seq.object_faces, cfg)
    xml, human_mass = _scene_xml(seq, cfg, geo)
    return scene_from_xml(xml, seq.object_vertices, geo, human_mass, where=_where(seq))


def export_mjcf(scene: Scene, path: str | Path) -> Path:
    """Write a self-contained MJCF: ``path`` plus its meshes in ``<stem>_meshes/`` beside it.

    The file opens in MuJoCo's viewer (``python -m mujoco.viewer --mjcf path``). Returns ``path``.
    """
    path = Path(path)
    root = ET.fromstring(scene.xml)
    meshes = root.findall("./asset/mesh")
    if meshes:
        folder = path.parent / f"{path.stem}_meshes"
        folder.mkdir(parents=True, exist_ok=True)
        for mesh in meshes:
            src = Path(mesh.get("file"))
            dst = folder / f"{mesh.get('name')}{src.suffix}"
            shutil.copyfile(src, dst)
            mesh.set("file", f"{folder.name}/{dst.name}")
    write_text_atomic(path, ET.tostring(root, encoding="unicode"))
    return path
