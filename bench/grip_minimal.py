"""Friction creep in isolation: a box squeezed between two palms, no humanoid (docs/tracking.md).

Two palm boxes (the humanoid's palm size, 0.4 kg, on horizontal slide joints with damping) are
pushed against the sides of a free box by a constant inward force; the box's contact parameters
are the scene's (friction 0.9, object margin 1.5 cm, solref of the 13.7 kg example box) or a
variant. Prints how far the box slides down in one second, for a 1 kg and a 13.7 kg box, and how
far it turns (about the palm-to-palm line, where the palms sit off its centre: ``--back``, the
palms' centre behind the box centre, m; they sit 6 cm above it). Coulomb friction holds a box
whenever 2 x 0.9 x force exceeds its weight; MuJoCo's soft friction lets it creep.

    python bench/grip_minimal.py
    python bench/grip_minimal.py --timestep 0.008333333333333333
    python bench/grip_minimal.py --back 0.05
    python bench/grip_minimal.py --back 0.05 --solimp "0.99 0.999 0.001"
    python bench/grip_minimal.py --back 0.05 --wrist
"""

from __future__ import annotations

import argparse

import mujoco
import numpy as np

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


WRIST_HANG = 0.06
"""With ``--wrist``: the palm's centre hangs this far below its three wrist hinges, m."""


def _side(name: str, y: float, back: float, wrist: bool) -> str:
    """One palm on its slide carrier; with ``wrist`` hung on three PD hinges (the scene's wrist gains)."""
    palm = '<geom type="box" size="0.041 0.019 0.056" mass="0.4" friction="0.9 0.005 0.0001" priority="1"/>'
    slide = f'<joint name="{name}" type="slide" axis="0 1 0" damping="30"/>'
    if not wrist:
        return f'<body name="{name}" pos="{-back} {y} 1.06">{slide}{palm}</body>'
    hinges = "".join(f'<joint name="{name}_{a}" type="hinge" axis="{axis}" armature="0.02"/>'
                     for a, axis in (("x", "1 0 0"), ("y", "0 1 0"), ("z", "0 0 1")))
    return (f'<body name="{name}" pos="{-back} {y} {1.06 + WRIST_HANG}">{slide}'
            '<geom type="sphere" size="0.01" mass="0.5" contype="0" conaffinity="0"/>'
            f'<body name="{name}_hand">{hinges}<body pos="0 0 {-WRIST_HANG}">{palm}</body></body></body>')


def scene_xml(timestep: float, mass: float, back: float, solimp: str, wrist: bool, margin: float, timeconst: float,
              dampratio: float, cone: str, impratio: float, noslip: int) -> str:
    actuators = "".join(f'<position joint="{n}_{a}" kp="300" kv="30"/>' for n in "LR" for a in "xyz") if wrist else ""
    return f"""
<mujoco>
  <option timestep="{timestep}" integrator="implicitfast" iterations="4" cone="{cone}" impratio="{impratio}"
          noslip_iterations="{noslip}"/>
  <worldbody>
    <body name="box" pos="0 0 1"><freejoint/>
      <geom type="box" size="0.12 0.15 0.19" mass="{mass}" friction="0.9 0.005 0.0001" margin="{margin}"
            solref="{timeconst} {dampratio}" solimp="{solimp}" priority="2"/>
    </body>
    {_side("L", 0.175, back, wrist)}
    {_side("R", -0.175, back, wrist)}
  </worldbody>
  <actuator>{actuators}</actuator>
</mujoco>"""


def slide_cm(timestep: float, mass: float, force: float, seconds: float, back: float, solimp: str, wrist: bool,
             **variant) -> tuple[float, float]:
    """How far the box slides down (cm) and turns (deg) in ``seconds`` with ``force`` N on each palm."""
    model = mujoco.MjModel.from_xml_string(scene_xml(timestep, mass, back, solimp, wrist, **variant))
    data = mujoco.MjData(model)
    left, right = (model.jnt_dofadr[model.joint(n).id] for n in ("L", "R"))
    for _ in range(int(round(seconds / timestep))):
        data.qfrc_applied[left], data.qfrc_applied[right] = -force, force
        mujoco.mj_step(model, data)
    turn = np.zeros(3)
    mujoco.mju_subQuat(turn, data.qpos[3:7], np.array([1.0, 0.0, 0.0, 0.0]))
    return 100.0 * (1.0 - float(data.qpos[2])), float(np.degrees(np.linalg.norm(turn)))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--timestep", type=float, default=1.0 / 60.0)
    ap.add_argument("--seconds", type=float, default=1.0)
    ap.add_argument("--back", type=float, default=0.0, help="palm centres behind the box centre, m")
    ap.add_argument("--solimp", default="0.9 0.95 0.001", help="the box geom's solimp (MuJoCo's default)")
    ap.add_argument("--wrist", action="store_true", help="hang each palm on three PD wrist hinges (kp 300, kv 30)")
    args = ap.parse_args()
    print(f"timestep {args.timestep:.5f} s; palms {args.back} m behind, 0.06 m above the box centre; box solimp "
          f"{args.solimp}; wrist hinges {args.wrist}; box slide cm / turn deg in {args.seconds} s")
    loads = ((1.0, 30.0), (1.0, 100.0), (13.7, 100.0), (13.7, 150.0), (13.7, 200.0))
    print("| variant | " + " | ".join(f"{m} kg, {f:.0f} N" for m, f in loads) + " |")
    print("|---|" + "---:|" * len(loads))
    for name, variant in VARIANTS.items():
        cells = [slide_cm(args.timestep, mass, force, args.seconds, args.back, args.solimp, args.wrist, **variant)
                 for mass, force in loads]
        print(f"| {name} | " + " | ".join(f"{c:.2f} / {t:.0f}" for c, t in cells) + " |")


if __name__ == "__main__":
    main()
