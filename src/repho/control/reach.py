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
from repho.control.hand_space import arm_hinges, palm_to_hinges
from repho.control.load import WRISTS
from repho.sim.state import STATE_SPEC, StateLayout

SEARCH_RADIUS = 0.5
"""Metres: object geoms farther from a palm than this are not looked at (a hand labelled in
contact half a metre from the object is not reached for)."""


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
    wrists = [model.body(name).id for name in WRISTS]
    palms = [[g for g in range(model.ngeom) if model.geom_bodyid[g] == w] for w in wrists]
    objects = [g for g in range(model.ngeom) if model.geom_group[g] == OBJECT_GEOM_GROUP]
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
    wrists = [model.body(name).id for name in WRISTS]
    for t in np.flatnonzero(np.abs(shift).sum(axis=(1, 2)) > 1e-6):
        mujoco.mj_setState(model, data, states[t], STATE_SPEC)
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        for h in (0, 1):
            if np.any(shift[t, h]):
                point = points[t, h] if contact[t, h] else data.xipos[wrists[h]]
                out[t] += _hinge_offsets(model, data, dofs, wrists[h], h, shift[t, h], point)
    return out


def _hinge_offsets(model: mujoco.MjModel, data: mujoco.MjData, dofs: np.ndarray, wrist: int, hand: int,
                   shift: np.ndarray, point: np.ndarray) -> np.ndarray:
    """(153,) arm-hinge offsets moving ``point`` (on body ``wrist``) by ``shift`` at the pose ``data``
    holds (``mj_kinematics`` and ``mj_comPos`` done)."""
    jac = np.zeros((3, model.nv))
    mujoco.mj_jac(model, data, jac, None, point, wrist)
    return shift @ palm_to_hinges(jac, arm_hinges(hand), dofs)


class EliteReach:
    """The reach offsets of simulated states against their own object (``reach_closed_loop``)."""

    def __init__(self, model: mujoco.MjModel, layout: StateLayout, gap: float, max_shift: float) -> None:
        """``gap``, ``max_shift``: as :func:`reach_offsets`'s."""
        self.model, self.gap, self.max_shift = model, float(gap), float(max_shift)
        self.dofs = np.asarray(layout.hinge_dof).reshape(-1)
        self.wrists = [model.body(name).id for name in WRISTS]
        self.palms = [[g for g in range(model.ngeom) if model.geom_bodyid[g] == w] for w in self.wrists]
        self.objects = [g for g in range(model.ngeom) if model.geom_group[g] == OBJECT_GEOM_GROUP]
        self.data = mujoco.MjData(model)

    def offsets(self, states: np.ndarray, holds: np.ndarray) -> np.ndarray:
        """(n, 153) offsets moving each palm that ``holds`` (2,) bool (left, right) to signed
        distance ``gap`` from the object of each of ``states`` (n, S), at most ``max_shift``; zero
        for a hand that does not hold or has no object geom within :data:`SEARCH_RADIUS`. A
        function of the states alone (bit-identical for the same rows)."""
        out = np.zeros((states.shape[0], self.model.nu))
        holds = np.asarray(holds, dtype=bool)
        if not holds.any():
            return out
        model, data = self.model, self.data
        for i, state in enumerate(np.asarray(states, dtype=np.float64)):
            mujoco.mj_setState(model, data, state, STATE_SPEC)
            mujoco.mj_kinematics(model, data)
            mujoco.mj_comPos(model, data)
            for h in np.flatnonzero(holds):
                dist, direction, point = palm_gap(model, data, self.palms[h], self.objects)
                if dist < SEARCH_RADIUS:
                    move = palm_move(dist, direction, self.gap, self.max_shift)
                    out[i] += _hinge_offsets(model, data, self.dofs, self.wrists[h], h, move, point)
        return out
