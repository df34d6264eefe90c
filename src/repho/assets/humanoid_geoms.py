"""Collision geoms of the humanoid, sized from the skeleton's bone lengths.

Each body j carries its geoms in its own frame, which in the rest pose is aligned with the world
(z up, x forward, y left). Rules (proportions follow the source humanoids of the PHC / InterMimic
lineage, e.g. InterMimic's omomo humanoid, so the default skeleton gets similar shapes):

- limbs (thighs, shanks, collars, upper arms, forearms, neck, trunk): a capsule along the bone to the
  child joint whose end caps stop at the two joints; radius = a fraction of the bone length (limbs)
  or of the shoulder width W (trunk, neck, collars). A bone shorter than twice its radius becomes a
  sphere at its middle.
- pelvis: a sphere of radius 1.4 x half the hip width; head: a sphere of radius 0.33 W raised 0.3
  radius above the head joint.
- feet: a box from the heel to the toe joint whose sole is at the toe joint's height (so
  :func:`repho.data.default_skeleton.standing_pelvis_height` puts the soles on the ground); toes: a
  box ahead of the toe joint from the sole up.
- hands: a palm box spanning the wrist and the four finger bases; finger capsules along each
  phalanx, the distal one reaching 0.8 of the middle phalanx length beyond its joint.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from repho.data.skeleton import JOINT_NAMES, NUM_JOINTS, PARENTS

_IDX = {n: i for i, n in enumerate(JOINT_NAMES)}

LIMB_RADIUS = {
    "Hip": 0.15, "Knee": 0.135, "Shoulder": 0.18, "Elbow": 0.17,
}
"""Capsule radius as a fraction of the bone length, per limb joint (name without side)."""
TRUNK_RADIUS = {
    "Torso": 0.26, "Spine": 0.23, "Chest": 0.34, "Neck": 0.14, "Thorax": 0.17,
}
"""Capsule radius as a fraction of the shoulder width W, per trunk joint (name without side)."""
HEAD_RADIUS = 0.33
"""Head sphere radius as a fraction of W."""
PELVIS_RADIUS = 1.4
"""Pelvis sphere radius as a multiple of half the hip width."""
FINGER_RADIUS = 0.14
"""Proximal phalanx radius as a fraction of the palm width (index base to pinky base)."""
PHALANX_SCALE = (1.0, 0.85, 0.75)
"""Radius of phalanx 1, 2, 3 relative to the proximal one."""
THUMB_SCALE = 1.25
"""Thumb radius relative to the other fingers."""
DISTAL_LENGTH = 0.8
"""Distal phalanx length relative to the middle phalanx (the skeleton has no fingertip joint)."""
FOOT_HALF_WIDTH = 0.4
"""Foot box half width as a fraction of the ankle-to-toe forward distance."""
HEEL = 0.4
"""Heel length behind the ankle as a fraction of the ankle-to-toe forward distance."""
TOE_LENGTH = 0.45
"""Toe box length as a fraction of the ankle-to-toe forward distance."""
TOE_HEIGHT = 0.4
"""Toe box height as a fraction of the ankle height above the sole."""
PALM_HALF_THICKNESS = 1.0
"""Palm box half thickness as a multiple of the proximal finger radius."""

FINGER_BASES = ("Index1", "Middle1", "Pinky1", "Ring1")
"""Finger joints (besides the thumb) whose bases bound the palm box."""


@dataclass(frozen=True)
class GeomSpec:
    """One geom in its body's frame."""

    type: str
    """``capsule``, ``sphere`` or ``box``."""
    size: tuple[float, ...]
    """MuJoCo size: (radius,) for capsules given by fromto and spheres, half extents for boxes."""
    pos: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Centre (spheres, boxes)."""
    fromto: tuple[float, ...] | None = None
    """Capsule end points (x1 y1 z1 x2 y2 z2)."""
    group: str = ""
    """Density group of :class:`repho.assets.config.SegmentDensities`."""


def _kind(name: str) -> str:
    """Joint name without side and phalanx number: ``L_Index2`` -> ``Index``, ``R_Hip`` -> ``Hip``."""
    base = name.split("_", 1)[-1]
    return base.rstrip("123")


def _children() -> dict[int, list[int]]:
    out: dict[int, list[int]] = {j: [] for j in range(NUM_JOINTS)}
    for j, p in enumerate(PARENTS):
        if p >= 0:
            out[p].append(j)
    return out


def _rest_positions(offsets: np.ndarray) -> np.ndarray:
    pos = np.zeros((NUM_JOINTS, 3))
    for j in range(1, NUM_JOINTS):
        pos[j] = pos[PARENTS[j]] + offsets[j]
    return pos


def bone_capsule(vec: np.ndarray, radius: float, group: str) -> GeomSpec:
    """Capsule from the body origin along ``vec`` with end caps stopping at both ends.

    A bone shorter than ``2 radius`` gives a sphere of that radius at its middle.
    """
    length = float(np.linalg.norm(vec))
    if length <= 2.0 * radius:
        return GeomSpec("sphere", (radius,), pos=tuple(0.5 * vec), group=group)
    s = radius / length
    a, b = s * vec, (1.0 - s) * vec
    return GeomSpec("capsule", (radius,), fromto=tuple(np.concatenate([a, b])), group=group)


def _box(lo: np.ndarray, hi: np.ndarray, group: str) -> GeomSpec:
    return GeomSpec("box", tuple(0.5 * (hi - lo)), pos=tuple(0.5 * (hi + lo)), group=group)


def shoulder_width(offsets: np.ndarray) -> float:
    """Distance between the two shoulder joints in the rest pose, m."""
    pos = _rest_positions(offsets)
    return float(np.linalg.norm(pos[_IDX["L_Shoulder"]] - pos[_IDX["R_Shoulder"]]))


def palm_width(offsets: np.ndarray, side: str) -> float:
    """Spread of the four finger bases of one hand, m (the largest base-to-base distance)."""
    bases = np.array([offsets[_IDX[f"{side}_{f}"]] for f in FINGER_BASES])
    diff = bases[:, None] - bases[None]
    return float(np.linalg.norm(diff, axis=-1).max())


def finger_radius(offsets: np.ndarray, joint: int) -> float:
    """Capsule radius of a finger joint's phalanx."""
    name = JOINT_NAMES[joint]
    side, rest = name.split("_", 1)
    r = FINGER_RADIUS * palm_width(offsets, side) * PHALANX_SCALE[int(rest[-1]) - 1]
    return r * THUMB_SCALE if rest.startswith("Thumb") else r


