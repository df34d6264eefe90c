"""Evaluate one predicted sequence (success, 3D accuracy, plausibility); aggregate; format tables.

Conventions (docs/metrics.md): success is measured against the kinematic input ``ref`` (S.6);
3D accuracy against the ground truth ``gt`` on the frames of the sequence's counted successful
segment (the one SR-F counts, :func:`repho.eval.success.counted_segment`: Table 1 protocol), after
one similarity per ``align_window`` frames (VisTracker protocol); :func:`accuracy_on_frames` scores
any other frame set the same way (Table 2 protocol: the intersection with a baseline's segment);
plausibility on every frame of the prediction.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from repho.data.body_model import BodyModel
from repho.data.kinematics import forward_kinematics
from repho.data.sequence import HOISequence
from repho.data.skeleton import FEET
from repho.errors import RephoError
from repho.eval import accuracy, plausibility
from repho.eval.alignment import align_windows
from repho.eval.config import METRICS, MetricConfig
from repho.eval.success import counted_segment, coverage, segment_mask, segments, sr_b, sr_f, success_mask
from repho.eval.smplh_surface import SmplhSurface, smplh_surface
from repho.eval.surface import HumanSurface, MeshSamples, human_surface, sample_mesh
from repho.task.config import TerminationConfig

CM = accuracy.CM
"""Metres -> centimetres."""

ACCURACY_KEYS = ("human_cd_cm", "object_cd_cm", "mpjpe_cm", "mpjpe_world_cm", "object_pos_cm",
                 "object_rot_deg", "accel_err_ms2")
"""3D metrics vs ground truth, averaged over the scored frames (``accuracy_frames`` of them)."""
PLAUSIBILITY_KEYS = ("penetration_mean_cm", "penetration_max_cm", "ground_penetration_mean_cm",
                     "ground_penetration_max_cm", "foot_skating_cm", "object_floating_pct",
                     "contact_precision", "contact_recall", "jitter_ms2")
"""Plausibility metrics of the prediction, over all its frames."""


@dataclass
class SequenceEvaluation:
    """Everything measured on one predicted sequence."""

    metrics: dict[str, float | int | bool | str | None]
    """Flat JSON-able metrics (keys in ACCURACY_KEYS, PLAUSIBILITY_KEYS and the success keys)."""
    success: np.ndarray
    """(T,) bool per-frame success (S.6), every simulated piece."""
    failures: list[dict[str, int | None]]
    """Per simulated piece, the first frame each S.6 rule fired (None: never)."""
    curves: dict[str, np.ndarray] = field(default_factory=dict)
    """Per-frame curves for plots: (T,) float with NaN where undefined, or (T, 2) bool contacts."""

    @property
    def segment(self) -> np.ndarray:
        """(T,) bool frames of the counted successful segment (the one SR-F counts, Table S.5)."""
        return segment_mask(self.success)


def _check_compatible(pred: HOISequence, other: HOISequence, role: str) -> None:
    if other.num_frames != pred.num_frames:
        raise RephoError(f"{other.source or role}: {role}: has {other.num_frames} frames but the prediction "
                         f"has {pred.num_frames}")
    if other.object_vertices.shape != pred.object_vertices.shape:
        raise RephoError(f"{other.source or role}: object_vertices: {role} object mesh has "
                         f"{other.object_vertices.shape[0]} vertices, prediction {pred.object_vertices.shape[0]}")


def _fk(seq: HOISequence) -> tuple[np.ndarray, np.ndarray]:
    return forward_kinematics(seq.root_pos, seq.joint_rot, seq.skeleton_offsets)


def _object_points(seq: HOISequence, local: np.ndarray) -> np.ndarray:
    return np.einsum("tij,nj->tni", seq.object_rot, local) + seq.object_pos[:, None]


def _mean(x: np.ndarray, scale: float = 1.0) -> float | None:
    return float(np.mean(x) * scale) if np.size(x) else None


def _max(x: np.ndarray, scale: float = 1.0) -> float | None:
    return float(np.max(x) * scale) if np.size(x) else None


Metrics = dict[str, float | int | bool | str | None]
Curves = dict[str, np.ndarray]


def _surfaces(pred: HOISequence, offsets_from: HOISequence, cfg: MetricConfig,
              body_model: BodyModel | None) -> tuple[HumanSurface | SmplhSurface, MeshSamples]:
    """Human surface (SMPL-H mesh with a body model, else the collision geoms of ``offsets_from``'s
    skeleton) and object surface samples."""
    if body_model is None:
        surface = human_surface(offsets_from.skeleton_offsets, cfg.surface_samples, cfg.seed)
    else:
        surface = smplh_surface(body_model, cfg.surface_samples, cfg.seed)
    return surface, sample_mesh(pred.object_vertices, pred.object_faces, cfg.surface_samples, cfg.seed)


def _accuracy(pred: HOISequence, gt: HOISequence | None, surface, obj: MeshSamples, pred_h: np.ndarray,
              pred_pos: np.ndarray, frames: np.ndarray, cfg: MetricConfig,
              chamfer: bool = True) -> tuple[Metrics, Curves]:
    """3D metrics vs ``gt`` on the scored ``frames`` (indices) where the ground truth is valid
    (VisTracker protocol), and ``accuracy_frames``, how many were scored; None / 0 without gt.
    ``chamfer=False`` leaves the two Chamfer distances None (they take most of the time)."""
    metrics: Metrics = {**dict.fromkeys(ACCURACY_KEYS), "accuracy_frames": 0}
    curves: Curves = {}
    if gt is not None and gt.valid is not None:
        frames = frames[gt.valid[frames]]  # ground-truth frames filled by interpolation are not scored
    if gt is None or frames.size == 0:
        return metrics, curves
    metrics["accuracy_frames"] = int(frames.size)
    t = pred.num_frames
    gt_pos, _ = _fk(gt)
    gt_h = surface.sequence_points(gt)
    pred_o, gt_o = _object_points(pred, obj.points), _object_points(gt, obj.points)
    hs = max(1, pred_h.shape[1] // cfg.align_samples)
    os_ = max(1, pred_o.shape[1] // cfg.align_samples)
    sims = align_windows([pred_h[:, ::hs], pred_o[:, ::os_]], [gt_h[:, ::hs], gt_o[:, ::os_]],
                         frames, cfg.align_window)
    per_frame = {}
    if chamfer:
        per_frame["human_cd_cm"] = accuracy.aligned_chamfer(pred_h[frames], gt_h[frames], sims) * CM
        per_frame["object_cd_cm"] = accuracy.aligned_chamfer(pred_o[frames], gt_o[frames], sims) * CM
    per_frame.update({
        "mpjpe_cm": accuracy.mpjpe(accuracy.apply_per_frame(pred_pos[frames], sims), gt_pos[frames]) * CM,
        "mpjpe_world_cm": accuracy.mpjpe(pred_pos[frames], gt_pos[frames]) * CM,
        "object_pos_cm": accuracy.object_position_error(
            accuracy.apply_per_frame(pred.object_pos[frames, None], sims)[:, 0], gt.object_pos[frames]) * CM,
        "object_rot_deg": np.degrees(accuracy.object_rotation_error(
            pred.object_rot[frames], gt.object_rot[frames], sims)),
    })
    for key, values in per_frame.items():
        metrics[key] = _mean(values)
        curve = np.full(t, np.nan)
        curve[frames] = values
        curves[key] = curve
    metrics["accel_err_ms2"] = _mean(accuracy.acceleration_error(pred_pos, gt_pos, pred.fps, frames))
    return metrics, curves


def _plausibility(pred: HOISequence, surface, pred_h: np.ndarray, pred_pos: np.ndarray, signed: np.ndarray,
                  contact: np.ndarray, labels: np.ndarray | None, cfg: MetricConfig) -> tuple[Metrics, Curves]:
    """Plausibility metrics over every frame of the prediction."""
    t = pred.num_frames
    foot_height = np.stack([pred_h[:, surface.body == j, 2].min(axis=1) if np.any(surface.body == j)
                            else np.full(t, np.inf) for j in FEET], axis=1)
    pen = plausibility.penetration_depth(signed)
    ground = plausibility.ground_penetration(pred_h)
    obj_world = pred.object_vertices_world()
    distance = np.maximum(signed, 0.0).min(axis=1)
    floating = plausibility.object_floating(distance, obj_world[..., 2].min(axis=1),
                                            cfg.support_distance, cfg.float_height)
    precision, recall = (None, None) if labels is None else plausibility.precision_recall(contact, labels)
    metrics: Metrics = {
        "penetration_mean_cm": _mean(pen, CM),
        "penetration_max_cm": _max(pen, CM),
        "ground_penetration_mean_cm": _mean(ground, CM),
        "ground_penetration_max_cm": _max(ground, CM),
        "object_ground_penetration_max_cm": _max(plausibility.ground_penetration(obj_world), CM),
        "foot_skating_cm": _mean(plausibility.foot_skating(pred_pos[:, list(FEET)], foot_height,
                                                           cfg.ground_contact_height), CM),
        "object_floating_pct": 100.0 * float(floating.mean()),
        "contact_precision": precision,
        "contact_recall": recall,
        "jitter_ms2": plausibility.jitter(pred_pos, pred.fps),
    }
    curves: Curves = {"penetration_cm": pen * CM, "hand_contact": contact}
    if labels is not None:
        curves["label_contact"] = labels
    return metrics, curves


def evaluate_sequence(
    pred: HOISequence,
    ref: HOISequence,
    gt: HOISequence | None = None,
    hand_contact: np.ndarray | None = None,
    simulated: np.ndarray | None = None,
    cfg: MetricConfig = METRICS,
    termination: TerminationConfig = TerminationConfig(),
    body_model: BodyModel | None = None,
) -> SequenceEvaluation:
    """Evaluate ``pred`` against its kinematic input ``ref`` (success) and ``gt`` (accuracy).

    Args:
        pred: the predicted (e.g. simulated) sequence.
        ref: the kinematic input the method tracked; the S.6 rules compare against it.
        gt: the ground truth; without it the accuracy metrics are None.
        hand_contact: (T, 2) bool simulated hand contact (force sensors), used by S.6 rule (ii) and the
            contact precision / recall. None (a kinematic prediction): rule (ii) uses the
            prediction's own contact labels (geometric contact when it has none) and precision /
            recall use geometric contact (a hand sample within ``cfg.contact_distance`` of the object).
        simulated: (T,) bool frames produced by simulation (None: all); others count as failures.
        cfg: sampling and thresholds; termination: the S.6 thresholds.
        body_model: SMPL-H model: the human surface is its mesh (``smplh-mesh``); None: the
            humanoid's collision geoms (``collision-geoms``).
    """
    _check_compatible(pred, ref, "reference")
    if gt is not None:
        _check_compatible(pred, gt, "ground truth")
    t = pred.num_frames
    surface, obj = _surfaces(pred, gt or ref, cfg, body_model)
    pred_pos, _ = _fk(pred)
    ref_pos, _ = _fk(ref)
    pred_h = surface.sequence_points(pred)

    obj_tree = cKDTree(obj.points)
    signed = plausibility.signed_distance(
        plausibility.to_object_frame(pred_h, pred.object_pos, pred.object_rot), obj, obj_tree, cfg.near_object)
    hands = [signed[:, surface.hand == k] for k in (1, 2)]
    geometric = plausibility.hand_contact_from_distance(hands, cfg.contact_distance)
    if hand_contact is not None:
        contact = rule_contact = np.asarray(hand_contact, dtype=bool)
    else:
        contact = geometric
        rule_contact = pred.contact if pred.contact is not None else geometric
    ref_contact = ref.contact if ref.contact is not None else np.zeros((t, 2), dtype=bool)

    fail_pts = obj.points[: cfg.failure_object_points]
    success, failures = success_mask(
        pred_pos, ref_pos, _object_points(pred, fail_pts), _object_points(ref, fail_pts),
        rule_contact, ref_contact, pred.root_pos[:, 2], simulated, termination,
    )
    scored = segment_mask(success)
    counted = counted_segment(success)
    metrics: Metrics = {
        "num_frames": t,
        "sr_f": sr_f([success]),
        "coverage": coverage([success]),
        "segment_frames": int(scored.sum()),
        "successful_frames": int(success.sum()),
        "tracked_end_to_end": bool(success.all()),
        "segment": "" if counted is None else f"{counted[0]}-{counted[1] - 1}",
        "segments": ";".join(f"{a}-{b}" for a, b in segments(success)),
        "human_surface": surface.kind,
    }
    curves: Curves = {"success": success.astype(float)}

    labels = gt.contact if gt is not None and gt.contact is not None else ref.contact
    for part in (_accuracy(pred, gt, surface, obj, pred_h, pred_pos, np.flatnonzero(scored), cfg),
                 _plausibility(pred, surface, pred_h, pred_pos, signed, contact, labels, cfg)):
        metrics.update(part[0])
        curves.update(part[1])
    curves["ref_contact"] = ref_contact
    return SequenceEvaluation(metrics=metrics, success=success, failures=failures, curves=curves)


def accuracy_on_frames(pred: HOISequence, gt: HOISequence | None, frames: np.ndarray,
                       cfg: MetricConfig = METRICS, body_model: BodyModel | None = None,
                       chamfer: bool = True) -> Metrics:
    """The 3D metrics (ACCURACY_KEYS, ``accuracy_frames``) of ``pred`` vs ``gt`` on the (T,) bool
    ``frames`` instead of ``pred``'s own counted segment, scored as :func:`evaluate_sequence` does
    (same surfaces, one similarity per window fitted on these frames, invalid gt frames left out).
    Table 2 protocol: ``frames`` = the intersection of two methods' segments
    (:func:`repho.eval.success.intersection`). All None (0 frames) without ``gt``.
    ``chamfer=False``: the Chamfer distances are left None, the rest is the same, several times
    faster (``bench/noise_floor.py`` scores many kinematic inputs that way)."""
    frames = np.asarray(frames, dtype=bool)
    if frames.shape != (pred.num_frames,):
        raise ValueError(f"frames {frames.shape} do not match the prediction's {pred.num_frames} frames")
    if gt is None:
        return {**dict.fromkeys(ACCURACY_KEYS), "accuracy_frames": 0}
    _check_compatible(pred, gt, "ground truth")
    surface, obj = _surfaces(pred, gt, cfg, body_model)
    pred_pos, _ = _fk(pred)
    return _accuracy(pred, gt, surface, obj, surface.sequence_points(pred), pred_pos, np.flatnonzero(frames), cfg,
                     chamfer)[0]


def aggregate_accuracy(metrics: list[Metrics]) -> dict[str, float | int | None]:
    """3D metrics over sequences, each sequence weighted by its ``accuracy_frames`` (the frames it
    was scored on), plus the total ``accuracy_frames``; None where no sequence has a value."""
    out: dict[str, float | int | None] = {"accuracy_frames": sum(int(m["accuracy_frames"]) for m in metrics)}
    for key in ACCURACY_KEYS:
        pairs = [(m[key], m["accuracy_frames"]) for m in metrics if m[key] is not None]
        weight = sum(w for _, w in pairs)
        out[key] = sum(v * w for v, w in pairs) / weight if weight else None
    return out


def aggregate(evaluations: list[SequenceEvaluation]) -> dict[str, float | int | None]:
    """Method-level numbers: SR-B, SR-F and coverage (S.6) over the sequences, 3D metrics on each
    sequence's counted segment weighted by its scored frames (Table 1 protocol), plausibility
    metrics averaged over sequences."""
    out: dict[str, float | int | None] = {
        "sequences": len(evaluations),
        "sr_b": sr_b([e.success for e in evaluations]),
        "sr_f": sr_f([e.success for e in evaluations]),
        "coverage": coverage([e.success for e in evaluations]),
    }
    out.update(aggregate_accuracy([e.metrics for e in evaluations]))
    for key in PLAUSIBILITY_KEYS:
        values = [e.metrics[key] for e in evaluations if e.metrics[key] is not None]
        out[key] = float(np.mean(values)) if values else None
    return out


TABLE_COLUMNS = (("sr_b", "SR-B ↑"), ("sr_f", "SR-F ↑"), ("coverage", "Coverage % ↑"),
                 ("human_cd_cm", "CD-H cm ↓"), ("object_cd_cm", "CD-O cm ↓"), ("mpjpe_cm", "MPJPE cm ↓"),
                 ("object_pos_cm", "Obj-pos cm ↓"),
                 ("object_rot_deg", "Obj-rot ° ↓"), ("accel_err_ms2", "Acc-err m/s² ↓"),
                 ("penetration_mean_cm", "Pen cm ↓"), ("penetration_max_cm", "Pen-max cm ↓"),
                 ("ground_penetration_mean_cm", "Ground cm ↓"), ("foot_skating_cm", "Skate cm ↓"),
                 ("object_floating_pct", "Float % ↓"), ("contact_precision", "C-prec ↑"),
                 ("contact_recall", "C-rec ↑"), ("jitter_ms2", "Jitter m/s² ↓"))
"""(metric key, column header) of the benchmark table: Table S.4's SR columns widened (3D columns on
each method's own counted segment, Table 1 protocol)."""

INTERSECTION_COLUMNS = (("accuracy_frames", "Frames"),) + tuple(c for c in TABLE_COLUMNS if c[0] in ACCURACY_KEYS)
"""(metric key, column header) of the Table 2 protocol table: frames scored, then the 3D columns."""


def _fmt(value: float | int | None, key: str) -> str:
    if value is None:
        return "–"
    if isinstance(value, int) and not isinstance(value, bool):
        return str(value)
    if key.startswith("contact_"):
        return f"{value:.2f}"
    return f"{value:.1f}"


def markdown_table(rows: dict[str, dict[str, float | int | None]],
                   columns: tuple[tuple[str, str], ...] = TABLE_COLUMNS) -> str:
    """A markdown table with one row per method (``rows``: row label -> aggregate(); a key a row lacks
    prints as –) and the given (metric key, header) ``columns``."""
    header = "| Method | " + " | ".join(h for _, h in columns) + " |"
    rule = "|---|" + "---:|" * len(columns)
    lines = [header, rule]
    for method, agg in rows.items():
        lines.append(f"| {method} | " + " | ".join(_fmt(agg.get(k), k) for k, _ in columns) + " |")
    return "\n".join(lines) + "\n"
