"""Friction creep in isolation: a box squeezed between two palms, no humanoid (docs/tracking.md).

Two palm boxes (the humanoid's palm size, 0.4 kg, on horizontal slide joints with damping) are
pushed against the sides of a free box by a constant inward force; the box's contact parameters
are the scene's (friction 0.9, object margin 1.5 cm, solref of the 13.7 kg example box) or a
variant. Prints how far the box slides down in one second, for a 1 kg and a 13.7 kg box.
Coulomb friction holds a box whenever 2 x 0.9 x force exceeds its weight; MuJoCo's soft friction
lets it creep.

    python bench/grip_minimal.py
    python bench/grip_minimal.py --timestep 0.008333333333333333
"""

from __future__ import annotations

import argparse

import mujoco

VARIANTS = {
    "scene (pyramidal cone, impratio 1, margin 1.5 cm, solref 0.0556 / 0.6)":
        dict(margin=0.015, timeconst=0.0556, dampratio=0.6, cone="pyramidal", impratio=1.0, noslip=0),
    "object margin 0": dict(margin=0.0, timeconst=0.0556, dampratio=0.6, cone="pyramidal", impratio=1.0, noslip=0),
    "solref 0.0333 / 1 (stiffest stable at 1/60 s)":
        dict(margin=0.015, timeconst=0.0333, dampratio=1.0, cone="pyramidal", impratio=1.0, noslip=0),
    "elliptic cone, impratio 10": dict(margin=0.015, timeconst=0.0556, dampratio=0.6, cone="elliptic",
                                       impratio=10.0, noslip=0),
    "noslip_iterations 10": dict(margin=0.015, timeconst=0.0556, dampratio=0.6, cone="pyramidal", impratio=1.0,
                                 noslip=10),
}


def scene_xml(timestep: float, mass: float, margin: float, timeconst: float, dampratio: float, cone: str,
              impratio: float, noslip: int) -> str:
    palm = 'type="box" size="0.041 0.019 0.056" mass="0.4" friction="0.9 0.005 0.0001" priority="1"'
    return f"""
<mujoco>
  <option timestep="{timestep}" integrator="implicitfast" iterations="4" cone="{cone}" impratio="{impratio}"
          noslip_iterations="{noslip}"/>
  <worldbody>
    <body name="box" pos="0 0 1"><freejoint/>
      <geom type="box" size="0.12 0.15 0.19" mass="{mass}" friction="0.9 0.005 0.0001" margin="{margin}"
            solref="{timeconst} {dampratio}" priority="2"/>
    </body>
    <body name="L" pos="0 0.175 1.06"><joint name="L" type="slide" axis="0 1 0" damping="30"/><geom {palm}/></body>
    <body name="R" pos="0 -0.175 1.06"><joint name="R" type="slide" axis="0 1 0" damping="30"/><geom {palm}/></body>
  </worldbody>
</mujoco>"""


def slide_cm(timestep: float, mass: float, force: float, seconds: float, **variant) -> float:
    """How far the box slides down in ``seconds`` with ``force`` N on each palm (cm)."""
    model = mujoco.MjModel.from_xml_string(scene_xml(timestep, mass, **variant))
    data = mujoco.MjData(model)
    left, right = (model.jnt_dofadr[model.joint(n).id] for n in ("L", "R"))
    for _ in range(int(round(seconds / timestep))):
        data.qfrc_applied[left], data.qfrc_applied[right] = -force, force
        mujoco.mj_step(model, data)
    return 100.0 * (1.0 - float(data.qpos[2]))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--timestep", type=float, default=1.0 / 60.0)
    ap.add_argument("--seconds", type=float, default=1.0)
    args = ap.parse_args()
    print(f"timestep {args.timestep:.5f} s; box slide in {args.seconds} s, cm")
    print("| variant | 1 kg, 30 N | 1 kg, 100 N | 13.7 kg, 100 N | 13.7 kg, 150 N |")
    print("|---|---:|---:|---:|---:|")
    for name, variant in VARIANTS.items():
        cells = [slide_cm(args.timestep, mass, force, args.seconds, **variant)
                 for mass, force in ((1.0, 30.0), (1.0, 100.0), (13.7, 100.0), (13.7, 150.0))]
        print(f"| {name} | " + " | ".join(f"{c:.2f}" for c in cells) + " |")


if __name__ == "__main__":
    main()
