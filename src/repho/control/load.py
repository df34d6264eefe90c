"""Feed-forward for a held object's load: PD-target offsets that let the arms carry it.

A PD controller holds a pose only up to the torque its error produces, so an arm told to stay at
the reference angles sags under a box until ``kp * error`` equals the box's load. Where the
reference has both (or one) hands in contact, the load the hands must carry is the object's weight
plus what accelerates it along the reference, ``f = m (a_ref + g)`` (up to what the ground carries:
none when the object is off the ground, so this is applied only while it is lifted). Shared
equally by the hands in contact and applied at the wrists, it needs joint torques
``tau = J_wrist^T f_hand`` (the wrist point Jacobian at the reference pose); the offset that makes
the PD loop produce them at the reference pose is ``tau / kp`` on each hinge. Offsets are computed
once per frame of the reference, for each direction, and added to every candidate's PD targets.
"""

from __future__ import annotations

import mujoco
import numpy as np

from repho.sim.state import STATE_SPEC, StateLayout

GRAVITY = 9.81
"""m/s^2."""
WRISTS = ("L_Wrist", "R_Wrist")
"""Bodies where the hands' load is applied."""


def hinge_kp(model: mujoco.MjModel) -> np.ndarray:
    """(153,) proportional gain of each ``<position>`` actuator (actuator order)."""
    return np.asarray(model.actuator_gainprm[:, 0], dtype=np.float64).copy()


def load_offsets(model: mujoco.MjModel, layout: StateLayout, states: np.ndarray, contact: np.ndarray,
                 object_pos: np.ndarray, fps: float, lift_height: float) -> np.ndarray:
    """(T, 153) PD-target offsets carrying the object where the reference holds it.

    Args:
        model: the scene's compiled model.
        layout: its state layout.
        states: (T, S) reference states (forward time).
        contact: (T, 2) bool reference hand contact (left, right).
        object_pos: (T, 3) reference object positions (forward time; the acceleration is the
            same in both directions, as a second derivative).
        fps: frame rate.
        lift_height: metres; the object counts as lifted (carried by the hands alone) where its
            reference position is this much above its lowest reference position.
    """
    t_all = states.shape[0]
    out = np.zeros((t_all, model.nu))
    mass = float(model.body_subtreemass[model.body("object").id])
    acc = np.gradient(np.gradient(object_pos, 1.0 / fps, axis=0), 1.0 / fps, axis=0) if t_all > 2 \
        else np.zeros_like(object_pos)
    lifted = object_pos[:, 2] > object_pos[:, 2].min() + lift_height
    kp = hinge_kp(model)
    dofs = np.asarray(layout.hinge_dof).reshape(-1)
    data = mujoco.MjData(model)
    jac = np.zeros((3, model.nv))
    wrists = [model.body(name).id for name in WRISTS]
    for t in range(t_all):
        hands = np.flatnonzero(contact[t])
        if hands.size == 0 or not lifted[t]:
            continue
        mujoco.mj_setState(model, data, states[t], STATE_SPEC)
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        force = mass * (acc[t] + np.array([0.0, 0.0, GRAVITY])) / hands.size
        tau = np.zeros(model.nv)
        for h in hands:
            mujoco.mj_jacBody(model, data, jac, None, wrists[h])
            tau += jac.T @ force
        out[t] = tau[dofs] / kp
    return out

