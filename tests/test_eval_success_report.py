"""Success detection (S.6), SR-F / SR-B, segments, surfaces and the whole-sequence evaluation."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from eval_synth import box_sequence
from scipy.spatial.transform import Rotation

from repho.data.default_skeleton import DEFAULT_SKELETON_OFFSETS, standing_pelvis_height
from repho.eval.config import METRICS
from repho.eval.noise import add_noise
from repho.eval.report import (
    INTERSECTION_COLUMNS,
    accuracy_on_frames,
    aggregate,
    aggregate_accuracy,
    evaluate_sequence,
    markdown_table,
)
from repho.eval.success import (
    counted_segment,
    coverage,
    intersection,
    runs,
    segment_mask,
    segments,
    sr_b,
    sr_f,
    success_mask,
)
from repho.eval.surface import human_points, human_surface
from repho.task.config import TerminationConfig

SMALL = dataclasses.replace(METRICS, surface_samples=600, align_samples=100, failure_object_points=64)


def test_runs_segments_and_rates():
    m = np.array([True, True, False, True, False, False, True])
    assert runs(m) == [(0, 2), (3, 4), (6, 7)]
    assert segments(m) == [(0, 1), (3, 3), (6, 6)]
    full = np.ones(3, dtype=bool)
    # SR-F counts the one longest segment per sequence (2 of 7 frames here, 3 of 3), coverage every piece
    assert sr_f([m, full]) == pytest.approx(100 * (2 + 3) / 10)
    assert coverage([m, full]) == pytest.approx(100 * 7 / 10)
    assert sr_b([m, full]) == pytest.approx(50.0)


def _mask(t: int, *spans: tuple[int, int]) -> np.ndarray:
    m = np.zeros(t, dtype=bool)
    for a, b in spans:
        m[a:b] = True
    return m


@pytest.mark.parametrize("name, mask, segment, sr_f_pct, coverage_pct, end_to_end", [
    ("one segment from frame 0", _mask(10, (0, 6)), (0, 6), 60.0, 60.0, False),
    ("a fallback gap: the longer piece counts", _mask(10, (0, 3), (4, 10)), (4, 10), 60.0, 90.0, False),
    ("a late start", _mask(10, (2, 9)), (2, 9), 70.0, 70.0, False),
    ("all frames", _mask(10, (0, 10)), (0, 10), 100.0, 100.0, True),
    ("a tie: the earliest counts", _mask(10, (0, 3), (5, 8)), (0, 3), 30.0, 60.0, False),
    ("no successful frame", _mask(10), None, 0.0, 0.0, False),
])
def test_counted_segment_sr_f_sr_b_and_coverage(name, mask, segment, sr_f_pct, coverage_pct, end_to_end):
    assert counted_segment(mask) == segment, name
    expected = np.zeros(10, dtype=bool) if segment is None else _mask(10, segment)
    assert segment_mask(mask).tolist() == expected.tolist()
    assert sr_f([mask]) == pytest.approx(sr_f_pct) and coverage([mask]) == pytest.approx(coverage_pct)
    assert sr_b([mask]) == (100.0 if end_to_end else 0.0)


def test_intersection_of_two_methods_counted_segments():
    ours = _mask(20, (0, 4), (6, 18))  # counted 6-17; 0-3 is a shorter piece
    theirs = _mask(20, (2, 12))
    assert intersection(ours, theirs).tolist() == _mask(20, (6, 12)).tolist()
    assert not intersection(ours, _mask(20, (0, 5))).any()  # overlaps only ours' uncounted piece


def _rule_inputs(t: int):
    joints = np.zeros((t, 52, 3))
    joints[..., 2] = 1.0
    obj = np.zeros((t, 4, 3))
    contact = np.zeros((t, 2), dtype=bool)
    root = np.ones(t)
    return joints, obj, contact, root


def test_success_mask_stops_at_the_first_failure():
    t = 20
    joints, obj, contact, root = _rule_inputs(t)
    root = root.copy()
    root[12:] = 0.1  # rule (iii) fires at frame 12
    mask, fired = success_mask(joints, joints, obj, obj, contact, contact, root, None, TerminationConfig())
    assert mask.tolist() == [True] * 12 + [False] * 8
    assert fired[0]["root_height"] == 12 and fired[0]["object"] is None


def test_contact_rule_and_simulated_pieces():
    t = 30
    joints, obj, contact, root = _rule_inputs(t)
    required = np.zeros((t, 2), dtype=bool)
    required[:, 1] = True  # right hand must touch; simulated contact never does
    simulated = np.ones(t, dtype=bool)
    simulated[5] = False  # kinematic fallback at frame 5 splits the rollout in two pieces
    mask, fired = success_mask(joints, joints, obj, obj, contact, required, root, simulated, TerminationConfig())
    # piece 0..4 never exceeds 10 missing frames; piece 6.. fails when the counter passes 10 (frame 16)
    assert mask[:5].all() and not mask[5]
    assert fired[1]["contact"] == 16
    assert mask[6:16].all() and not mask[16:].any()


def test_surface_samples_lie_on_the_geoms_and_feet_on_the_ground():
    offsets = DEFAULT_SKELETON_OFFSETS
    surf = human_surface(offsets, 3000, 0)
    root = np.array([[0.0, 0.0, standing_pelvis_height(offsets)]])
    pts = human_points(root, np.zeros((1, 52, 3)), offsets, surf)[0]
    assert pts[:, 2].min() == pytest.approx(0.0, abs=1e-6)  # soles on the ground in the rest pose
    assert 1.5 < pts[:, 2].max() < 1.9
    assert (surf.hand == 1).sum() > 50 and (surf.hand == 2).sum() > 50
    # same parameters on a rotated pose: points move rigidly with the root
    turn = Rotation.from_euler("z", 40, degrees=True)
    rot = np.zeros((1, 52, 3))
    rot[0, 0] = turn.as_rotvec()
    moved = human_points(root, rot, offsets, surf)[0]
    assert np.allclose(moved - root, turn.apply(pts - root), atol=1e-9)


def test_identical_sequences_give_zero_errors_and_full_success():
    seq = box_sequence(num_frames=30)
    ev = evaluate_sequence(seq, seq, seq, cfg=SMALL)
    m = ev.metrics
    assert m["sr_f"] == 100.0 and m["coverage"] == 100.0 and m["tracked_end_to_end"]
    assert m["segments"] == "0-29" and m["segment"] == "0-29" and m["accuracy_frames"] == 30
    for key in ("human_cd_cm", "object_cd_cm", "mpjpe_cm", "mpjpe_world_cm", "object_pos_cm", "object_rot_deg",
                "accel_err_ms2"):
        assert m[key] == pytest.approx(0.0, abs=1e-6), key


def test_noisy_prediction_has_errors_and_rigid_motion_keeps_aligned_chamfer():
    gt = box_sequence(num_frames=30)
    pred = add_noise(gt, "medium", 1)
    ev = evaluate_sequence(pred, pred, gt, cfg=SMALL)
    assert ev.metrics["human_cd_cm"] > 0.1 and ev.metrics["mpjpe_world_cm"] > 1.0

    turn = Rotation.from_euler("z", 70, degrees=True)
    shift = np.array([2.0, -1.0, 0.0])

    def move(s):
        root_rot = (turn * Rotation.from_rotvec(s.joint_rot[:, 0])).as_rotvec()
        jr = s.joint_rot.copy()
        jr[:, 0] = root_rot
        return s.replace(root_pos=turn.apply(s.root_pos) + shift, joint_rot=jr,
                         object_pos=turn.apply(s.object_pos) + shift,
                         object_rot=turn.as_matrix()[None] @ s.object_rot)

    moved = evaluate_sequence(move(pred), move(pred), move(gt), cfg=SMALL)
    for key in ("human_cd_cm", "object_cd_cm", "mpjpe_cm", "object_rot_deg"):
        assert moved.metrics[key] == pytest.approx(ev.metrics[key], rel=1e-6), key
    table = markdown_table({"kinematic": aggregate([ev, moved])})
    assert table.startswith("| Method | SR-B") and "| kinematic | 100.0 | 100.0 |" in table


def test_frame_count_mismatch_is_a_user_error():
    from repho.errors import RephoError

    seq = box_sequence(num_frames=30)
    with pytest.raises(RephoError, match="frames"):
        evaluate_sequence(seq, seq, seq.slice(0, 20), cfg=SMALL)


def test_invalid_ground_truth_frames_are_not_scored():
    gt = box_sequence(num_frames=30)
    valid = np.ones(30, dtype=bool)
    valid[10:20] = False
    pred = add_noise(gt, "low", 0)
    ev = evaluate_sequence(pred, pred, gt.replace(valid=valid), cfg=SMALL)
    assert np.isnan(ev.curves["mpjpe_cm"][10:20]).all() and not np.isnan(ev.curves["mpjpe_cm"][:10]).any()


def test_fallback_pieces_sr_f_coverage_and_3d_metrics_on_the_counted_segment_only():
    gt = box_sequence(num_frames=40)
    pred = add_noise(gt, "low", 0)
    simulated = np.ones(40, dtype=bool)
    simulated[[9, 19, 29]] = False  # 4 pieces: 0-8, 10-18, 20-28, 30-39 (the longest, 10 frames)
    ev = evaluate_sequence(pred, pred, gt, np.asarray(pred.contact), simulated, cfg=SMALL)
    m = ev.metrics
    assert m["segments"] == "0-8;10-18;20-28;30-39" and m["segment"] == "30-39"
    assert m["sr_f"] == pytest.approx(25.0) and m["coverage"] == pytest.approx(92.5)
    assert m["successful_frames"] == 37 and m["segment_frames"] == m["accuracy_frames"] == 10
    assert not m["tracked_end_to_end"] and ev.segment.tolist() == _mask(40, (30, 40)).tolist()
    curve = ev.curves["mpjpe_cm"]
    assert np.isnan(curve[:30]).all() and not np.isnan(curve[30:]).any()  # Table 1: the counted segment only
    # the Table 2 scorer on the same frames reproduces the numbers exactly
    again = accuracy_on_frames(pred, gt, ev.segment, SMALL)
    for key in ("human_cd_cm", "object_cd_cm", "mpjpe_cm", "object_rot_deg", "accel_err_ms2"):
        assert again[key] == pytest.approx(m[key], rel=1e-9), key
    # without the Chamfer distances the other metrics are the same numbers
    quick = accuracy_on_frames(pred, gt, ev.segment, SMALL, chamfer=False)
    assert quick["human_cd_cm"] is None and quick["object_cd_cm"] is None and m["human_cd_cm"] > 0
    for key in ("mpjpe_cm", "mpjpe_world_cm", "object_pos_cm", "object_rot_deg", "accel_err_ms2", "accuracy_frames"):
        assert quick[key] == again[key], key
    # on other frames it scores those: the alignment is refitted there
    early = accuracy_on_frames(pred, gt, _mask(40, (0, 9)), SMALL)
    assert early["accuracy_frames"] == 9 and early["mpjpe_world_cm"] != pytest.approx(m["mpjpe_world_cm"])
    assert accuracy_on_frames(pred, None, ev.segment, SMALL)["mpjpe_cm"] is None

    row = aggregate([ev, evaluate_sequence(gt, gt, gt, cfg=SMALL)])
    assert row["sr_f"] == pytest.approx(100 * (10 + 40) / 80) and row["coverage"] == pytest.approx(100 * 77 / 80)
    assert row["sr_b"] == 50.0 and row["accuracy_frames"] == 50
    assert row["mpjpe_world_cm"] == pytest.approx(m["mpjpe_world_cm"] * 10 / 50)  # the clean clip scores 0


def test_aggregate_accuracy_weights_by_scored_frames_and_tables_format():
    def metrics(value, frames):
        return {**{k: value for k in ("human_cd_cm", "object_cd_cm", "mpjpe_cm", "mpjpe_world_cm", "object_pos_cm",
                                      "object_rot_deg", "accel_err_ms2")}, "accuracy_frames": frames}

    out = aggregate_accuracy([metrics(1.0, 10), metrics(4.0, 30), metrics(None, 0)])
    assert out["mpjpe_cm"] == pytest.approx((10 * 1.0 + 30 * 4.0) / 40) and out["accuracy_frames"] == 40
    assert aggregate_accuracy([metrics(None, 0)])["mpjpe_cm"] is None
    table = markdown_table({"recover on recover ∩ baseline": out}, INTERSECTION_COLUMNS)
    assert table.startswith("| Method | Frames | CD-H cm") and "| recover on recover ∩ baseline | 40 | 3.2 |" in table
