"""Can the humanoid's hands hold the object at all? A hold test with the root pinned to the reference.

The sampling tracker gives up where an object must be held and moved by the hands (docs/tracking.md,
"Not done yet"). This separates the hands from the rest of the problem: from the reference state at
``--frame`` the pelvis is driven exactly along the reference (its free joint overwritten every
physics step), the hinges get the reference angles as PD targets plus two feed-forwards, and the
object is left to the physics. It reports, per frame, the object's height against the reference,
how far the wrists are from the reference wrists, and the hand-object normal force.

- ``--squeeze N``: an inward force of N newtons per hand in contact, horizontal, from the wrist
  towards the object's centre, turned into PD-target offsets ``J_wrist^T f / kp`` (as the load
  feed-forward of :mod:`repho.control.load` does for the weight); ``--at-palm``: at the palm's
  middle (the wrist body's centre of mass) instead of the wrist joint;
- ``--grip N``: the tracker's grip feed-forward (:func:`repho.control.grip.grip_offsets`, N per
  palm along the grip line, where both hands hold the object between the palms);
- ``--push N``: the same inward force as a force on each wrist body in contact (``xfrc_applied``,
  recomputed every physics step at the current pose), for the diagnosis only;
- ``--freeze``: the reference stays at ``--frame`` (no walking, no lift), starting at rest;
- ``--load``: the load feed-forward itself (:func:`repho.control.load.load_offsets`);
- ``--gravity``: the humanoid's own gravity and Coriolis torques at the reference state as
  PD-target offsets (``qfrc_bias / kp``), so that the pose does not sag under the body's weight
  (without it the wrists drop 9 cm below the reference within 7 frames of the squat, at frame 63
  of an earlier version of the example);
- ``--velocity``: ``kv / kp`` times the reference hinge velocities as PD-target offsets (the
  actuators' damping acts against the joint velocity, so without it the hinges lag their targets
  by kv / kp = 0.1 s);
- ``--mass KG``: the object's mass (inertia scaled with it), to tell "too heavy" from "no grip";
- ``--option KEY=VALUE``: a MuJoCo ``model.opt`` field (``cone``, ``impratio``,
  ``noslip_iterations``, ...), repeatable;
- ``--root``: how the pelvis follows the reference. ``welded`` (default): a weld equality to a
  mocap body that is moved along the reference, so the solver moves the pelvis (and the hands with
  it) within each physics step. ``overwritten``: the pelvis's free joint is overwritten every
  physics step (what this test did before 2026-12-18's fourth session). That teleports the hands
  back after each step while the box keeps the velocity they gave it, and even a humanoid welded
  rigid in the hold pose then lets a 1 kg box fall (``bench/grip_buildup.py --root pinned``).

    python bench/grip_hold.py --clip example --frame 129 --frames 30 --squeeze 150 --load
    python bench/grip_hold.py --clip example --frame 129 --squeeze 30 --mass 1 --option cone=1 --option impratio=10

Clip names: ``example`` (the built-in example) or an OMOMO_retarget clip in ../shared/data/interact.
"""

from __future__ import annotations

import argparse
import ast
import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco
import numpy as np

from repho.assets.scene import Scene, build_scene, scene_from_xml
from repho.control.grip import grip_offsets
from repho.control.load import hinge_kp, load_offsets
from repho.data.loaders.registry import LoadOptions, load_sequence
from repho.data.sequence import HOISequence
from repho.pipeline.inputs import for_simulation
from repho.presets import RunConfig, parse_overrides, resolve
from repho.sim.state import STATE_SPEC, StateLayout, reference_states
from repho.task.reference import reference_contact

SHARED = Path(__file__).resolve().parents[2] / "shared" / "data" / "interact" / "OMOMO_retarget"
WRISTS = ("L_Wrist", "R_Wrist")


def clip(name: str, cfg: RunConfig, example: list[str]) -> HOISequence:
    """The clip, resampled to the preset's control rate; ``example``: ``ExampleConfig`` KEY=VALUE
    items (Python literals) for the built-in example."""
    from repho.data.example import ExampleConfig, generate_example

    fields = {k: ast.literal_eval(v) for k, v in (item.split("=", 1) for item in example)}
    seq = generate_example(ExampleConfig(**fields)) if name == "example" else load_sequence(SHARED / f"{name}.pt", None,
                                                                      LoadOptions()).sequence
    return for_simulation(seq, cfg.scene.timestep, cfg.sim.substeps, cfg.input)[0]


