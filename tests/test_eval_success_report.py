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
from repho.eval.report import aggregate, evaluate_sequence, markdown_table
from repho.eval.success import runs, segments, sr_b, sr_f, success_mask
from repho.eval.surface import human_points, human_surface
from repho.task.config import TerminationConfig

SMALL = dataclasses.replace(METRICS, surface_samples=600, align_samples=100, failure_object_points=64)


def test_runs_segments_and_rates():
    m = np.array([True, True, False, True, False, False, True])
    assert runs(m) == [(0, 2), (3, 4), (6, 7)]
    assert segments(m) == [(0, 1), (3, 3), (6, 6)]
    full = np.ones(3, dtype=bool)
    assert sr_f([m, full]) == pytest.approx(100 * 7 / 10)
    assert sr_b([m, full]) == pytest.approx(50.0)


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
    assert m["sr_f"] == 100.0 and m["tracked_end_to_end"] and m["segments"] == "0-29"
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
