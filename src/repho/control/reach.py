"""Feed-forward that puts each holding palm on the object's surface where the reference says it holds.

A monocular reconstruction places the hands a few centimetres off the object or inside it (the
noise model's smooth human-object offset, docs/noise.md term 6), while its contact labels say the
hand holds the object. The search follows the reference's arm angles, so its palms float where the
input's float, the hand-contact rule of S.6 (ii) fires, and the random offsets of the search
(2 cm per axis in the hands' task space, :mod:`repho.control.hand_space`) rarely cover a 5-10 cm
gap. Measured on the reference itself (``bench/palm_gaps.py``, docs/tracking.md "Reaching the
object's surface"): on the contact frames of the clean OMOMO clips the palm geom lies 2.4-3.3 cm
inside the object (the PD loop presses with that error), on their ``medium`` noisy versions from
9 cm inside to 10 cm off.

Where the reference has hand h in contact, the palm (the wrist body's own geoms) is moved along the
line to its nearest object geom so that its signed distance becomes ``gap``: with ``d`` the signed
distance and ``n`` the unit direction from the palm towards the object (``mj_geomDistance``'s
nearest points, ``to - from = d n`` whether apart or penetrating), the displacement is
``(d - gap) n``, at most ``max_shift`` long. The displacements are smoothed over frames (a Gaussian
of ``smoothing_frames``, zero where the hand does not hold, so a grasp's onset is a ramp and the
input's per-frame object jitter is not passed to the arms) and become collar, shoulder and elbow
PD-target offsets by the damped least squares of :func:`repho.control.hand_space.palm_to_hinges`
on the palm point's Jacobian at the reference pose.

That is open loop: the offsets are computed once, against the reference's object. With
``control.reach_closed_loop`` they are computed instead at every window, per elite, against the
object where that elite's own simulation put it (:class:`EliteReach`): the same displacement rule,
unsmoothed, on the elite's state, held over the window and added to every candidate that starts
from that elite.
"""

from __future__ import annotations

import mujoco
import numpy as np
from scipy.ndimage import gaussian_filter1d

from repho.assets.scene import OBJECT_GEOM_GROUP
from repho.control.grip import palm_points
from repho.control.hand_space import arm_hinges, palm_to_hinges
from repho.control.load import WRISTS
from repho.sim.state import STATE_SPEC, StateLayout

SEARCH_RADIUS = 0.5
"""Metres: object geoms farther from a palm than this are not looked at (a hand labelled in
contact half a metre from the object is not reached for)."""


def reach_geoms(model: mujoco.MjModel) -> tuple[list[int], list[list[int]], list[int]]:
    """The wrist bodies (left, right), each wrist's own geoms (the palm) and the object's geoms."""
    wrists = [model.body(name).id for name in WRISTS]
    palms = [[g for g in range(model.ngeom) if model.geom_bodyid[g] == w] for w in wrists]
    objects = [g for g in range(model.ngeom) if model.geom_group[g] == OBJECT_GEOM_GROUP]
    return wrists, palms, objects


def palm_gap(model: mujoco.MjModel, data: mujoco.MjData, palm_geoms: list[int],
             object_geoms: list[int]) -> tuple[float, np.ndarray, np.ndarray]:
    """Signed distance (m; negative inside) of the nearest palm-geom / object-geom pair at the
    kinematics ``data`` holds, the unit direction from the palm towards the object, and the palm
    point of the pair. Distance ``SEARCH_RADIUS`` and a zero direction where none is in reach."""
    best, direction, point = SEARCH_RADIUS, np.zeros(3), np.zeros(3)
    fromto = np.zeros(6)
    for a in palm_geoms:
        for b in object_geoms:
            dist = mujoco.mj_geomDistance(model, data, a, b, SEARCH_RADIUS, fromto)
            if dist < best and abs(dist) > 1e-9:
                best, direction, point = dist, (fromto[3:] - fromto[:3]) / dist, fromto[:3].copy()
    return float(best), direction, point


