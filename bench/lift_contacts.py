"""Where the example's lift goes wrong: wrist errors and the normal force on the box per body.

The set-up of ``bench/grip_hold.py`` (root welded to the reference, reference hinge angles as PD
targets, the load feed-forward on), from ``--frame`` on: every third frame it prints the box's
height against the reference, how far each wrist is from the reference wrist, and the summed
normal force that each body (or the floor, ``world``) puts on the box (docs/tracking.md, "The grip
feed-forward, measured").

    python bench/lift_contacts.py --frame 86 --frames 40
    python bench/lift_contacts.py --frame 86 --frames 40 --inverse --grip 150
"""

from __future__ import annotations

import argparse
import collections

import mujoco
import numpy as np

from grip_hold import ROOT_TARGET, WRISTS, clip, configure, inverse_offsets, velocity_offsets, welded_scene
from repho.assets.scene import build_scene
from repho.control.grip import grip_offsets
from repho.control.load import load_offsets
from repho.presets import parse_overrides, resolve
from repho.sim.state import StateLayout, reference_states
from repho.task.reference import reference_contact


def box_forces(model: mujoco.MjModel, data: mujoco.MjData, obj: int) -> dict[str, float]:
    """Summed normal force on the object per touching body name, N."""
    out: collections.Counter = collections.Counter()
    f6 = np.zeros(6)
    for i in range(data.ncon):
        c = data.contact[i]
        bodies = {int(model.geom_bodyid[c.geom1]), int(model.geom_bodyid[c.geom2])}
        if obj in bodies:
            mujoco.mj_contactForce(model, data, i, f6)
            other = (bodies - {obj}).pop() if len(bodies) > 1 else obj
            out[model.body(other).name] += f6[0]
    return {k: round(v) for k, v in out.items() if v >= 0.5}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--clip", default="example")
    ap.add_argument("--frame", type=int, required=True)
    ap.add_argument("--frames", type=int, default=40)
    ap.add_argument("--inverse", action="store_true", help="add the reference's inverse dynamics and velocity lead")
    ap.add_argument("--grip", type=float, default=0.0, help="the tracker's grip feed-forward, N per palm")
    args = ap.parse_args()

    cfg = resolve("cpu", parse_overrides([]))
    seq = clip(args.clip, cfg, [])
    scene = welded_scene(build_scene(seq, cfg.scene))
    model = configure(scene, None, [])
    layout = StateLayout.from_scene(scene)
    ref = reference_states(seq, layout)
    contact, _ = reference_contact(seq, seq.joint_positions())
    dt = cfg.scene.timestep * cfg.sim.substeps
    bias = load_offsets(model, layout, ref.states, contact, seq.object_pos, 1.0 / dt, cfg.control.lift_height)
    if args.inverse:
        bias += inverse_offsets(model, layout, ref.qpos, ref.qvel, dt) + velocity_offsets(model, layout, ref.qvel)
    if args.grip:
        bias += grip_offsets(model, layout, ref.states, contact, args.grip)[0]

    data, at_ref = mujoco.MjData(model), mujoco.MjData(model)
    data.qpos[:], data.qvel[:] = ref.qpos[args.frame], ref.qvel[args.frame]
    mujoco.mj_forward(model, data)
    rq, oq = scene.root_qpos, scene.object_qpos
    target = model.body_mocapid[model.body(ROOT_TARGET).id]
    wrists = [model.body(n).id for n in WRISTS]
    obj = model.body("object").id
    for step in range(args.frame + 1, min(args.frame + args.frames, seq.num_frames)):
        data.ctrl[:] = ref.hinges[step].reshape(-1) + bias[step]
        for s in range(cfg.sim.substeps):
            a = (s + 1) / cfg.sim.substeps
            data.mocap_pos[target] = (1 - a) * ref.qpos[step - 1, rq:rq + 3] + a * ref.qpos[step, rq:rq + 3]
            data.mocap_quat[target] = ref.qpos[step, rq + 3:rq + 7]
            mujoco.mj_step(model, data)
        if (step - args.frame) % 3:
            continue
        at_ref.qpos[:] = ref.qpos[step]
        mujoco.mj_kinematics(model, at_ref)
        err = [100 * np.linalg.norm(data.xpos[w] - at_ref.xpos[w]) for w in wrists]
        print(f"frame {step}: box z {data.qpos[oq + 2]:.2f} m (reference {ref.qpos[step, oq + 2]:.2f}), "
              f"wrist error {err[0]:.1f} / {err[1]:.1f} cm, normal force on the box N {box_forces(model, data, obj)}")


if __name__ == "__main__":
    main()
