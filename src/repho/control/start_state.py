"""A start state made physically valid before anything tracks from it.

A reference frame turned into a simulator state (S.1) can put a foot 10 cm into the floor or float
the body above it, and the contact solver then launches the humanoid (seen on the noisy example:
root 0.82 -> 1.39 m in 7 frames); a noisy reconstruction can also put the object through the body,
and the solver then ejects the object in the first frames. :func:`valid_start_state`, in order:

1. moves the humanoid vertically so that its lowest geom touches the ground (lifting it out of the
   floor, or lowering a body that floats less than :data:`MAX_DROP` above it);
2. lifts the object out of the floor;
3. translates the object (rigidly, its orientation kept: the human pose is the reference the
   tracker must follow) out of the body, in steps. A step takes, for every human geom within
   :data:`NEAR` of the object, its nearest object geom's signed distance and normal
   (``mj_geomDistance`` and its fromto) and solves the linearised constraints
   ``distance + normal . t >= 0`` and the floor's in the least-squares sense, inside a trust
   radius of the deepest penetration (:func:`separating_translation`; hands weigh
   :data:`HAND_WEIGHT`); it moves the object by ``t`` and lifts it out of the floor again. The
   step is kept (:func:`kept`) when the weighted squared penetration falls and the geom it had to
   free (the deepest of the body's, else the deepest of the hands') comes out by at least
   :data:`PUSH_EFFICIENCY` of the step's length; else it is tried again with half the radius
   (:data:`RETRIES` times). Separation stops when no human geom penetrates by more than
   :data:`TOLERANCE`, when no step is kept, or after :data:`MAX_STEPS` steps. An object wedged
   between body parts (between the fingers of both hands, between an elbow and the floor) cannot
   leave by a translation: the step balances the penetrations or is not kept, and the remainder
   is reported; one that would only slide along the body (fingers over a box's edge) is not
   kept either.

Penetration is real geometric overlap (``mj_geomDistance`` < 0), not being inside the contact
margin: the object geoms' ``margin`` (Table S.1 object rest offset, 0.015 m) makes hands that touch
the object sit inside it legitimately, and a state without overlap is not changed.

Velocities are kept: the object's velocity is the reference's (finite differences of its poses,
which a constant translation does not change), zeroing it would stop an object the hands carry
while they move on, and a vertical shift of the humanoid changes none of its velocities.

A state this function returned comes back unchanged when passed again (a rollout cache keys on the
start state): every stage leaves alone what is within :data:`TOLERANCE`, and a separation that
stopped short stops at the same step again, since every step is a function of the state it starts
from. (Only a separation cut by :data:`MAX_STEPS` could go on in a second call; the measured clips
need at most 6 steps.)
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from repho.assets.scene import GROUND_GEOM, OBJECT_BODY
from repho.data.skeleton import JOINT_NAMES, LEFT_HAND, RIGHT_HAND
from repho.sim.state import STATE_SPEC, StateLayout

MAX_DROP = 0.05
"""Metres: a humanoid whose lowest point floats up to this high is lowered onto the ground (farther
up it is left alone: a jump or a sitting pose may really float)."""
TOLERANCE = 1e-4
"""Metres: a gap or penetration this small is left alone, so that a state this function returned
comes back unchanged (a rollout cache keys on the start state)."""
DIST_MAX = 1.0
"""Metres: the search radius of the geom distance queries to the ground."""
NEAR = 0.1
"""Metres: human geoms within this distance of the object are constraints of a separation step
(farther ones cannot be reached by a step of the size of the penetrations seen, 0-9 cm)."""
MAX_STEPS = 32
"""Separation steps at most (the measured clips need at most 6, docs/tracking.md)."""
HAND_WEIGHT = 0.1
"""Weight of a hand geom (wrist, finger) against a body geom's (1) in a separation step: a grasp
has 16 geoms per hand, often inside both sides of the object (3-5 cm on the clean box clip), and
would otherwise outweigh the elbow or torso the object must be pushed out of."""
FLOOR_WEIGHT = 1e3
"""Weight of the floor's constraint against a human geom's (1) in a separation step: the object
is pushed out of the body sideways or up rather than into the floor."""
REGULARISER = 1e-9
"""Weight of ``|t|^2`` in a separation step: a direction no constraint fixes is not moved along."""
ACTIVE_SET_ITERATIONS = 16
"""Active-set updates at most in one least-squares solve (3 unknowns; 2-3 are typical)."""
DAMPING_BISECTIONS = 40
"""Bisections of the log damping that brings a step onto its trust radius."""
PUSH_EFFICIENCY = 0.5
"""A step is kept only when the geom it had to free comes out by at least this fraction of the
step's length: the object is pushed out of the body, not slid along it. (On the box clips,
fingers inside a box that sits on the floor, or inside both its sides, make the least squares
slide the box along its faces, 8-15 % of each step coming off the deepest penetration: 20 cm in
32 steps, and 75 cm in one step without the trust radius; a push out of one geom scores 1.)"""
RETRIES = 2
"""Halvings of the trust radius after a step that was not kept, before separation stops."""


@dataclass(frozen=True)
class StartReport:
    """What :func:`valid_start_state` changed."""

    human_shift: float
    """Metres the humanoid was moved up (negative: down)."""
    object_shift: float
    """Metres the object was lifted out of the floor (all lifts, also those after separation steps)."""
    object_translation: tuple[float, float, float]
    """(3,) metres the object was moved in all (floor lifts and separation from the body), world."""
    human_object_penetration_before: float
    """Deepest human-object penetration of the state as given (metres, >= 0)."""
    human_object_penetration: float
    """Deepest human-object penetration left (metres, >= 0; above :data:`TOLERANCE` where the
    object is wedged, most often between the fingers of a grasp)."""
    body_object_penetration_before: float
    """The same as ``human_object_penetration_before`` without the hands (wrists and fingers)."""
    body_object_penetration: float
    """The same as ``human_object_penetration`` without the hands."""
    separation_steps: int
    """Separation steps kept."""

    @property
    def object_translation_norm(self) -> float:
        """Metres the object was moved."""
        return float(np.linalg.norm(self.object_translation))

    def to_json(self) -> dict:
        """For track.json (``start_state``; the keys are listed in docs/tracking.md, Outputs)."""
        return {"human_shift_m": round(self.human_shift, 5), "object_shift_m": round(self.object_shift, 5),
                "object_translation_m": [round(float(v), 5) for v in self.object_translation],
                "object_translation_norm_m": round(self.object_translation_norm, 5),
                "human_object_penetration_before_m": round(self.human_object_penetration_before, 5),
                "human_object_penetration_m": round(self.human_object_penetration, 5),
                "body_object_penetration_before_m": round(self.body_object_penetration_before, 5),
                "body_object_penetration_m": round(self.body_object_penetration, 5),
                "separation_steps": self.separation_steps}


@dataclass(frozen=True)
class Proximity:
    """The nearest object geom of every human geom within :data:`NEAR` of the object."""

    geom: np.ndarray
    """(n,) int the human geoms."""
    hand: np.ndarray
    """(n,) bool whether each is a hand geom (wrist or finger)."""
    distance: np.ndarray
    """(n,) signed distances (negative: penetration), metres."""
    normal: np.ndarray
    """(n, 3) unit vectors from the human geom to the object (moving the object by ``t`` changes
    a distance by ``normal . t`` to first order)."""

    @property
    def deepest(self) -> float:
        """Deepest penetration (metres, >= 0)."""
        return _depth(self.distance)

    @property
    def body_deepest(self) -> float:
        """Deepest penetration of a geom that is not a hand's (metres, >= 0)."""
        return _depth(self.distance[~self.hand])

    @property
    def weight(self) -> np.ndarray:
        """(n,) weight of each geom in a separation step: 1, a hand's :data:`HAND_WEIGHT`."""
        return np.where(self.hand, HAND_WEIGHT, 1.0)

    @property
    def energy(self) -> float:
        """Weighted summed squared penetration (m^2), what a separation step decreases."""
        return float(np.sum(self.weight * np.minimum(self.distance, 0.0) ** 2))

    def target(self) -> int:
        """The geom a separation step must push the object out of: the deepest of the body's when
        one penetrates by more than :data:`TOLERANCE`, else the deepest of the hands'."""
        pool = ~self.hand if self.body_deepest > TOLERANCE else np.ones(len(self.geom), dtype=bool)
        return int(self.geom[pool][np.argmin(self.distance[pool])])

    def depth_of(self, geom: int) -> float:
        """Penetration of ``geom`` (metres, >= 0; 0 when it is not near)."""
        return _depth(self.distance[self.geom == geom])


