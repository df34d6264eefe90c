"""Can the humanoid's hands hold the object at all? A hold test with the root pinned to the reference.

The sampling tracker gives up where an object must be held and moved by the hands (docs/tracking.md,
"Not done yet"). This separates the hands from the rest of the problem: from the reference state at
``--frame`` the pelvis is driven exactly along the reference (its free joint overwritten every
physics step), the hinges get the reference angles as PD targets plus two feed-forwards, and the
object is left to the physics. It reports, per frame, the object's height against the reference,
how far the wrists are from the reference wrists, and the hand-object normal force.

- ``--squeeze N``: an inward force of N newtons per hand in contact, horizontal, from the wrist
  towards the object's centre, turned into PD-target offsets ``J_wrist^T f / kp`` (as the load
  feed-forward of :mod:`repho.control.load` does for the weight);
- ``--load``: the load feed-forward itself (:func:`repho.control.load.load_offsets`);
- ``--mass KG``: the object's mass (inertia scaled with it), to tell "too heavy" from "no grip";
- ``--option KEY=VALUE``: a MuJoCo ``model.opt`` field (``cone``, ``impratio``,
  ``noslip_iterations``, ...), repeatable.

    python bench/grip_hold.py --clip example --frame 105 --frames 30 --squeeze 150 --load
    python bench/grip_hold.py --clip example --frame 105 --squeeze 30 --mass 1 --option cone=1 --option impratio=10

Clip names: ``example`` (the built-in example) or an OMOMO_retarget clip in ../shared/data/interact.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import mujoco
import numpy as np

from repho.assets.scene import Scene, build_scene
from repho.control.load import hinge_kp, load_offsets
from repho.data.loaders.registry import LoadOptions, load_sequence
from repho.data.sequence import HOISequence
from repho.pipeline.inputs import for_simulation
from repho.presets import RunConfig, resolve
from repho.sim.state import STATE_SPEC, StateLayout, reference_states
from repho.task.reference import reference_contact

SHARED = Path(__file__).resolve().parents[2] / "shared" / "data" / "interact" / "OMOMO_retarget"
WRISTS = ("L_Wrist", "R_Wrist")


def clip(name: str, cfg: RunConfig) -> HOISequence:
    """The clip, resampled to the preset's control rate."""
    from repho.data.example import generate_example

    seq = generate_example() if name == "example" else load_sequence(SHARED / f"{name}.pt", None,
                                                                      LoadOptions()).sequence
    return for_simulation(seq, cfg.scene.timestep, cfg.sim.substeps)[0]


def squeeze_offsets(model: mujoco.MjModel, layout: StateLayout, states: np.ndarray, contact: np.ndarray,
                    force: float) -> np.ndarray:
    """(T, nu) PD-target offsets pressing each hand in contact towards the object centre with ``force`` N."""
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
            inward = data.xipos[obj] - data.xpos[wrists[h]]
            inward[2] = 0.0
            mujoco.mj_jacBody(model, data, jac, None, wrists[h])
            tau += jac.T @ (force * inward / (np.linalg.norm(inward) + 1e-9))
        out[t] = tau[dofs] / kp
    return out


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


def configure(scene: Scene, mass: float | None, options: list[str]) -> mujoco.MjModel:
    model = scene.model
    if mass is not None:
        model.body_inertia[scene.object_body] *= mass / model.body_mass[scene.object_body]
        model.body_mass[scene.object_body] = mass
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
    ap.add_argument("--load", action="store_true", help="add the load feed-forward")
    ap.add_argument("--mass", type=float, default=None, help="object mass, kg (default: the scene's)")
    ap.add_argument("--option", action="append", default=[], help="model.opt KEY=VALUE")
    ap.add_argument("--every", type=int, default=3, help="print every this many frames")
    args = ap.parse_args()

    cfg = resolve(args.preset)
    seq = clip(args.clip, cfg)
    scene = build_scene(seq, cfg.scene)
    model = configure(scene, args.mass, args.option)
    layout = StateLayout.from_scene(scene)
    ref = reference_states(seq, layout)
    contact, _ = reference_contact(seq, seq.joint_positions())
    bias = squeeze_offsets(model, layout, ref.states, contact, args.squeeze)
    if args.load:
        fps = 1.0 / (cfg.scene.timestep * cfg.sim.substeps)
        bias += load_offsets(model, layout, ref.states, contact, seq.object_pos, fps, cfg.control.lift_height)
    print(f"{args.clip}: object {model.body_mass[scene.object_body]:.2f} kg, timestep {model.opt.timestep:.5f} s, "
          f"squeeze {args.squeeze} N, load {args.load}, options {args.option or 'none'}")

    data, at_ref = mujoco.MjData(model), mujoco.MjData(model)
    data.qpos[:], data.qvel[:] = ref.qpos[args.frame], ref.qvel[args.frame]
    mujoco.mj_forward(model, data)
    rq, rd, oq = scene.root_qpos, scene.root_dof, scene.object_qpos
    wrists = [model.body(n).id for n in WRISTS]
    sub = cfg.sim.substeps
    drop = []
    for t in range(args.frame + 1, min(args.frame + args.frames, seq.num_frames)):
        data.ctrl[:] = ref.hinges[t].reshape(-1) + bias[t]
        for s in range(sub):
            a = (s + 1) / sub
            data.qpos[rq:rq + 3] = (1 - a) * ref.qpos[t - 1, rq:rq + 3] + a * ref.qpos[t, rq:rq + 3]
            data.qpos[rq + 3:rq + 7] = ref.qpos[t, rq + 3:rq + 7]
            data.qvel[rd:rd + 6] = ref.qvel[t, rd:rd + 6]
            mujoco.mj_step(model, data)
        at_ref.qpos[:] = ref.qpos[t]
        mujoco.mj_kinematics(model, at_ref)
        drop.append(ref.qpos[t, oq + 2] - data.qpos[oq + 2])
        if (t - args.frame) % args.every == 1 or args.every == 1:
            wrist = [100 * np.linalg.norm(data.xpos[w] - at_ref.xpos[w]) for w in wrists]
            forces = {k: round(v) for k, v in hand_forces(model, data, scene.object_body).items()}
            print(f"frame {t}: contact {contact[t].astype(int)} object z {data.qpos[oq + 2]:.2f} m "
                  f"(ref {ref.qpos[t, oq + 2]:.2f}), wrist error {wrist[0]:.1f} / {wrist[1]:.1f} cm, "
                  f"normal force N {forces}")
    print(f"object below the reference: mean {100 * np.mean(drop):.1f} cm, last {100 * drop[-1]:.1f} cm")


if __name__ == "__main__":
    main()
