"""Feed-forward for a two-handed grip: PD-target offsets that press the palms against the object.

A PD controller told to put the palms on the object's faces presses them only as hard as its
position error: where the reference puts the palms at the surface, that is a few newtons, and a box
held between two palms needs the friction of tens of newtons of normal force per palm to carry its
weight (``m g / (2 mu)``: 62 N per palm for the 11.4 kg example box at friction 0.9). Where the
reference has both hands in contact and the object lies between the palms, each palm is given a
force of ``force`` newtons along the grip line (the line through the two palm centres) towards the
other palm; the offsets that make the PD loop produce it at the reference pose are
``J_palm^T f / kp`` on each hinge, as :mod:`repho.control.load` does for the object's weight. Since
the palms push against each other through the object, the net force on the body is zero; where the
object is not there the palms move towards each other by what the arms' stiffness gives.

The grip line must pass through the object (a ray from each palm towards the other hits an object
geom before the other palm), so that a hand pair on one edge of a table, or two hands on one side,
are not pulled together. docs/tracking.md, "The grip feed-forward", has the measurements.
"""

from __future__ import annotations

import mujoco
import numpy as np

from repho.assets.scene import OBJECT_GEOM_GROUP
from repho.control.load import WRISTS, hinge_kp
from repho.sim.state import STATE_SPEC, StateLayout


def object_between(model: mujoco.MjModel, data: mujoco.MjData, a: np.ndarray, b: np.ndarray) -> bool:
    """Whether the segment from point ``a`` to point ``b`` passes through an object geom, seen from
    both ends (a ray from each end towards the other hits the object before reaching the other end).

    ``data`` must hold the kinematics of the state to test (``mj_kinematics``)."""
    line = np.asarray(b, dtype=np.float64) - np.asarray(a, dtype=np.float64)
    length = float(np.linalg.norm(line))
    if length < 1e-9:
        return False
    groups = np.zeros(6, dtype=np.uint8)
    groups[OBJECT_GEOM_GROUP] = 1
    geom = np.zeros(1, dtype=np.int32)
    for start, direction in ((a, line / length), (b, -line / length)):
        hit = mujoco.mj_ray(model, data, np.asarray(start, dtype=np.float64), direction, groups, 0, -1, geom)
        if hit < 0 or hit > length:
            return False
    return True


def palm_points(model: mujoco.MjModel, data: mujoco.MjData, state: np.ndarray, wrists: list[int]) -> list[np.ndarray]:
    """The (3,) world centre of each wrist body in ``wrists`` (the palms) at ``state``; leaves
    ``data`` holding that state's kinematics (for Jacobians and rays at it)."""
    mujoco.mj_setState(model, data, state, STATE_SPEC)
    mujoco.mj_kinematics(model, data)
    mujoco.mj_comPos(model, data)
    return [data.xipos[w].copy() for w in wrists]


def grip_offsets(model: mujoco.MjModel, layout: StateLayout, states: np.ndarray, contact: np.ndarray,
                 force: float) -> tuple[np.ndarray, np.ndarray]:
    """(T, 153) PD-target offsets squeezing the object between the palms, and (T,) bool the frames
    where they apply.

    Args:
        model: the scene's compiled model.
        layout: its state layout.
        states: (T, S) reference states (forward time).
        contact: (T, 2) bool reference hand contact (left, right).
        force: newtons per palm along the grip line (0: none).
    """
    t_all = states.shape[0]
    out = np.zeros((t_all, model.nu))
    gripped = np.zeros(t_all, dtype=bool)
    if force <= 0:
        return out, gripped
    kp = hinge_kp(model)
    dofs = np.asarray(layout.hinge_dof).reshape(-1)
    data = mujoco.MjData(model)
    jac = np.zeros((3, model.nv))
    wrists = [model.body(name).id for name in WRISTS]
    for t in np.flatnonzero(np.asarray(contact).all(axis=1)):
        palms = palm_points(model, data, states[t], wrists)
        if not object_between(model, data, palms[0], palms[1]):
            continue
        gripped[t] = True
        tau = np.zeros(model.nv)
        for h, other in ((0, 1), (1, 0)):
            line = palms[other] - palms[h]
            mujoco.mj_jac(model, data, jac, None, palms[h], wrists[h])
            tau += jac.T @ (force * line / np.linalg.norm(line))
        out[t] = tau[dofs] / kp
    return out, gripped
