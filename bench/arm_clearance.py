"""How close the reference brings the arms, legs and hands to the object while the hands hold it.

For each body named, the smallest distance (``mj_geomDistance``) between its geoms and the object's
over the frames where the reference has both hands in contact, and on how many frames it is below
the object's 1.5 cm contact rest offset (inside it the contact pushes) and below 2.5 cm
(docs/tracking.md, "The grip feed-forward, measured").

    python bench/arm_clearance.py
    python bench/arm_clearance.py --example "elbow_pole=(-0.3,1.5,-0.6)" --example "box_size=(0.2,0.22,0.44)"
"""

from __future__ import annotations

import argparse

import mujoco
import numpy as np

from grip_hold import clip
from repho.assets.scene import build_scene
from repho.presets import parse_overrides, resolve
from repho.sim.state import StateLayout, reference_states
from repho.task.reference import reference_contact

BODIES = ("L_Shoulder", "L_Elbow", "R_Elbow", "L_Wrist", "L_Thumb1", "L_Knee", "R_Knee", "L_Hip", "Chest")
"""Bodies reported (SMPL-H joint names; a body carries the geom of the bone below its joint)."""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--clip", default="example")
    ap.add_argument("--example", action="append", default=[],
                    help="ExampleConfig field KEY=VALUE (a Python literal) for --clip example, repeatable")
    args = ap.parse_args()

    cfg = resolve("cpu", parse_overrides([]))
    seq = clip(args.clip, cfg, args.example)
    scene = build_scene(seq, cfg.scene)
    model, data = scene.model, mujoco.MjData(scene.model)
    ref = reference_states(seq, StateLayout.from_scene(scene))
    contact, _ = reference_contact(seq, seq.joint_positions())
    obj = model.body("object").id
    object_geoms = [g for g in range(model.ngeom) if model.geom_bodyid[g] == obj]
    held = np.flatnonzero(contact.all(axis=1))
    if held.size == 0:
        raise SystemExit(f"{args.clip}: the reference never has both hands in contact")
    fromto = np.zeros(6)
    dist = {b: np.empty(held.size) for b in BODIES}
    for i, t in enumerate(held):
        data.qpos[:] = ref.qpos[t]
        mujoco.mj_kinematics(model, data)
        for b in BODIES:
            geoms = [g for g in range(model.ngeom) if model.geom_bodyid[g] == model.body(b).id]
            dist[b][i] = min(mujoco.mj_geomDistance(model, data, g, o, 0.2, fromto) for g in geoms for o in object_geoms)
    print(f"{args.clip}: {held.size} frames with both hands in contact ({held[0]}-{held[-1]})")
    for b, d in dist.items():
        cm = 100.0 * d
        print(f"{b:10s} closest {cm.min():6.2f} cm at frame {held[int(np.argmin(cm))]}, "
              f"frames below 1.5 cm: {(cm < 1.5).sum()}, below 2.5 cm: {(cm < 2.5).sum()}")


if __name__ == "__main__":
    main()
