"""Offsets sampled in the hands' task space: wrist displacements where the reference holds the object.

The joint-space offsets of :mod:`repho.control.offsets` move each hand in a random direction, and
the two hands independently, so "both palms a little further into the object" (a firmer grip)
is a rare draw among 2 x 153 independent numbers. Where the reference has a hand in contact, this
module adds search directions in the space of the hands themselves (the issue's "sample in task
space where hands must hold"):

- per hand in contact, a world displacement of the hand (x, y, z), with standard deviation
  :attr:`repho.control.config.TrackerConfig.hand_sigma` metres;
- where both hands are in contact with the object between the palms (the grip line of
  :mod:`repho.control.grip` passes through it), a *squeeze*: both palms moved towards each other
  along the grip line by the same amount, standard deviation
  :attr:`repho.control.config.TrackerConfig.squeeze_sigma` metres (negative: apart).

A displacement ``dx`` of a palm becomes PD-target offsets of its arm's collar, shoulder and elbow
hinges by damped least squares on the palm's point Jacobian at the reference pose,
``dq = J^T (J J^T + damping^2 I)^-1 dx`` (the first-order map of the kinematics; under load the
PD loop's sag adds to it, which the search's own cost sees). The directions are computed once per
reference frame (forward time; the pose, not the velocity, sets them, so both directions share
them) and used at the frame of each offset knot.
"""

from __future__ import annotations

import mujoco
import numpy as np

from repho.control.grip import object_between, palm_points
from repho.control.load import WRISTS
from repho.data.skeleton import JOINT_NAMES
from repho.sim.state import StateLayout

ARM_JOINTS = (("L_Thorax", "L_Shoulder", "L_Elbow"), ("R_Thorax", "R_Shoulder", "R_Elbow"))
"""SMPL-H joints whose hinges move each palm (left, right: collar, shoulder, elbow); the wrists keep
the hand's orientation."""
DAMPING = 0.05
"""Metres: the damped least squares' regulariser (a singular arm gives offsets of at most about
``1 / (2 DAMPING)`` rad per metre asked for, instead of diverging)."""
DIRECTIONS = 7
"""Task-space directions per frame: left hand x, y, z; right hand x, y, z; the squeeze."""


def arm_hinges(hand: int) -> np.ndarray:
    """(9,) actuator indices (SMPL-H joint 1..51 x (x, y, z)) of one arm's collar, shoulder and
    elbow hinges; ``hand`` 0 left, 1 right."""
    joints = [JOINT_NAMES.index(name) for name in ARM_JOINTS[hand]]
    return np.array([(j - 1) * 3 + a for j in joints for a in range(3)])


def palm_to_hinges(jac: np.ndarray, hinges: np.ndarray, dofs: np.ndarray, damping: float = DAMPING) -> np.ndarray:
    """(3, 153) hinge offsets per metre of palm displacement along world x, y, z.

    ``jac`` (3, nv) the palm point's Jacobian; ``hinges`` the actuator indices allowed to move and
    ``dofs`` (153,) the dof of each actuator. Row a is ``J_a^T (J_a J_a^T + damping^2 I)^-1 e_a``
    with ``J_a`` the Jacobian's columns of those hinges (zero elsewhere)."""
    j = jac[:, dofs[hinges]]
    solve = j.T @ np.linalg.inv(j @ j.T + damping ** 2 * np.eye(3))
    out = np.zeros((3, dofs.shape[0]))
    out[:, hinges] = solve.T
    return out


def hand_directions(model: mujoco.MjModel, layout: StateLayout, states: np.ndarray,
                    contact: np.ndarray) -> np.ndarray:
    """(T, 7, 153) hinge offsets per metre of each task-space direction at each reference frame.

    Args:
        model: the scene's compiled model.
        layout: its state layout.
        states: (T, S) reference states (forward time).
        contact: (T, 2) bool reference hand contact (left, right).

    Directions 0-2 move the left palm along world x, y, z, 3-5 the right one, where that hand is in
    contact (zero rows elsewhere); direction 6 moves both palms 1 m towards each other along the
    grip line (each by 1 m), where both are in contact with the object between them."""
    t_all = states.shape[0]
    out = np.zeros((t_all, DIRECTIONS, model.nu))
    dofs = np.asarray(layout.hinge_dof).reshape(-1)
    hinges = [arm_hinges(0), arm_hinges(1)]
    data = mujoco.MjData(model)
    jac = np.zeros((3, model.nv))
    wrists = [model.body(name).id for name in WRISTS]
    for t in np.flatnonzero(np.asarray(contact).any(axis=1)):
        palms = palm_points(model, data, states[t], wrists)
        per_hand = []
        for h in (0, 1):
            mujoco.mj_jac(model, data, jac, None, palms[h], wrists[h])
            per_hand.append(palm_to_hinges(jac, hinges[h], dofs))
            if contact[t, h]:
                out[t, 3 * h: 3 * h + 3] = per_hand[h]
        if contact[t].all() and object_between(model, data, palms[0], palms[1]):
            line = palms[1] - palms[0]
            line /= np.linalg.norm(line)
            out[t, 6] = line @ per_hand[0] - line @ per_hand[1]
    return out


def direction_sigmas(hand_sigma: float, squeeze_sigma: float) -> np.ndarray:
    """(7,) standard deviation (metres) of each direction of :func:`hand_directions`."""
    return np.array([hand_sigma] * 6 + [squeeze_sigma], dtype=np.float64)


def knot_frames(frame: int, direction: int, knots: int, horizon: int, num_frames: int) -> np.ndarray:
    """(K,) reference frame (forward time) of each offset knot of a window starting at ``frame``:
    knot i sits at step ``i (H - 1) / (K - 1)``, and step k reaches frame ``frame + direction (k + 1)``
    (:func:`repho.control.offsets.interpolation_matrix`)."""
    steps = np.zeros(1) if knots == 1 else np.linspace(0.0, horizon - 1.0, knots)
    frames = frame + direction * (np.round(steps).astype(int) + 1)
    return np.clip(frames, 0, num_frames - 1)


def sample_task_offsets(rng: np.random.Generator, directions: np.ndarray, sigma: np.ndarray,
                        n: int) -> np.ndarray:
    """(n, K, 153) knot offsets of n candidates: a standard normal draw per (candidate, knot,
    direction) times ``sigma`` (7,) along ``directions`` (K, 7, 153), the directions at each knot's
    frame."""
    z = rng.standard_normal((n, directions.shape[0], directions.shape[1])) * sigma
    return np.einsum("nkm,kmj->nkj", z, directions)