def _depth(distance: np.ndarray) -> float:
    """Deepest penetration among ``distance`` (metres, >= 0; 0 for none)."""
    return float(max(0.0, -distance.min())) if len(distance) else 0.0


def _min_distance(model: mujoco.MjModel, data: mujoco.MjData, geoms_a, geoms_b) -> float:
    """Smallest signed distance between any geom of ``geoms_a`` and any of ``geoms_b`` (<= DIST_MAX)."""
    fromto = np.zeros(6)
    best = DIST_MAX
    for a in geoms_a:
        for b in geoms_b:
            best = min(best, mujoco.mj_geomDistance(model, data, int(a), int(b), DIST_MAX, fromto))
    return float(best)


def hand_geoms(model: mujoco.MjModel) -> np.ndarray:
    """(ngeom,) bool: the geoms of the wrists and fingers (SMPL-H ``LEFT_HAND``, ``RIGHT_HAND``)."""
    bodies = [model.body(JOINT_NAMES[j]).id for j in LEFT_HAND + RIGHT_HAND]
    return np.isin(model.geom_bodyid, bodies)


def proximity(model: mujoco.MjModel, data: mujoco.MjData, human_geoms: np.ndarray, object_geoms: np.ndarray,
              hand: np.ndarray) -> Proximity:
    """Human-object :class:`Proximity` at ``data``'s kinematics (``mj_kinematics`` done); ``hand``:
    (ngeom,) bool, :func:`hand_geoms`. Pairs whose bounding spheres are farther apart than
    :data:`NEAR` are not queried; a pair touching exactly (no normal) is left out."""
    fromto = np.zeros(6)
    centre, rbound = data.geom_xpos, model.geom_rbound
    reach = (np.linalg.norm(centre[human_geoms, None] - centre[None, object_geoms], axis=-1)
             - rbound[human_geoms, None] - rbound[None, object_geoms]) < NEAR
    found, distances, normals = [], [], []
    for a, near_a in zip(human_geoms, reach):
        best, normal = NEAR, None
        for b in object_geoms[near_a]:
            dist = mujoco.mj_geomDistance(model, data, int(a), int(b), NEAR, fromto)
            # fromto runs from the human geom's witness point to the object's: along the
            # human -> object normal when apart, against it when they overlap
            direction = (fromto[3:] - fromto[:3]) / dist if dist != 0.0 else np.zeros(3)
            if dist < best and np.linalg.norm(direction) > 0.5:
                best, normal = dist, direction / np.linalg.norm(direction)
        if normal is not None:
            found.append(int(a))
            distances.append(best)
            normals.append(normal)
    geoms = np.array(found, dtype=np.int64)
    return Proximity(geoms, hand[geoms], np.array(distances, dtype=np.float64),
                     np.array(normals, dtype=np.float64).reshape(-1, 3))


