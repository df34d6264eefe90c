"""A start state made physically valid before anything tracks from it.

A reference frame turned into a simulator state (S.1) can put a foot 10 cm into the floor or float
the body above it, and the contact solver then launches the humanoid (seen on the noisy example:
root 0.82 -> 1.39 m in 7 frames). :func:`valid_start_state` moves the humanoid vertically so that
its lowest geom touches the ground (lifting it out of the floor, or lowering a body that floats
less than :data:`MAX_DROP` above it), lifts the object out of the floor, and reports what it
changed and the deepest human-object penetration it leaves (it does not move the object out of
the body: which way is right is not known from one frame). Velocities are kept.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from repho.assets.scene import GROUND_GEOM, OBJECT_BODY
from repho.sim.state import STATE_SPEC, StateLayout

MAX_DROP = 0.05
"""Metres: a humanoid whose lowest point floats up to this high is lowered onto the ground (farther
up it is left alone: a jump or a sitting pose may really float)."""
TOLERANCE = 1e-4
"""Metres: a gap or penetration this small is left alone, so that a state this function returned
comes back unchanged (a rollout cache keys on the start state)."""
DIST_MAX = 1.0
"""Metres: the search radius of the geom distance queries."""


@dataclass(frozen=True)
class StartReport:
    """What :func:`valid_start_state` changed."""

    human_shift: float
    """Metres the humanoid was moved up (negative: down)."""
    object_shift: float
    """Metres the object was moved up."""
    human_object_penetration: float
    """Deepest human-object penetration left (metres, >= 0)."""

    def to_json(self) -> dict:
        """For track.json."""
        return {"human_shift_m": round(self.human_shift, 5), "object_shift_m": round(self.object_shift, 5),
                "human_object_penetration_m": round(self.human_object_penetration, 5)}


def _min_distance(model, data, geoms_a, geoms_b) -> float:
    fromto = np.zeros(6)
    best = DIST_MAX
    for a in geoms_a:
        for b in geoms_b:
            best = min(best, mujoco.mj_geomDistance(model, data, int(a), int(b), DIST_MAX, fromto))
    return float(best)


def valid_start_state(model: mujoco.MjModel, layout: StateLayout, state: np.ndarray) -> tuple[np.ndarray, StartReport]:
    """(S,) state -> (S,) state with no ground penetration (see module doc) and the report."""
    data = mujoco.MjData(model)
    out = np.asarray(state, dtype=np.float64).copy()
    ground = model.geom(GROUND_GEOM).id
    obj_body = model.body(OBJECT_BODY).id
    obj_geoms = np.flatnonzero(model.geom_bodyid == obj_body)
    human_geoms = np.flatnonzero((model.geom_bodyid != obj_body) & (model.geom_bodyid != 0))

    def forward():
        mujoco.mj_setState(model, data, out, STATE_SPEC)
        mujoco.mj_kinematics(model, data)

    qpos = layout.qpos
    root_z = qpos.start + layout.root_qpos + 2
    obj_z = qpos.start + layout.object_qpos + 2
    forward()
    gap = _min_distance(model, data, human_geoms, [ground])
    human_shift = -gap if abs(gap) > TOLERANCE and (gap < 0 or gap <= MAX_DROP) else 0.0
    out[root_z] += human_shift
    forward()
    obj_gap = _min_distance(model, data, obj_geoms, [ground])
    object_shift = -obj_gap if obj_gap < -TOLERANCE else 0.0
    out[obj_z] += object_shift
    forward()
    inside = _min_distance(model, data, human_geoms, obj_geoms)
    return out, StartReport(human_shift, object_shift, max(0.0, -inside))