def squeeze_offsets(model: mujoco.MjModel, layout: StateLayout, states: np.ndarray, contact: np.ndarray,
                    force: float, at_palm: bool = False) -> np.ndarray:
    """(T, nu) PD-target offsets pressing each hand in contact towards the object centre with ``force`` N.

    The force acts at the wrist joint, or with ``at_palm`` at the wrist body's centre of mass (the
    palm's middle), so that it also turns the wrist towards the object.
    """
    out = np.zeros((states.shape[0], model.nu))
    kp, dofs = hinge_kp(model), np.asarray(layout.hinge_dof).reshape(-1)
    data, jac = mujoco.MjData(model), np.zeros((3, model.nv))
    wrists, obj = [model.body(n).id for n in WRISTS], model.body("object").id
    for t in range(states.shape[0]):
        if not contact[t].any():
            continue
        mujoco.mj_setState(model, data, states[t], STATE_SPEC)
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        tau = np.zeros(model.nv)
        for h in np.flatnonzero(contact[t]):
            point = data.xipos[wrists[h]] if at_palm else data.xpos[wrists[h]]
            inward = data.xipos[obj] - point
            inward[2] = 0.0
            mujoco.mj_jac(model, data, jac, None, point, wrists[h])
            tau += jac.T @ (force * inward / (np.linalg.norm(inward) + 1e-9))
        out[t] = tau[dofs] / kp
    return out


def push(model: mujoco.MjModel, data: mujoco.MjData, wrists: list[int], obj: int, contact: np.ndarray,
         force: float) -> None:
    """``force`` N on each wrist body in contact, horizontal, towards the object centre (``xfrc_applied``)."""
    for h, w in enumerate(wrists):
        inward = data.xipos[obj] - data.xipos[w]
        inward[2] = 0.0
        data.xfrc_applied[w, :3] = force * contact[h] * inward / (np.linalg.norm(inward) + 1e-9)


def bias_offsets(model: mujoco.MjModel, layout: StateLayout, states: np.ndarray) -> np.ndarray:
    """(T, nu) PD-target offsets ``qfrc_bias / kp`` at the reference states: the humanoid's own gravity
    and Coriolis torques (the object's weight is the load feed-forward's), so the PD does not sag."""
    out = np.zeros((states.shape[0], model.nu))
    kp, dofs = hinge_kp(model), np.asarray(layout.hinge_dof).reshape(-1)
    data = mujoco.MjData(model)
    for t in range(states.shape[0]):
        mujoco.mj_setState(model, data, states[t], STATE_SPEC)
        mujoco.mj_forward(model, data)
        out[t] = data.qfrc_bias[dofs] / kp
    return out


def inverse_offsets(model: mujoco.MjModel, layout: StateLayout, qpos: np.ndarray, qvel: np.ndarray,
                    dt: float) -> np.ndarray:
    """(T, nu) PD-target offsets ``qfrc_inverse / kp`` of the reference motion (``mj_inverse`` with
    the hinge accelerations of its velocities' central differences, contacts off): gravity,
    Coriolis and the inertia of the reference's own motion (not the object's load)."""
    out = np.zeros((qpos.shape[0], model.nu))
    kp, dofs = hinge_kp(model), np.asarray(layout.hinge_dof).reshape(-1)
    qacc = np.gradient(qvel, dt, axis=0) if qvel.shape[0] > 2 else np.zeros_like(qvel)
    data = mujoco.MjData(model)
    saved = model.opt.disableflags
    model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    try:
        for t in range(qpos.shape[0]):
            data.qpos[:], data.qvel[:], data.qacc[:] = qpos[t], qvel[t], qacc[t]
            mujoco.mj_inverse(model, data)
            out[t] = data.qfrc_inverse[dofs] / kp
    finally:
        model.opt.disableflags = saved
    return out


def velocity_offsets(model: mujoco.MjModel, layout: StateLayout, qvel: np.ndarray) -> np.ndarray:
    """(T, nu) PD-target offsets ``kv / kp * qdot_ref``: a ``<position>`` actuator's damping pulls
    towards zero joint velocity, so a PD that tracks a moving target lags it by kv / kp = 0.1 s."""
    dofs = np.asarray(layout.hinge_dof).reshape(-1)
    kv = -model.actuator_biasprm[:, 2]
    return qvel[:, dofs] * (kv / hinge_kp(model))