def _least_squares(normals: np.ndarray, need: np.ndarray, weight: np.ndarray, damping: float) -> np.ndarray:
    """(3,) ``t`` minimising ``sum_i weight_i max(0, need_i - normals_i . t)^2 + damping |t|^2``
    (semi-smooth Newton on the active set). ``normals``: (n, 3); ``need``, ``weight``: (n,)."""
    t = np.zeros(3)
    active = need > 0.0
    for _ in range(ACTIVE_SET_ITERATIONS):
        w = weight * active
        t = np.linalg.solve((normals.T * w) @ normals + damping * np.eye(3), (normals.T * w) @ need)
        now = need - normals @ t > 0.0
        if np.array_equal(now, active):
            break
        active = now
    return t


def separating_translation(distance: np.ndarray, normal: np.ndarray, weight: np.ndarray, floor_gap: float,
                           radius: float) -> np.ndarray:
    """(3,) the object translation ``t``, ``|t| <= radius``, minimising the linearised weighted
    squared penetrations after the move, ``sum_i weight_i max(0, -distance_i - normal_i . t)^2``
    plus ``FLOOR_WEIGHT max(0, -floor_gap - t_z)^2``. ``distance``, ``weight``: (n,) metres, -;
    ``normal``: (n, 3) unit human -> object; ``floor_gap``: the object's height above the floor
    (m). Feasible constraints are met, opposing ones balanced; the radius (a trust region, reached
    by Levenberg-Marquardt damping) keeps nearly opposing normals from sending the object far
    along the one direction they leave free, where the linearisation no longer holds."""
    normals = np.vstack([np.asarray(normal, dtype=np.float64).reshape(-1, 3), [0.0, 0.0, 1.0]])
    need = np.append(-np.asarray(distance, dtype=np.float64), -floor_gap)
    weights = np.append(np.asarray(weight, dtype=np.float64), FLOOR_WEIGHT)
    t = _least_squares(normals, need, weights, REGULARISER)
    if np.linalg.norm(t) <= radius:
        return t
    lo, hi = np.log(REGULARISER), np.log(1e12)
    for _ in range(DAMPING_BISECTIONS):
        mid = 0.5 * (lo + hi)
        too_far = np.linalg.norm(_least_squares(normals, need, weights, np.exp(mid))) > radius
        lo, hi = (mid, hi) if too_far else (lo, mid)
    return _least_squares(normals, need, weights, np.exp(hi))


@dataclass(frozen=True)
class Candidate:
    """A state with the object moved, and what was found there."""

    state: np.ndarray
    """(S,) the state."""
    proximity: Proximity
    """Its human-object proximity."""
    floor_gap: float
    """The object's height above the floor (m)."""
    lift: float
    """Metres the object was lifted out of the floor after the move."""


