"""Reference hand contact labels (S.2): a hand touches the object when its nearest point is closer
than 1 cm to the object SURFACE.

S.2: "we give the left hand and right hand a binary label respectively, by identifying whether the
hand vertices' minimum distance toward the object is smaller than 1cm, from the ground truth mesh".
Real-world loaders pass SMPL-H hand vertices; sequences without a body mesh use the skeleton's hand
joints (wrist + 15 finger joints per hand) as points on the bone axis, whose skin lies
:data:`JOINT_SURFACE_RADIUS` away, and get a warning saying so.

Distances are exact point-to-triangle distances (:mod:`repho.data.surface`): a KD-tree bound
decides most (frame, hand) pairs at once; only points in the band ``[threshold, threshold +
max_edge)`` of the bound get the exact query. For a watertight mesh a point behind the surface
(penetrating the object, up to :data:`INSIDE_DEPTH` deep) counts as touching; for other meshes only
the distance counts.
"""

from __future__ import annotations

import numpy as np

from repho.data.skeleton import LEFT_HAND, RIGHT_HAND
from repho.data.surface import SurfaceIndex, build_surface_index

CONTACT_DISTANCE = 0.01
"""Metres: hand-to-object surface distance below which a hand is in contact (S.2: 1 cm)."""

JOINT_SURFACE_RADIUS = 0.01
"""Metres: distance from a hand joint (on the bone axis) to the skin, used when only joints are
known. The finger capsules of the InterMimic / PhysHOI humanoids have radii 0.0076-0.01 m."""

INSIDE_DEPTH = 0.05
"""Metres: for a watertight mesh, a hand point up to this far behind the surface counts as touching
(a hand that penetrates the object has points just behind its surface; deeper points are not
searched because far nearest-neighbour queries are slow)."""


def to_object_frame(points: np.ndarray, object_rot: np.ndarray, object_pos: np.ndarray) -> np.ndarray:
    """(T, N, 3) world points -> (T, N, 3) object-frame points, p_o = R^T (p_w - t)."""
    return np.einsum("tji,tnj->tni", object_rot, points - object_pos[:, None, :])


def _touching(local: np.ndarray, index: SurfaceIndex, threshold: float) -> np.ndarray:
    """(T, N, 3) object-frame points -> (T,) bool: some point within ``threshold`` or inside."""
    t, n = local.shape[:2]
    flat = local.reshape(-1, 3)
    # a far point's nearest-neighbour search is slow: bound it at the band's upper end
    bound, _ = index.upper_bound(flat, limit=threshold + index.max_edge)
    bound = bound.reshape(t, n)
    out = bound.min(axis=1) < threshold
    band_t, band_n = np.nonzero(np.isfinite(bound) & ~out[:, None])
    if band_t.size:
        exact = index.distance(local[band_t, band_n])
        out[band_t[exact < threshold]] = True
    if index.watertight:
        near, nearest = index.upper_bound(flat, limit=INSIDE_DEPTH)
        near = np.isfinite(near) & ~np.repeat(out, n)
        if near.any():
            inside = np.zeros(t * n, dtype=bool)
            inside[near] = index.inside(flat[near], nearest[near])
            out |= inside.reshape(t, n).any(axis=1)
    return out


def hand_contact_labels(
    left_points: np.ndarray,
    right_points: np.ndarray,
    object_rot: np.ndarray,
    object_pos: np.ndarray,
    vertices: np.ndarray,
    faces: np.ndarray,
    threshold: float = CONTACT_DISTANCE,
    index: SurfaceIndex | None = None,
) -> np.ndarray:
    """Binary contact per hand (S.2).

    Args:
        left_points, right_points: (T, N, 3) world points of each hand (vertices or joints).
        object_rot: (T, 3, 3) world-from-object rotations; object_pos: (T, 3).
        vertices, faces: the object mesh (V, 3), (F, 3) in the object frame.
        threshold: contact when the minimum point-to-surface distance is below this (metres).
        index: a prebuilt :class:`SurfaceIndex` of the mesh (built here when None).

    Returns:
        (T, 2) bool, columns (left, right).
    """
    index = index or build_surface_index(vertices, faces)
    out = np.zeros((object_pos.shape[0], 2), dtype=bool)
    for side, pts in enumerate((left_points, right_points)):
        local = to_object_frame(np.asarray(pts, dtype=np.float64), object_rot, object_pos)
        out[:, side] = _touching(local, index, threshold)
    return out


def hand_contact_from_joints(
    joint_positions: np.ndarray,
    object_rot: np.ndarray,
    object_pos: np.ndarray,
    vertices: np.ndarray,
    faces: np.ndarray,
    threshold: float = CONTACT_DISTANCE,
    radius: float = JOINT_SURFACE_RADIUS,
) -> tuple[np.ndarray, str]:
    """Contact labels from the skeleton's hand joints when no body mesh is known.

    A hand joint touches when its surface distance minus ``radius`` (joint to skin) is below
    ``threshold``, i.e. the joint is within ``threshold + radius`` of the object surface.

    Args:
        joint_positions: (T, 52, 3) SMPL-H world joint positions.

    Returns:
        ((T, 2) bool labels, the warning to show the user).
    """
    labels = hand_contact_labels(
        joint_positions[:, list(LEFT_HAND)],
        joint_positions[:, list(RIGHT_HAND)],
        object_rot,
        object_pos,
        vertices,
        faces,
        threshold=threshold + radius,
    )
    warning = (
        f"hand contact labels approximated from the hand joints (no hand vertices): a hand touches when "
        f"a joint is within {(threshold + radius) * 100:.1f} cm of the object surface "
        f"(1 cm of S.2 + {radius * 100:.1f} cm joint-to-skin radius)"
    )
    return labels, warning