def hand_forces(model: mujoco.MjModel, data: mujoco.MjData, obj: int) -> dict[str, float]:
    """Normal force on the object per toucher: ``L`` / ``R`` (hand side bodies), ``ground``, ``body``."""
    out: dict[str, float] = {}
    force = np.zeros(6)
    for i in range(data.ncon):
        c = data.contact[i]
        b1, b2 = model.geom_bodyid[c.geom1], model.geom_bodyid[c.geom2]
        if obj not in (b1, b2):
            continue
        other = b2 if b1 == obj else b1
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, other) or ""
        key = "ground" if other == 0 else name[0] if name[:2] in ("L_", "R_") else "body"
        mujoco.mj_contactForce(model, data, i, force)
        out[key] = out.get(key, 0.0) + float(force[0])
    return out


ROOT_TARGET = "root_target"
"""Name of the mocap body the pelvis is welded to (``--root welded``)."""


def welded_scene(scene: Scene) -> Scene:
    """``scene`` plus a mocap body ``root_target`` and a weld equality holding the pelvis on it."""
    root = ET.fromstring(scene.xml)
    root.find("worldbody").append(ET.Element("body", {"name": ROOT_TARGET, "mocap": "true"}))
    equality = ET.SubElement(root, "equality")
    equality.append(ET.Element("weld", {"body1": "Pelvis", "body2": ROOT_TARGET, "relpose": "0 0 0 1 0 0 0"}))
    return scene_from_xml(ET.tostring(root, encoding="unicode"), scene.object_vertices, scene.object_geometry,
                          scene.human_mass)