def palm_move(dist: float, direction: np.ndarray, gap: float, max_shift: float) -> np.ndarray:
    """(3,) the displacement ``(dist - gap) direction`` that brings a palm at signed distance
    ``dist`` to ``gap``, shortened to ``max_shift`` metres."""
    move = (dist - gap) * np.asarray(direction, dtype=np.float64)
    length = float(np.linalg.norm(move))
    return move if length <= max_shift else move * (max_shift / length)


def palm_displacements(model: mujoco.MjModel, states: np.ndarray, contact: np.ndarray, gap: float,
                       max_shift: float) -> tuple[np.ndarray, np.ndarray]:
    """(T, 2, 3) world displacement of each palm that brings it to signed distance ``gap`` from the
    object where the reference has that hand in contact (zero elsewhere, and where no object geom
    is within :data:`SEARCH_RADIUS`), at most ``max_shift`` long, and (T, 2, 3) the palm points they
    apply at. Not smoothed."""
    t_all = states.shape[0]
    shift = np.zeros((t_all, 2, 3))
    points = np.zeros((t_all, 2, 3))
    data = mujoco.MjData(model)
    _, palms, objects = reach_geoms(model)
    for t in np.flatnonzero(np.asarray(contact).any(axis=1)):
        mujoco.mj_setState(model, data, states[t], STATE_SPEC)
        mujoco.mj_kinematics(model, data)
        for h in np.flatnonzero(contact[t]):
            dist, direction, point = palm_gap(model, data, palms[h], objects)
            if dist < SEARCH_RADIUS:
                shift[t, h], points[t, h] = palm_move(dist, direction, gap, max_shift), point
    return shift, points


def reach_offsets(model: mujoco.MjModel, layout: StateLayout, states: np.ndarray, contact: np.ndarray,
                  gap: float, max_shift: float, smoothing_frames: float) -> np.ndarray:
    """(T, 153) PD-target offsets moving each holding palm to signed distance ``gap`` from the object.

    Args:
        model: the scene's compiled model.
        layout: its state layout.
        states: (T, S) reference states (forward time).
        contact: (T, 2) bool reference hand contact (left, right).
        gap: metres, the palm's signed distance to aim for (negative: inside, i.e. pressing).
        max_shift: metres, the longest palm displacement asked for.
        smoothing_frames: standard deviation (frames) of the Gaussian over the displacements; 0 none.
    """
    shift, points = palm_displacements(model, states, contact, gap, max_shift)
    if smoothing_frames > 0 and shift.shape[0] > 1:
        shift = gaussian_filter1d(shift, smoothing_frames, axis=0, mode="nearest")
    out = np.zeros((states.shape[0], model.nu))
    dofs = np.asarray(layout.hinge_dof).reshape(-1)
    data = mujoco.MjData(model)
    jac = np.zeros((3, model.nv))
    wrists, _, _ = reach_geoms(model)
    for t in np.flatnonzero(np.abs(shift).sum(axis=(1, 2)) > 1e-6):
        centres = palm_points(model, data, states[t], wrists)
        for h in (0, 1):
            if np.any(shift[t, h]):
                mujoco.mj_jac(model, data, jac, None, points[t, h] if contact[t, h] else centres[h], wrists[h])
                out[t] += shift[t, h] @ palm_to_hinges(jac, arm_hinges(h), dofs)
    return out


class EliteReach:
    """The reach offsets of simulated states against their own object (``reach_closed_loop``)."""

    def __init__(self, model: mujoco.MjModel, layout: StateLayout, gap: float, max_shift: float) -> None:
        """``gap``, ``max_shift``: as :func:`reach_offsets`'s."""
        self.model, self.layout, self.gap, self.max_shift = model, layout, float(gap), float(max_shift)

    def offsets(self, states: np.ndarray, holds: np.ndarray) -> np.ndarray:
        """(n, 153) offsets moving each palm that ``holds`` (2,) bool (left, right) to signed
        distance ``gap`` from the object of each of ``states`` (n, S): :func:`reach_offsets` of
        those states, each on its own (no smoothing). A function of the states alone."""
        states = np.asarray(states, dtype=np.float64)
        holds = np.broadcast_to(np.asarray(holds, dtype=bool), (states.shape[0], 2))
        return reach_offsets(self.model, self.layout, states, holds, self.gap, self.max_shift, 0.0)
