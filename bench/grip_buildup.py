"""From hands that hold to the humanoid that does not: the grasp build-up (docs/tracking.md).

The built-in example's scene, pose frozen at ``--frame`` (the hold, 129 by default), the box free
and starting at rest. A case says which hinges stay joints, PD-driven to the reference angles;
every other hinge is removed and its body welded to its parent at the reference angles (its geoms,
contacts and exclusions stay as in the scene). So ``static`` is the humanoid as one rigid body in
the hold pose, and ``all`` is the humanoid of ``bench/grip_hold.py --freeze``. ``--root`` says how
the pelvis is held: ``fixed`` (welded to the world), ``welded`` (weld equality to a mocap body, as
``grip_hold.py`` does by default) or ``pinned`` (free joint overwritten every physics step, as
``grip_hold.py --root overwritten``). A squeeze of ``--squeeze`` N pushes each wrist body
horizontally towards the box centre (``xfrc_applied``, for the diagnosis only; it does nothing
where the wrist is welded).

Prints, per case and box mass, how far the box slides down in ``--seconds`` (cm), how far it turns
(deg), and the mean hand normal force on it.

    python bench/grip_buildup.py
    python bench/grip_buildup.py --cases static,wrists --masses 1 --squeeze 100
    python bench/grip_buildup.py --squeeze 200 --no-body
    python bench/grip_buildup.py --squeeze 200 --root pinned
"""

from __future__ import annotations

import argparse
import sys
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from grip_hold import clip, hand_forces  # noqa: E402

from repho.assets.scene import OBJECT_BODY, ROOT_JOINT, build_scene  # noqa: E402
from repho.data.skeleton import JOINT_NAMES  # noqa: E402
from repho.presets import resolve  # noqa: E402
from repho.sim.state import StateLayout, reference_states  # noqa: E402

FINGERS = tuple(n for n in JOINT_NAMES[22:])
"""The 30 finger joints."""
TRUNK = tuple(n for n in JOINT_NAMES[:22] if n.split("_")[-1] not in ("Thorax", "Shoulder", "Elbow", "Wrist"))
"""Bodies (pelvis, trunk, head, legs) whose geoms ``--no-body`` takes out of collision: a box that
has turned about the grip line comes to rest on the belly or the thighs."""
ARMS = tuple(f"{s}_{k}" for s in "LR" for k in ("Thorax", "Shoulder", "Elbow"))
"""Bodies (collars, upper arms, forearms) whose geoms ``--no-arms`` takes out of collision."""
CASES = {
    "static": (),
    "fingers": FINGERS,
    "wrists": FINGERS + ("L_Wrist", "R_Wrist"),
    "elbows": FINGERS + ("L_Wrist", "R_Wrist", "L_Elbow", "R_Elbow"),
    "shoulders": FINGERS + ("L_Wrist", "R_Wrist", "L_Elbow", "R_Elbow", "L_Shoulder", "R_Shoulder"),
    "arms": FINGERS + tuple(f"{s}_{k}" for s in "LR" for k in ("Wrist", "Elbow", "Shoulder", "Thorax")),
    "upper": FINGERS + tuple(f"{s}_{k}" for s in "LR" for k in ("Wrist", "Elbow", "Shoulder", "Thorax"))
    + ("Torso", "Spine", "Chest", "Neck", "Head"),
    "all": tuple(JOINT_NAMES[1:]),
    "left_arm": tuple(n for n in FINGERS if n.startswith("L_")) + ("L_Wrist", "L_Elbow", "L_Shoulder", "L_Thorax"),
    "left_wrist": tuple(n for n in FINGERS if n.startswith("L_")) + ("L_Wrist",),
}
"""Case name -> the SMPL-H joints whose hinges stay (every other body is welded at the reference)."""


@dataclass(frozen=True)
class Pose:
    """The reference state at one frame, by name."""

    qpos: dict[str, np.ndarray]
    """Joint name -> its qpos (1 value per hinge, 7 for free joints)."""
    local_quat: dict[str, np.ndarray]
    """Body name -> its rotation relative to its parent (wxyz)."""