def configure(scene: Scene, mass: float | None, options: list[str]) -> mujoco.MjModel:
    """The scene's model with the object's ``mass`` (inertia scaled) and ``model.opt`` ``options``.

    ``mj_setConst`` after the mass change: without it MuJoCo 4.1 keeps the compiled mass in the
    mass matrix (and ``body_subtreemass``, which the load feed-forward reads) while gravity uses
    the new one; before 2026-12-18's fourth session ``--mass 1`` gave a box that weighed 1 kg but
    had the 13.7 kg box's inertia.
    """
    model = scene.model
    if mass is not None:
        model.body_inertia[scene.object_body] *= mass / model.body_mass[scene.object_body]
        model.body_mass[scene.object_body] = mass
        mujoco.mj_setConst(model, mujoco.MjData(model))
    for item in options:
        key, value = item.split("=", 1)
        setattr(model.opt, key, type(getattr(model.opt, key))(float(value)))
    return model


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--clip", default="example")
    ap.add_argument("--preset", default="cpu")
    ap.add_argument("--frame", type=int, required=True, help="start frame (the reference state there)")
    ap.add_argument("--frames", type=int, default=30)
    ap.add_argument("--squeeze", type=float, default=0.0, help="inward force per hand in contact, N")
    ap.add_argument("--at-palm", action="store_true", help="--squeeze acts at the palm, not the wrist joint")
    ap.add_argument("--grip", type=float, default=0.0, help="the tracker's grip feed-forward, N per palm")
    ap.add_argument("--push", type=float, default=0.0, help="inward force per hand in contact on the wrist body, N")
    ap.add_argument("--freeze", action="store_true", help="hold the reference at --frame")
    ap.add_argument("--load", action="store_true", help="add the load feed-forward")
    ap.add_argument("--gravity", action="store_true", help="add the humanoid's own gravity feed-forward")
    ap.add_argument("--inverse", action="store_true",
                    help="add the reference motion's inverse dynamics (qfrc_inverse / kp) instead of --gravity")
    ap.add_argument("--velocity", action="store_true", help="add the kv / kp * reference velocity feed-forward")
    ap.add_argument("--mass", type=float, default=None, help="object mass, kg (default: the scene's)")
    ap.add_argument("--option", action="append", default=[], help="model.opt KEY=VALUE")
    ap.add_argument("--every", type=int, default=3, help="print every this many frames")
    ap.add_argument("--root", choices=("welded", "overwritten"), default="welded",
                    help="pelvis welded to a mocap body on the reference, or its free joint overwritten")
    ap.add_argument("--set", action="append", default=[], help="config override KEY=VALUE (as repho --set)")
    ap.add_argument("--example", action="append", default=[],
                    help="ExampleConfig field KEY=VALUE (a Python literal) for --clip example, repeatable")
    args = ap.parse_args()

    cfg = resolve(args.preset, parse_overrides(args.set))
    seq = clip(args.clip, cfg, args.example)
    scene = build_scene(seq, cfg.scene)
    if args.root == "welded":
        scene = welded_scene(scene)
    model = configure(scene, args.mass, args.option)
    layout = StateLayout.from_scene(scene)
    ref = reference_states(seq, layout)
    contact, _ = reference_contact(seq, seq.joint_positions())
    bias = squeeze_offsets(model, layout, ref.states, contact, args.squeeze, args.at_palm)
    if args.grip:
        bias += grip_offsets(model, layout, ref.states, contact, args.grip)[0]
    if args.gravity:
        bias += bias_offsets(model, layout, ref.states)
    if args.inverse:
        bias += inverse_offsets(model, layout, ref.qpos, ref.qvel, cfg.scene.timestep * cfg.sim.substeps)
    if args.velocity:
        bias += velocity_offsets(model, layout, ref.qvel)
    if args.load:
        fps = 1.0 / (cfg.scene.timestep * cfg.sim.substeps)
        bias += load_offsets(model, layout, ref.states, contact, seq.object_pos, fps, cfg.control.lift_height)
    print(f"{args.clip}: object {model.body_mass[scene.object_body]:.2f} kg, timestep {model.opt.timestep:.5f} s, "
          f"squeeze {args.squeeze} N, grip {args.grip} N, load {args.load}, options {args.option or 'none'}, root {args.root}, "
          f"set {args.set or 'none'}")

    data, at_ref = mujoco.MjData(model), mujoco.MjData(model)
    data.qpos[:], data.qvel[:] = ref.qpos[args.frame], 0.0 if args.freeze else ref.qvel[args.frame]
    mujoco.mj_forward(model, data)
    rq, rd, oq = scene.root_qpos, scene.root_dof, scene.object_qpos
    wrists = [model.body(n).id for n in WRISTS]
    sub = cfg.sim.substeps
    drop, off, turn = [], [], []
    target = model.body_mocapid[model.body(ROOT_TARGET).id] if args.root == "welded" else -1
    if target >= 0:
        data.mocap_pos[target] = ref.qpos[args.frame, rq:rq + 3]
        data.mocap_quat[target] = ref.qpos[args.frame, rq + 3:rq + 7]
    for step in range(args.frame + 1, min(args.frame + args.frames, seq.num_frames)):
        t = args.frame if args.freeze else step
        data.ctrl[:] = ref.hinges[t].reshape(-1) + bias[t]
        for s in range(sub):
            a = (s + 1) / sub
            pos = (1 - a) * ref.qpos[max(t - 1, args.frame), rq:rq + 3] + a * ref.qpos[t, rq:rq + 3]
            push(model, data, wrists, scene.object_body, contact[t], args.push)
            if target >= 0:
                data.mocap_pos[target], data.mocap_quat[target] = pos, ref.qpos[t, rq + 3:rq + 7]
            else:
                data.qpos[rq:rq + 3], data.qpos[rq + 3:rq + 7] = pos, ref.qpos[t, rq + 3:rq + 7]
                data.qvel[rd:rd + 6] = ref.qvel[t, rd:rd + 6]
            mujoco.mj_step(model, data)
        at_ref.qpos[:] = ref.qpos[t]
        mujoco.mj_kinematics(model, at_ref)
        drop.append(ref.qpos[t, oq + 2] - data.qpos[oq + 2])
        off.append(np.linalg.norm(ref.qpos[t, oq:oq + 3] - data.qpos[oq:oq + 3]))
        dq = np.zeros(3)
        mujoco.mju_subQuat(dq, data.qpos[oq + 3:oq + 7], ref.qpos[t, oq + 3:oq + 7])
        turn.append(np.rad2deg(np.linalg.norm(dq)))
        if (step - args.frame) % args.every == 1 or args.every == 1:
            wrist = [100 * np.linalg.norm(data.xpos[w] - at_ref.xpos[w]) for w in wrists]
            forces = {k: round(v) for k, v in hand_forces(model, data, scene.object_body).items()}
            root = 100 * np.linalg.norm(data.qpos[rq:rq + 3] - ref.qpos[t, rq:rq + 3])
            print(f"frame {step}: contact {contact[t].astype(int)} object z {data.qpos[oq + 2]:.2f} m "
                  f"(ref {ref.qpos[t, oq + 2]:.2f}), off {100 * off[-1]:.1f} cm, turn {turn[-1]:.0f} deg, root error {root:.1f} cm, "
                  f"wrist error {wrist[0]:.1f} / {wrist[1]:.1f} cm, "
                  f"normal force N {forces}")
    print(f"object below the reference: mean {100 * np.mean(drop):.1f} cm, last {100 * drop[-1]:.1f} cm; "
          f"from the reference (3D): mean {100 * np.mean(off):.1f} cm, last {100 * off[-1]:.1f} cm; "
          f"turned at most {max(turn):.0f} deg")


if __name__ == "__main__":
    main()