def body_geoms(offsets: np.ndarray, joint: int) -> list[GeomSpec]:
    """Geoms of SMPL-H joint ``joint``'s body, in its frame, from the skeleton ``offsets`` (52, 3)."""
    name = JOINT_NAMES[joint]
    kind = _kind(name)
    kids = _children()[joint]
    width = shoulder_width(offsets)
    if joint == 0:
        half_hip = 0.5 * float(np.linalg.norm(offsets[_IDX["L_Hip"]] - offsets[_IDX["R_Hip"]]))
        return [GeomSpec("sphere", (PELVIS_RADIUS * half_hip,), group="pelvis")]
    if kind in LIMB_RADIUS:
        vec = offsets[kids[0]]
        group = "thighs" if kind == "Hip" else "shanks" if kind == "Knee" else "arms"
        return [bone_capsule(vec, LIMB_RADIUS[kind] * float(np.linalg.norm(vec)), group)]
    if kind in TRUNK_RADIUS:
        child = {"Torso": "Spine", "Spine": "Chest", "Chest": "Neck", "Neck": "Head"}.get(kind)
        target = child if child else name.replace("Thorax", "Shoulder")
        group = {"Neck": "head", "Thorax": "arms"}.get(kind, "trunk")
        return [bone_capsule(offsets[_IDX[target]], TRUNK_RADIUS[kind] * width, group)]
    if kind == "Head":
        r = HEAD_RADIUS * width
        return [GeomSpec("sphere", (r,), pos=(0.0, 0.0, 0.3 * r), group="head")]
    if kind == "Ankle":
        toe = offsets[kids[0]]
        fwd = float(toe[0])
        lo = np.array([-HEEL * fwd, toe[1] / 2 - FOOT_HALF_WIDTH * fwd, toe[2]])
        hi = np.array([fwd, toe[1] / 2 + FOOT_HALF_WIDTH * fwd, 0.0])
        return [_box(lo, hi, "feet")]
    if kind == "Toe":
        ankle_to_toe = offsets[joint]
        fwd = float(ankle_to_toe[0])
        height = TOE_HEIGHT * float(-ankle_to_toe[2])
        lo = np.array([0.0, -FOOT_HALF_WIDTH * fwd, 0.0])
        hi = np.array([TOE_LENGTH * fwd, FOOT_HALF_WIDTH * fwd, height])
        return [_box(lo, hi, "feet")]
    if kind == "Wrist":
        side = name[0]
        bases = np.array([offsets[_IDX[f"{side}_{f}"]] for f in FINGER_BASES])
        r = finger_radius(offsets, _IDX[f"{side}_Index1"])
        pts = np.vstack([np.zeros(3), bases])
        # T-pose rest convention: the arm runs along y, so the palm spans y from the wrist to the
        # finger bases, x across the bases (+- a finger radius), z a palm thickness.
        pad = np.array([r, 0.0, PALM_HALF_THICKNESS * r])
        return [_box(pts.min(0) - pad, pts.max(0) + pad, "hands")]
    r = finger_radius(offsets, joint)
    vec = offsets[kids[0]] if kids else DISTAL_LENGTH * offsets[joint]
    return [bone_capsule(vec, r, "hands")]


def geom_extent_points(offsets: np.ndarray, joint: int) -> np.ndarray:
    """(n, 3) points in the body frame bounding the geoms of ``joint`` (for sizing sensor sites)."""
    pts = []
    for g in body_geoms(offsets, joint):
        if g.type == "capsule":
            ends = np.array(g.fromto).reshape(2, 3)
            pts += list(ends + g.size[0]) + list(ends - g.size[0])
        elif g.type == "sphere":
            c = np.array(g.pos)
            pts += [c + g.size[0], c - g.size[0]]
        else:
            c, h = np.array(g.pos), np.array(g.size)
            pts += [c + h, c - h]
    return np.array(pts)
