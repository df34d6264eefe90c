"""Camera frame -> simulation world: estimate gravity and the ground plane, rotate to z-up, ground z = 0.

Camera-frame inputs (VisTracker, BEHAVE, InterCap, InterTrack; OpenCV axes x right, y down, z
forward) have no ground. The ground is fitted as a robust plane through *support points*: per frame
the lowest foot joint (ankle or toe) of each foot, plus per frame the extremes of the object's
resting face (the convex-hull facet facing down: the supporting plane of a chair, stool or mat the
person sits or lies on; lifted objects are outliers).
repho's humanoid puts each sole at its toe-joint height (``repho.data.default_skeleton``), so a plane
through the lowest foot joints is where the simulated feet stand.

Fit: RANSAC over triples of support points, normals within ``max_tilt_deg`` of the prior up
direction (camera -y), score = inliers - ``below_penalty`` x points clearly below the plane, then a
least-squares refit on the inliers. When the inliers span too little (a person standing still)
the tilt is unobservable and the body's own up direction is used (``degenerate``): the mean
direction from the feet to the mean body joint (centre-of-mass proxy; :func:`body_up`).
Measured on the 18 OMOMO clips of ``../shared/data`` seen from a camera pitched 25 degrees: tilt
error median 0.6 deg, max 4.4 deg (``tests/test_realworld_ground_shared.py``). ``--up-axis`` fixes the
normal, ``--ground-height`` the plane offset along it.

World axes: z = up normal; x = the input x axis projected on the ground (input z when x is nearly
vertical); y = z cross x. ``world = R @ input + t``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from repho.data.config import GroundConfig
from repho.errors import RephoError

FOOT_GROUPS = ((7, 10), (8, 11))
"""(ankle, toe) joints of the left and right foot, SMPL-H indices."""
FOOT_JOINTS = (7, 8, 10, 11)
"""Both ankles and toes."""

CAMERA_UP = np.array([0.0, -1.0, 0.0])
"""Prior up direction of an OpenCV camera frame (y down)."""


@dataclass(frozen=True)
class GroundFit:
    """The estimated ground and the rigid transform to the simulation world."""

    rotation: np.ndarray
    """(3, 3) world-from-input rotation (rows: world x, y, z axes in input coordinates)."""
    translation: np.ndarray
    """(3,) world-from-input translation: ``world = rotation @ p + translation``."""
    normal: np.ndarray
    """(3,) unit up direction in input coordinates."""
    height: float
    """Plane offset: ground = {p : normal . p = height} in input coordinates."""
    residual_rms: float
    """Metres: RMS distance of the inlier support points to the plane."""
    inlier_fraction: float
    """Share of support points on the plane."""
    degenerate: bool
    """True when the tilt could not be observed and the prior up direction was kept."""
    source: str
    """Short description: which points and overrides determined the plane."""

    def summary(self) -> str:
        """One line for the user."""
        tilt = np.degrees(np.arccos(np.clip(self.normal @ CAMERA_UP, -1.0, 1.0)))
        extra = "; support points too close together for a tilt, up taken from the body" if self.degenerate else ""
        return (f"ground from {self.source}: residual {100 * self.residual_rms:.1f} cm RMS, "
                f"{100 * self.inlier_fraction:.0f}% inliers, up {tilt:.1f} deg from camera -y{extra}")

    def apply_points(self, p: np.ndarray) -> np.ndarray:
        """(..., 3) input points -> world."""
        return p @ self.rotation.T + self.translation

    def apply_rotations(self, r: np.ndarray) -> np.ndarray:
        """(..., 3, 3) input-frame rotations -> world-frame rotations."""
        return self.rotation @ r


def parse_up_axis(text: str) -> np.ndarray:
    """``x``, ``-y``, ``+z`` or three comma-separated numbers -> (3,) unit vector (input frame)."""
    t = text.strip().lower()
    axes = {"x": 0, "y": 1, "z": 2}
    sign = -1.0 if t.startswith("-") else 1.0
    name = t.lstrip("+-")
    if name in axes:
        v = np.zeros(3)
        v[axes[name]] = sign
        return v
    try:
        v = np.array([float(x) for x in t.split(",")])
    except ValueError:
        v = np.zeros(0)
    if v.shape != (3,) or not np.all(np.isfinite(v)) or np.linalg.norm(v) < 1e-9:
        raise RephoError(f"--up-axis: {text!r} is not an axis (x, -y, +z, ...) or a vector 'a,b,c'")
    return v / np.linalg.norm(v)


def foot_support_points(joints: np.ndarray, up: np.ndarray) -> np.ndarray:
    """(T, 52, 3) joints -> (2T, 3): per frame and foot, the ankle or toe lowest along ``up``."""
    pts = []
    for group in FOOT_GROUPS:
        cand = joints[:, list(group)]
        low = np.argmin(cand @ up, axis=1)
        pts.append(cand[np.arange(cand.shape[0]), low])
    return np.concatenate(pts, 0)


def _horizontal_axes(up: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    e = np.array([1.0, 0.0, 0.0]) if abs(up[0]) < 0.9 else np.array([0.0, 0.0, 1.0])
    h1 = e - (e @ up) * up
    h1 /= np.linalg.norm(h1)
    return h1, np.cross(up, h1)


def _extremes(points: np.ndarray, mask: np.ndarray, up: np.ndarray) -> np.ndarray:
    """(T, H, 3) candidates, (T, H) mask -> (K, 3) per frame the distinct masked points extreme
    along four horizontal directions (up to 8 per frame)."""
    h1, h2 = _horizontal_axes(up)
    idx = []
    for axis in (h1, h2, h1 + h2, h1 - h2):
        c = points @ axis
        idx += [np.where(mask, c, np.inf).argmin(1), np.where(mask, c, -np.inf).argmax(1)]
    idx = np.sort(np.stack(idx, 1), axis=1)
    keep = np.ones(idx.shape, dtype=bool)
    keep[:, 1:] = idx[:, 1:] != idx[:, :-1]
    return points[np.arange(points.shape[0])[:, None], idx][keep]


def object_support_points(vertices: np.ndarray, up: np.ndarray, band: float) -> np.ndarray:
    """(T, V, 3) vertices of a rigid object -> (K, 3): per frame the extremes of its resting face.

    The resting face is the convex-hull facet whose outward normal points most nearly down (along
    ``-up``), so a chair's four leg tips or a box's bottom face are found even when ``up`` is off by
    tens of degrees; the hull vertices within ``band`` of that facet's plane form the patch, and
    its extremes along four horizontal directions (up to 8 points) let a static object alone fix
    the ground's tilt. The hull is computed once (frame 0): a rigid motion keeps its facets.
    """
    from scipy.spatial import ConvexHull, QhullError

    try:
        hull = ConvexHull(vertices[0])
    except QhullError:  # flat or degenerate vertex sets: the lowest vertices along up
        h = vertices @ up
        return _extremes(vertices, h < h.min(1, keepdims=True) + band, up)
    tri = vertices[:, hull.simplices]  # (T, F, 3, 3)
    n = np.cross(tri[:, :, 1] - tri[:, :, 0], tri[:, :, 2] - tri[:, :, 0])
    n /= np.maximum(np.linalg.norm(n, axis=-1, keepdims=True), 1e-12)
    n *= np.sign(np.sum(n[0] * hull.equations[:, :3], axis=1))[None, :, None]  # outward, as in frame 0
    t = np.arange(vertices.shape[0])
    k = np.argmin(n @ up, axis=1)
    hv = vertices[:, hull.vertices]  # (T, H, 3)
    dist = np.abs(np.einsum("thc,tc->th", hv - tri[t, k, 0][:, None], n[t, k]))
    return _extremes(hv, dist < band, up)


def _score(points: np.ndarray, n: np.ndarray, d: float, cfg: GroundConfig) -> tuple[float, np.ndarray]:
    r = points @ n - d
    inl = np.abs(r) < cfg.inlier_threshold
    below = r < -cfg.inlier_threshold
    return float(inl.sum() - cfg.below_penalty * below.sum()), inl


def _best_height(points: np.ndarray, n: np.ndarray, cfg: GroundConfig) -> tuple[float, np.ndarray]:
    """1-D search: the plane offset along fixed ``n`` with the best score (candidates = point heights,
    scored for all at once on the sorted heights)."""
    h = points @ n
    hs = np.sort(h)
    cand = np.unique(np.round(h, 4))
    thr = cfg.inlier_threshold
    inl = np.searchsorted(hs, cand + thr, "left") - np.searchsorted(hs, cand - thr, "right")
    below = np.searchsorted(hs, cand - thr, "left")
    d = cand[int(np.argmax(inl - cfg.below_penalty * below))]
    mask = np.abs(h - d) < thr
    return float(np.median(h[mask])), mask


def fit_plane(
    points: np.ndarray, prior_up: np.ndarray, cfg: GroundConfig, fallback_up: np.ndarray | None = None,
    heads: np.ndarray | None = None,
) -> tuple[np.ndarray, float, np.ndarray, bool]:
    """Robust ground plane through support points.

    Args:
        points: (N, 3) support points, input frame.
        prior_up: (3,) unit prior up direction (candidate normals lie within ``max_tilt_deg`` of it).
        fallback_up: (3,) up direction used when the tilt is unobservable (default ``prior_up``).
        heads: (T, 3) head positions; a candidate plane with the median head less than
            ``min_head_clearance`` above it is rejected (e.g. a vertical plane through moving feet).
    Returns:
        normal (3,) (oriented along the prior), height, inlier mask (N,), degenerate flag.
    """
    rng = np.random.default_rng(cfg.seed)
    cos_max = np.cos(np.radians(cfg.max_tilt_deg))

    def allowed(n: np.ndarray, d: float) -> bool:
        return heads is None or float(np.median(heads @ n - d)) >= cfg.min_head_clearance

    d0, _ = _best_height(points, prior_up, cfg)
    best = (_score(points, prior_up, d0, cfg)[0], prior_up, d0)
    n_pts = points.shape[0]
    if n_pts >= 3:
        for _ in range(cfg.iterations):
            a, b, c = points[rng.choice(n_pts, 3, replace=False)]
            n = np.cross(b - a, c - a)
            norm = np.linalg.norm(n)
            if norm < 1e-9:
                continue
            n = n / norm
            if n @ prior_up < 0:
                n = -n
            d = float(n @ a)
            if n @ prior_up < cos_max or not allowed(n, d):
                continue
            s, _ = _score(points, n, d, cfg)
            if s > best[0]:
                best = (s, n, d)
    _, n, d = best
    _, inl = _score(points, n, d, cfg)
    sel = points[inl]
    up = prior_up if fallback_up is None else fallback_up
    if sel.shape[0] < 3:
        d, inl = _best_height(points, up, cfg)
        return up.copy(), d, inl, True
    centred = sel - sel.mean(0)
    _, sv, vt = np.linalg.svd(centred, full_matrices=False)
    spread = 4.0 * sv[:2] / np.sqrt(sel.shape[0])  # ~ the extents of a uniform spread
    if spread[1] < cfg.min_spread:
        if spread[0] >= cfg.min_spread:  # points along a line: the plane contains it, only the roll about it is unknown
            up = up - (up @ vt[0]) * vt[0]
            up = up / np.linalg.norm(up)
        d, inl = _best_height(points, up, cfg)
        return up.copy(), d, inl, True
    n_ref = vt[2] if vt[2] @ prior_up >= 0 else -vt[2]
    d_ref = float(np.median(sel @ n_ref))
    if n_ref @ prior_up >= cos_max and allowed(n_ref, d_ref):
        n, d = n_ref, d_ref
    _, inl = _score(points, n, d, cfg)
    return n, d, inl, False


def body_up(joints: np.ndarray, prior_up: np.ndarray, max_tilt_deg: float) -> np.ndarray:
    """(T, 52, 3) joints -> gravity from the body: the mean direction from the mid-foot point to the
    mean of the 22 body joints (a centre-of-mass proxy, which balance keeps above the feet).

    Measured on the 18 OMOMO clips of ``../shared/data`` (people bending to lift boxes): 1-10 deg
    from the true up, median ~4 deg (the pelvis-to-head direction is 13-61 deg off there).
    Returns ``prior_up`` when the estimate is farther than ``max_tilt_deg`` from it.
    """
    d = joints[:, :22].mean(1) - joints[:, list(FOOT_JOINTS)].mean(1)
    d = d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-9)
    m = d.mean(0)
    if np.linalg.norm(m) < 1e-6:
        return prior_up.copy()
    m = m / np.linalg.norm(m)
    return m if m @ prior_up >= np.cos(np.radians(max_tilt_deg)) else prior_up.copy()


def world_from_ground(normal: np.ndarray, height: float) -> tuple[np.ndarray, np.ndarray]:
    """Rotation (3, 3) and translation (3,) taking the plane {normal . p = height} to z = 0, normal to +z."""
    z = normal / np.linalg.norm(normal)
    e = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 0.0, 1.0])
    x = e - (e @ z) * z
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    rot = np.stack([x, y, z])
    return rot, np.array([0.0, 0.0, -height])


def estimate_ground(
    joints: np.ndarray,
    object_vertices: np.ndarray | None,
    cfg: GroundConfig,
    up_axis: str | None = None,
    ground_height: float | None = None,
    prior_up: np.ndarray | None = None,
) -> GroundFit:
    """Fit the ground to a camera-frame sequence.

    Args:
        joints: (T, 52, 3) joint positions, input frame.
        object_vertices: (T, V, 3) object vertices, input frame, or None.
        up_axis: ``--up-axis`` override (fixes the normal).
        ground_height: ``--ground-height`` override (plane offset along the up axis, metres).
        prior_up: expected up direction of the input frame (default camera -y).
    """
    default = CAMERA_UP if prior_up is None else np.asarray(prior_up, float) / np.linalg.norm(prior_up)
    prior = parse_up_axis(up_axis) if up_axis is not None else default
    n, degenerate = prior, False
    for _ in range(2):  # support points are "lowest along up": recompute them along the first fit
        feet = foot_support_points(joints, n)
        points = feet if object_vertices is None else np.concatenate(
            [feet, object_support_points(object_vertices, n, cfg.inlier_threshold / 3)], 0)
        if up_axis is not None:
            d, inl = _best_height(points, n, cfg)
            break
        n, d, inl, degenerate = fit_plane(points, prior, cfg, body_up(joints, prior, cfg.max_tilt_deg),
                                          heads=joints[:, 15])
    parts = ["feet" if object_vertices is None else "feet + object support"]
    if up_axis is not None:
        parts.append(f"--up-axis {up_axis}")
    if ground_height is not None:
        d = float(ground_height)
        inl = np.abs(points @ n - d) < cfg.inlier_threshold
        parts.append(f"--ground-height {ground_height}")
    r = points @ n - d
    rms = float(np.sqrt(np.mean(r[inl] ** 2))) if inl.any() else float("nan")
    if ground_height is None and inl.any() and r[inl].min() < 0:
        # lower the plane to its lowest inlier: a supported point below the ground would start the
        # simulation in penetration, a few millimetres of air only drop the body onto the ground
        d += float(r[inl].min())
        parts.append(f"lowered {100 * -r[inl].min():.1f} cm to the lowest support point")
    rot, t = world_from_ground(n, d)
    return GroundFit(
        rotation=rot, translation=t, normal=n, height=float(d), residual_rms=rms,
        inlier_fraction=float(inl.mean()), degenerate=degenerate, source=", ".join(parts),
    )
