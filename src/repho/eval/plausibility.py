"""Physical plausibility metrics of one sequence, as pure numpy functions (docs/metrics.md).

Signed distances to the object use dense surface samples with face normals (``MeshSamples``): the
nearest sample ``s`` with outward normal ``n`` gives ``d = (q - s) . n``, exact for points facing a
planar face and approximate (within the sample spacing) near edges and in concave regions.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from repho.eval.surface import MeshSamples


def signed_distance(points_obj: np.ndarray, samples: MeshSamples, tree: cKDTree | None = None,
                    far: float | None = None) -> np.ndarray:
    """(..., N) signed distance of points (..., N, 3) in the object frame; negative = inside.

    With ``far`` (m), points outside the samples' bounding box grown by ``far`` are not searched
    and get ``+inf`` (they are farther than ``far`` from the object), which keeps the KD-tree
    queries to the points near the object.
    """
    tree = cKDTree(samples.points) if tree is None else tree
    flat = points_obj.reshape(-1, 3)
    out = np.full(flat.shape[0], np.inf)
    near = np.ones(flat.shape[0], dtype=bool)
    if far is not None:
        lo, hi = samples.points.min(axis=0) - far, samples.points.max(axis=0) + far
        near = np.all((flat >= lo) & (flat <= hi), axis=1)
    q = flat[near]
    _, idx = tree.query(q)
    out[near] = np.einsum("ni,ni->n", q - samples.points[idx], samples.normals[idx])
    return out.reshape(points_obj.shape[:-1])


def to_object_frame(points_world: np.ndarray, obj_pos: np.ndarray, obj_rot: np.ndarray) -> np.ndarray:
    """(T, N, 3) world points -> object frame, given object pose (T, 3), (T, 3, 3)."""
    return np.einsum("tji,tnj->tni", obj_rot, points_world - obj_pos[:, None])


def penetration_depth(signed: np.ndarray) -> np.ndarray:
    """(T,) deepest penetration per frame from signed distances (T, N): ``max(0, -min d)``."""
    return np.maximum(0.0, -signed.min(axis=-1))


def ground_penetration(points_world: np.ndarray) -> np.ndarray:
    """(T,) depth of the lowest point below the ground z = 0 per frame (0 when above)."""
    return np.maximum(0.0, -points_world[..., 2].min(axis=-1))


def foot_skating(foot_pos: np.ndarray, foot_height: np.ndarray, contact_height: float) -> np.ndarray:
    """(K,) horizontal slide per frame of feet in ground contact.

    ``foot_pos`` (T, F, 3) foot joint positions, ``foot_height`` (T, F) the lowest point of each
    foot's surface; a foot is in contact over frames t -> t+1 when that height is below
    ``contact_height`` at both. The result is the xy displacement of the foot joint for every such
    (foot, frame pair), in input units per frame.
    """
    low = foot_height < contact_height
    both = low[1:] & low[:-1]
    step = np.linalg.norm(foot_pos[1:, :, :2] - foot_pos[:-1, :, :2], axis=-1)
    return step[both]


def object_floating(min_distance: np.ndarray, object_lowest: np.ndarray, support_distance: float,
                    float_height: float) -> np.ndarray:
    """(T,) bool: the object touches neither the human (min distance (T,) > support_distance) nor the
    ground (lowest object point (T,) above float_height)."""
    return (min_distance > support_distance) & (object_lowest > float_height)


def hand_contact_from_distance(hand_signed: list[np.ndarray], threshold: float) -> np.ndarray:
    """(T, 2) bool geometric hand contact: some hand sample within ``threshold`` of the object.

    ``hand_signed`` holds the (T, N_h) signed distances of the left and right hand samples.
    """
    return np.stack([(d < threshold).any(axis=-1) for d in hand_signed], axis=-1)


def precision_recall(pred: np.ndarray, ref: np.ndarray) -> tuple[float | None, float | None]:
    """Precision and recall of boolean predictions vs labels (any shape); None when undefined."""
    tp = int(np.sum(pred & ref))
    fp = int(np.sum(pred & ~ref))
    fn = int(np.sum(~pred & ref))
    precision = tp / (tp + fp) if tp + fp else None
    recall = tp / (tp + fn) if tp + fn else None
    return precision, recall


def jitter(joint_pos: np.ndarray, fps: float) -> float:
    """Mean joint acceleration magnitude (units / s^2) of (T, J, 3) positions (0 for T < 3)."""
    if joint_pos.shape[0] < 3:
        return 0.0
    acc = (joint_pos[2:] - 2 * joint_pos[1:-1] + joint_pos[:-2]) * fps**2
    return float(np.linalg.norm(acc, axis=-1).mean())