class _Probe:
    """Geometric queries on one model (one ``MjData``, reused)."""

    def __init__(self, model: mujoco.MjModel, layout: StateLayout) -> None:
        self.model, self.data = model, mujoco.MjData(model)
        obj_body = model.body(OBJECT_BODY).id
        self.ground = [int(model.geom(GROUND_GEOM).id)]
        self.human = np.flatnonzero((model.geom_bodyid != obj_body) & (model.geom_bodyid != 0))
        self.object = np.flatnonzero(model.geom_bodyid == obj_body)
        self.hand = hand_geoms(model)
        self.root_z = layout.qpos.start + layout.root_qpos + 2
        self.obj_pos = slice(layout.qpos.start + layout.object_qpos, layout.qpos.start + layout.object_qpos + 3)

    def _forward(self, state: np.ndarray) -> None:
        """Kinematics of ``state`` into the probe's data."""
        mujoco.mj_setState(self.model, self.data, state, STATE_SPEC)
        mujoco.mj_kinematics(self.model, self.data)

    def human_ground_gap(self, state: np.ndarray) -> float:
        """Height of the humanoid's lowest geom above the ground (m, negative: in it)."""
        self._forward(state)
        return _min_distance(self.model, self.data, self.human, self.ground)

    def lift(self, state: np.ndarray) -> float:
        """Lift the object of ``state`` (in place) out of the floor; returns the lift (m)."""
        self._forward(state)
        gap = _min_distance(self.model, self.data, self.object, self.ground)
        if gap >= -TOLERANCE:
            return 0.0
        state[self.obj_pos.stop - 1] -= gap
        return -gap

    def near(self, state: np.ndarray) -> tuple[Proximity, float]:
        """Human-object proximity and the object's floor gap (m) at ``state``."""
        self._forward(state)
        return (proximity(self.model, self.data, self.human, self.object, self.hand),
                _min_distance(self.model, self.data, self.object, self.ground))

    def settled(self, state: np.ndarray) -> Candidate:
        """``state`` (changed in place) with the object lifted out of the floor."""
        lift = self.lift(state)
        found, gap = self.near(state)
        return Candidate(state, found, gap, lift)

    def moved(self, state: np.ndarray, t: np.ndarray) -> Candidate:
        """A copy of ``state`` with the object moved by ``t`` (3,) and lifted out of the floor."""
        out = state.copy()
        out[self.obj_pos] += t
        return self.settled(out)


def kept(before: Proximity, after: Proximity, step: float) -> bool:
    """Whether a separation step of length ``step`` (m) from ``before`` to ``after`` is kept: the
    weighted squared penetration (:attr:`Proximity.energy`) falls, and the geom the step had to free
    (:meth:`Proximity.target`) comes out by at least :data:`PUSH_EFFICIENCY` x ``step``."""
    target = before.target()
    freed = before.depth_of(target) - after.depth_of(target)
    return after.energy < before.energy and freed >= PUSH_EFFICIENCY * step


def _step(probe: _Probe, at: Candidate) -> Candidate | None:
    """One separation step from ``at``: the least-squares translation within the trust radius
    (the deepest penetration: no single pair needs more), if :func:`kept`, else retried with half
    the radius; None when no step is kept. A function of ``at.state`` alone, so a state where
    separation stopped stops there again."""
    near, radius = at.proximity, at.proximity.deepest
    for _ in range(RETRIES + 1):
        t = separating_translation(near.distance, near.normal, near.weight, at.floor_gap, radius)
        length = float(np.linalg.norm(t))
        if length <= TOLERANCE:
            return None
        candidate = probe.moved(at.state, t)
        if kept(near, candidate.proximity, length):
            return candidate
        radius = 0.5 * radius
    return None


def valid_start_state(model: mujoco.MjModel, layout: StateLayout, state: np.ndarray) -> tuple[np.ndarray, StartReport]:
    """(S,) state -> (S,) state made valid to start from (see module doc) and the report."""
    probe = _Probe(model, layout)
    given = np.asarray(state, dtype=np.float64)
    before = probe.near(given)[0]
    out = given.copy()
    gap = probe.human_ground_gap(out)
    human_shift = -gap if abs(gap) > TOLERANCE and (gap < 0 or gap <= MAX_DROP) else 0.0
    if human_shift:
        out[probe.root_z] += human_shift
    at = probe.settled(out)
    object_shift, steps = at.lift, 0
    while steps < MAX_STEPS and at.proximity.deepest > TOLERANCE:
        step = _step(probe, at)
        if step is None:
            break
        at, object_shift, steps = step, object_shift + step.lift, steps + 1
    moved = at.state[probe.obj_pos] - given[probe.obj_pos]
    return at.state, StartReport(human_shift, object_shift, (float(moved[0]), float(moved[1]), float(moved[2])),
                                 before.deepest, at.proximity.deepest, before.body_deepest,
                                 at.proximity.body_deepest, steps)