def reference_pose(frame: int) -> tuple[str, Pose]:
    """The example scene's MJCF and its reference state at ``frame``."""
    cfg = resolve("cpu")
    seq = clip("example", cfg, [])
    scene = build_scene(seq, cfg.scene)
    model, data = scene.model, mujoco.MjData(scene.model)
    data.qpos[:] = reference_states(seq, StateLayout.from_scene(scene)).qpos[frame]
    mujoco.mj_kinematics(model, data)
    qpos = {}
    for j in range(model.njnt):
        adr, n = model.jnt_qposadr[j], 7 if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE else 1
        qpos[model.joint(j).name] = data.qpos[adr:adr + n].copy()
    local = {}
    for b in range(1, model.nbody):
        parent = np.zeros(4)
        mujoco.mju_negQuat(parent, data.xquat[model.body_parentid[b]])
        q = np.zeros(4)
        mujoco.mju_mulQuat(q, parent, data.xquat[b])
        local[model.body(b).name] = q
    return scene.xml, Pose(qpos, local)


def _fmt(v) -> str:
    return " ".join(f"{float(x):.10g}" for x in np.ravel(v))


def case_xml(xml: str, pose: Pose, free: tuple[str, ...], mass: float, fingers_collide: bool,
             root_mode: str, body_collides: bool = True, arms_collide: bool = True) -> str:
    """The scene with every hinge not in ``free`` removed at the reference angles.

    ``root_mode`` ``pinned``: the pelvis keeps its free joint and :func:`hold` overwrites it every
    physics step; ``welded``: a weld equality holds it on a mocap body at the reference;
    ``fixed``: the pelvis has no joint (welded to the world at the reference). MuJoCo's parent-child
    contact filter skips bodies welded to the world, so with ``fixed`` every parent-child pair is
    excluded explicitly (else the forearms collide with the palms). ``body_collides`` and
    ``arms_collide`` False take the :data:`TRUNK` and :data:`ARMS` geoms out of collision.
    """
    root = ET.fromstring(xml)
    for body in root.iter("body"):
        name = body.get("name")
        if name in JOINT_NAMES[1:] and name not in free:
            for joint in body.findall("joint"):
                body.remove(joint)
            body.set("quat", _fmt(pose.local_quat[name]))
        if ((name in FINGERS and not fingers_collide) or (name in TRUNK and not body_collides)
                or (name in ARMS and not arms_collide)):
            for geom in body.findall("geom"):
                geom.set("contype", "0")
                geom.set("conaffinity", "0")
    if root_mode == "fixed":
        pelvis = root.find(".//body[@name='Pelvis']")
        pelvis.remove(pelvis.find("freejoint"))
        pelvis.set("pos", _fmt(pose.qpos[ROOT_JOINT][:3]))
        pelvis.set("quat", _fmt(pose.qpos[ROOT_JOINT][3:]))
        contact = root.find("contact")
        for parent in root.iter("body"):
            for child in parent.findall("body"):
                contact.append(ET.Element("exclude", {"body1": parent.get("name"), "body2": child.get("name")}))
    if root_mode == "welded":
        q = pose.qpos[ROOT_JOINT]
        root.find("worldbody").append(ET.Element("body", {"name": "root_target", "mocap": "true", "pos": _fmt(q[:3]),
                                                          "quat": _fmt(q[3:])}))
        ET.SubElement(root, "equality").append(ET.Element("weld", {"body1": "Pelvis", "body2": "root_target",
                                                                     "relpose": "0 0 0 1 0 0 0"}))
    kept = {j.get("name") for j in root.iter("joint")}
    for act in list(root.find("actuator")):
        if act.get("joint") not in kept:
            root.find("actuator").remove(act)
    geom = root.find(f".//body[@name='{OBJECT_BODY}']/geom")
    del geom.attrib["density"]
    geom.set("mass", f"{mass:.6g}")
    return ET.tostring(root, encoding="unicode")


@dataclass(frozen=True)
class Hold:
    """What one hold run measured."""

    slide_cm: float
    """How far the box's centre went down, cm."""
    turn_deg: float
    """How far the box turned, deg."""
    normal_n: float
    """Mean normal force of both hands on the box, N."""


def hold(model: mujoco.MjModel, pose: Pose, squeeze: float, seconds: float, root_mode: str) -> Hold:
    """Hold the box ``seconds`` with the reference PD targets and ``squeeze`` N per wrist."""
    data = mujoco.MjData(model)
    for j in range(model.njnt):
        adr = model.jnt_qposadr[j]
        value = pose.qpos[model.joint(j).name]
        data.qpos[adr:adr + value.size] = value
    for a in range(model.nu):
        data.ctrl[a] = pose.qpos[model.actuator(a).name][0]
    mujoco.mj_forward(model, data)
    obj = model.body(OBJECT_BODY).id
    z0, q0 = data.xpos[obj, 2], data.xquat[obj].copy()
    for side in ("L_Wrist", "R_Wrist"):
        w = model.body(side).id
        inward = data.xpos[obj] - data.xipos[w]
        inward[2] = 0.0
        data.xfrc_applied[w, :3] = squeeze * inward / np.linalg.norm(inward)
    pinned = root_mode == "pinned"
    root = model.jnt_qposadr[model.joint(ROOT_JOINT).id] if pinned else 0
    root_dof = model.jnt_dofadr[model.joint(ROOT_JOINT).id] if pinned else 0
    normal = []
    for _ in range(int(round(seconds / model.opt.timestep))):
        if pinned:
            data.qpos[root:root + 7] = pose.qpos[ROOT_JOINT]
            data.qvel[root_dof:root_dof + 6] = 0.0
        mujoco.mj_step(model, data)
        forces = hand_forces(model, data, obj)
        normal.append(forces.get("L", 0.0) + forces.get("R", 0.0))
    dq = np.zeros(3)
    mujoco.mju_subQuat(dq, data.xquat[obj], q0)
    return Hold(100.0 * (z0 - data.xpos[obj, 2]), float(np.degrees(np.linalg.norm(dq))), float(np.mean(normal)))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cases", default=",".join(CASES))
    ap.add_argument("--masses", default="1,13.7", help="box masses, kg, comma-separated")
    ap.add_argument("--squeeze", type=float, default=0.0, help="inward force per free wrist, N")
    ap.add_argument("--seconds", type=float, default=1.0)
    ap.add_argument("--frame", type=int, default=129)
    ap.add_argument("--no-fingers", action="store_true", help="finger geoms do not collide")
    ap.add_argument("--no-body", action="store_true", help="pelvis, trunk, head and leg geoms do not collide")
    ap.add_argument("--no-arms", action="store_true", help="collar, upper arm and forearm geoms do not collide")
    ap.add_argument("--option", action="append", default=[], help="model.opt KEY=VALUE")
    ap.add_argument("--solimp", default=None, help="solimp of the object's geoms, e.g. '0.99 0.999 0.001'")
    ap.add_argument("--root", choices=("fixed", "pinned", "welded"), default="fixed",
                    help="pelvis welded to the world, free and overwritten every step, or weld-constrained")
    args = ap.parse_args()
    xml, pose = reference_pose(args.frame)
    masses = [float(m) for m in args.masses.split(",")]
    print(f"frame {args.frame}, squeeze {args.squeeze} N, {args.seconds} s, fingers collide {not args.no_fingers}, "
          f"options {args.option or 'none'}, root {args.root}, object solimp {args.solimp or 'scene'}, "
          f"body collides {not args.no_body}, arms collide {not args.no_arms}")
    print("| case | " + " | ".join(f"{m} kg: slide cm / turn deg / normal N" for m in masses) + " |")
    print("|---|" + "---:|" * len(masses))
    for case in args.cases.split(","):
        cells = []
        for mass in masses:
            model = mujoco.MjModel.from_xml_string(case_xml(xml, pose, CASES[case], mass, not args.no_fingers,
                                                                args.root, not args.no_body, not args.no_arms))
            if args.solimp is not None:
                values = [float(x) for x in args.solimp.split()]
                obj = model.body(OBJECT_BODY).id
                model.geom_solimp[model.geom_bodyid == obj, :len(values)] = values
            for item in args.option:
                key, value = item.split("=", 1)
                setattr(model.opt, key, type(getattr(model.opt, key))(float(value)))
            r = hold(model, pose, args.squeeze, args.seconds, args.root)
            cells.append(f"{r.slide_cm:.2f} / {r.turn_deg:.0f} / {r.normal_n:.0f}")
        print(f"| {case} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
