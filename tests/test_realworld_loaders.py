"""Each camera-frame loader round-trips a small file written in its documented layout.

Checked on a known pose: a person standing upright in a pitched camera (y down) ends up upright on
z = 0 (toes on the ground, head above pelvis), the box resting on the floor sits on z = 0, and the
frames, names, gender, validity and warnings are what the file says.
"""

from __future__ import annotations

from pathlib import Path

import joblib
import numpy as np
import pytest
import torch
import trimesh
from _realworld_fakes import (
    object_track,
    standing_params,
    write_box_mesh,
    write_fake_models,
    write_json,
    write_pickle,
)

from repho.cli.main import main
from repho.data.loaders.registry import LoadOptions, load_sequence
from repho.data.rotations import matrix_to_axis_angle

T = 12
TILT = 20.0


@pytest.fixture(scope="module")
def root(tmp_path_factory) -> Path:
    r = tmp_path_factory.mktemp("ds")
    write_fake_models(r / "models")
    write_box_mesh(r / "objects" / "boxtiny" / "boxtiny_f1000.ply")
    write_box_mesh(r / "objs" / "01.ply")
    return r


def _params():
    poses, betas, trans, cam = standing_params(T, TILT)
    rot, otr = object_track(T, cam)
    return poses, betas, trans, rot, otr


def _assert_standing(seq, tol=0.02):
    j = seq.joint_positions()
    toes = j[:, [10, 11], 2].min(1)
    assert np.abs(toes).max() < tol, toes
    assert (j[:, 15, 2] > j[:, 0, 2] + 0.5).all() and (j[:, 0, 2] > 0.8).all()
    obj_low = seq.object_vertices_world()[..., 2].min(1)
    assert np.abs(obj_low).max() < tol, obj_low


def write_vistracker_packed(root: Path, valid=None) -> Path:
    poses, betas, trans, rot, otr = _params()
    scales = np.linspace(1.0, 1.02, T)
    data = dict(poses=poses, betas=betas, trans=trans, obj_angles=np.swapaxes(rot, 1, 2),
                obj_trans=otr / scales[:, None], obj_scales=scales, frames=[f"t{i:04d}.000" for i in range(T)],
                gender="female", recon_exist=np.ones(T, bool) if valid is None else valid)
    p = root / ("recon_test" if valid is None else "recon_gaps") / "Date03_Sub03_boxtiny_k1.pkl"
    p.parent.mkdir(parents=True, exist_ok=True)
    joblib.dump(data, p)
    return p


def write_vistracker_frames(root: Path) -> Path:
    poses, betas, trans, rot, otr = _params()
    seq = root / "recon_frames" / "Date03_Sub03_boxtiny"
    for i in range(T):
        if i == 4:
            (seq / f"t{i:04d}.033").mkdir(parents=True, exist_ok=True)  # a frame without reconstruction
            continue
        d = seq / f"t{i:04d}.033" / "vistracker"
        write_pickle(d / "k1.smpl.pkl", {"pose": poses[i], "betas": betas[i], "trans": trans[i]})
        write_pickle(d / "k1.object.pkl", {"rot": rot[i].T, "trans": otr[i], "scale": 1.0})
    return seq


def write_behave(root: Path) -> Path:
    poses, betas, trans, rot, otr = _params()
    seq = root / "sequences" / "Date03_Sub03_boxtiny_move"
    write_json(seq / "info.json", {"cat": "boxtiny", "gender": "male", "kinects": [0, 1, 2, 3]})
    for i in range(T):
        fr = seq / f"t{i:04d}.000"
        write_pickle(fr / "person" / "fit02" / "person_fit.pkl", {"pose": poses[i], "betas": betas[i], "trans": trans[i]})
        write_pickle(fr / "boxtiny" / "fit01" / "boxtiny_fit.pkl", {"angle": matrix_to_axis_angle(rot[i]), "trans": otr[i]})
    return seq


def write_behave_npz(root: Path) -> Path:
    poses, betas, trans, rot, otr = _params()
    seq = root / "sequences30" / "Date03_Sub03_boxtiny_move"
    seq.mkdir(parents=True)
    times = np.array([f"t0010.{int(round(1000 * i / 30)):03d}" for i in range(T)])
    np.savez(seq / "smpl_fit_all.npz", poses=poses, betas=betas, trans=trans, frame_times=times)
    np.savez(seq / "object_fit_all.npz", angles=matrix_to_axis_angle(rot), trans=otr, frame_times=times)
    write_json(seq / "info.json", {"cat": "boxtiny", "gender": "male"})
    return seq


def write_intercap(root: Path) -> Path:
    poses, betas, trans, rot, otr = _params()
    frames = [{"global_orient": poses[i, :3][None], "body_pose": poses[i, 3:66][None],
               "left_hand_pose": np.zeros((1, 12)), "right_hand_pose": np.zeros((1, 12)),
               "jaw_pose": np.zeros((1, 3)), "leye_pose": np.zeros((1, 3)), "reye_pose": np.zeros((1, 3)),
               "expression": np.zeros((1, 10)), "betas": betas[i][None], "transl": trans[i][None],
               "ob_pose": matrix_to_axis_angle(rot[i])[None], "ob_trans": otr[i][None]} for i in range(T)]
    write_json(root / "Data" / "calibration_third" / "Color.json", {"R": [0.0, 0.0, 0.0], "T": [0.0, 0.0, 0.0]})
    return write_pickle(root / "Res" / "03" / "01" / "Seg_0" / "res.pkl", frames)


def write_intertrack(root: Path) -> Path:
    poses, betas, trans, rot, otr = _params()
    pts = trimesh.sample.sample_surface(trimesh.creation.box(extents=(0.4, 0.3, 0.3)), 400, seed=0)[0]
    scale = 1.0 + 0.04 * np.sin(np.arange(T))
    pad = np.zeros((2500 - T, 3))  # InterTrack allocates 2500 rows for the optimised object pose
    ck = {"obj_pts_canonical": torch.tensor(pts[None] / np.median(scale)),
          "obj_rot_axis": torch.tensor(np.concatenate([matrix_to_axis_angle(rot), pad])),
          "obj_trans": torch.tensor(np.concatenate([otr, pad])), "obj_scale": torch.tensor(scale[:, None]), "poses_hum": torch.tensor(poses),
          "betas_hum": torch.tensor(betas[:1]), "transl_smpl": torch.tensor(trans), "cfg": {"note": "not used"}}
    p = root / "intertrack" / "checkpoint-Date03_Sub03_boxtiny_k1.pth"
    p.parent.mkdir(parents=True, exist_ok=True)
    torch.save(ck, p)
    return p


WRITERS = {
    "vistracker": write_vistracker_packed, "vistracker-frames": write_vistracker_frames, "behave": write_behave,
    "behave-30fps": write_behave_npz, "intercap": write_intercap, "intertrack": write_intertrack,
}


@pytest.fixture(scope="module")
def inputs(root) -> dict[str, Path]:
    """One input of every layout, written once."""
    return {name: writer(root) for name, writer in WRITERS.items()}


@pytest.mark.parametrize("name", sorted(WRITERS))
def test_round_trip_default_skeleton_is_upright_on_the_ground(inputs, name):
    loaded = load_sequence(inputs[name])  # format detected
    assert loaded.format == name.replace("-30fps", "")
    seq = loaded.sequence
    assert seq.num_frames == T and seq.contact is not None and seq.contact.shape == (T, 2)
    _assert_standing(seq, tol=0.03)
    assert any("default skeleton" in w for w in loaded.warnings)
    assert any("ground from" in w for w in loaded.warnings)
    assert seq.object_name == ("suitcase1" if name == "intercap" else "boxtiny")
    assert seq.gender == {"vistracker": "female", "intercap": "female"}.get(name, "male")


def test_vistracker_packed_with_body_model_scale_gender_and_missing_frames(root):
    valid = np.ones(T, bool)
    valid[[3, 7]] = False
    path = write_vistracker_packed(root, valid)
    loaded = load_sequence(path, options=LoadOptions(body_models=root / "models"))
    seq = loaded.sequence
    assert seq.gender == "female" and seq.valid.tolist() == valid.tolist()
    assert any("2 of 12 frames have no reconstruction" in w for w in loaded.warnings)
    assert any("object scale varies" in w for w in loaded.warnings)
    _assert_standing(seq, tol=0.02)
    assert not any("default skeleton" in w for w in loaded.warnings)


def test_behave_npz_30fps_and_frames_folder_missing_frame(inputs, root):
    loaded = load_sequence(inputs["behave-30fps"], options=LoadOptions(body_models=root / "models"))
    assert loaded.format == "behave" and abs(loaded.sequence.fps - 30.0) < 0.5
    _assert_standing(loaded.sequence)
    keyframes = load_sequence(inputs["behave"])
    assert keyframes.sequence.fps == 1.0  # keyframes t0000.000, t0001.000, ...
    assert any("too sparse to track" in w for w in keyframes.warnings)
    frames = load_sequence(inputs["vistracker-frames"]).sequence
    assert frames.valid.tolist() == [i != 4 for i in range(T)]


def test_behave_npz_matches_human_and_object_by_frame_time(root, tmp_path):
    poses, betas, trans, rot, otr = _params()
    seq = tmp_path / "Date03_Sub03_boxtiny"
    seq.mkdir()
    times = np.array([f"t0010.{int(round(1000 * i / 30)):03d}" for i in range(T)])
    keep = np.arange(T) != 5  # the object fit of frame 5 is missing
    np.savez(seq / "smpl_fit_all.npz", poses=poses, betas=betas, trans=trans, frame_times=times,
             gender=np.array("female"))
    np.savez(seq / "object_fit_all.npz", angles=matrix_to_axis_angle(rot)[keep], trans=otr[keep],
             frame_times=times[keep])
    loaded = load_sequence(seq, options=LoadOptions(object_mesh=root / "objects/boxtiny/boxtiny_f1000.ply"))
    assert loaded.sequence.valid.tolist() == keep.tolist() and loaded.sequence.gender == "female"
    assert any("1 frame times have a human or an object fit but not both" in w for w in loaded.warnings)
    _assert_standing(loaded.sequence, tol=0.03)


def test_vistracker_ground_truth_pack_with_axis_angle_objects(root, tmp_path):
    poses, betas, trans, rot, otr = _params()
    p = tmp_path / "Date03_Sub03_boxtiny_GT-packed.pkl"
    joblib.dump(dict(poses=poses, betas=betas, trans=trans, obj_angles=matrix_to_axis_angle(rot), obj_trans=otr,
                     gender="male"), p)
    loaded = load_sequence(p, options=LoadOptions(object_mesh=root / "objects/boxtiny/boxtiny_f1000.ply"))
    assert loaded.format == "vistracker"
    _assert_standing(loaded.sequence, tol=0.03)


def test_intercap_pca_hands_decoded_with_the_smplx_hand_basis(root, tmp_path):
    from repho.data.body_model import SMPL_TO_REPHO

    from _realworld_fakes import write_fake_smplx

    models = write_fake_models(tmp_path / "models")
    rng = np.random.default_rng(5)
    basis = dict(np.load(write_fake_smplx(models / "SMPLX_FEMALE.npz")))
    poses, betas, trans, rot, otr = _params()
    pca = rng.normal(0, 1, (T, 12))
    frames = [{"global_orient": poses[i, :3], "body_pose": poses[i, 3:66], "left_hand_pose": pca[i],
               "right_hand_pose": np.zeros(12), "betas": betas[i], "transl": trans[i],
               "ob_pose": matrix_to_axis_angle(rot[i]), "ob_trans": otr[i]} for i in range(T)]
    res = write_pickle(tmp_path / "Res" / "03" / "01" / "Seg_0" / "res.pkl", frames)
    mesh = LoadOptions(object_mesh=root / "objs" / "01.ply")
    flat = load_sequence(res, options=mesh)
    assert np.allclose(flat.sequence.joint_rot[:, 22:], 0.0) and any("hands set flat" in w for w in flat.warnings)
    decoded = load_sequence(res, options=LoadOptions(object_mesh=root / "objs" / "01.ply", body_models=models))
    assert any("decoded with the SMPL-X hand basis" in w for w in decoded.warnings)
    want = (pca @ basis["hands_componentsl"][:12] + basis["hands_meanl"]).reshape(T, 15, 3) @ SMPL_TO_REPHO.T
    assert np.allclose(decoded.sequence.joint_rot[:, 22:37], want, atol=1e-9)
    assert np.allclose(decoded.sequence.joint_rot[:, 37:52], basis["hands_meanr"].reshape(15, 3) @ SMPL_TO_REPHO.T)


def test_intercap_skeleton_from_the_smplx_model(root, tmp_path):
    from _realworld_fakes import write_fake_smplx

    from repho.data.default_skeleton import DEFAULT_SKELETON_OFFSETS

    models = write_fake_models(tmp_path / "models")
    write_fake_smplx(models / "SMPLX_FEMALE.npz", scale=1.1)
    res = write_intercap(tmp_path)
    loaded = load_sequence(res, options=LoadOptions(body_models=models, object_mesh=root / "objs" / "01.ply"))
    assert np.allclose(loaded.sequence.skeleton_offsets, 1.1 * DEFAULT_SKELETON_OFFSETS, atol=1e-9)
    assert any("skeleton from the SMPL-X model" in w for w in loaded.warnings)


def test_intercap_repackaged_in_behave_layout(root):
    """VisTracker / InterTrack's BEHAVE-style InterCap folders: no info.json, object and gender from the name."""
    poses, betas, trans, rot, otr = _params()
    seq = root / "icap" / "ICapS01_sub03_obj01_Seg_0"
    for i in range(T):
        fr = seq / f"t{i:04d}.000"
        write_pickle(fr / "person" / "fit02" / "person_fit.pkl", {"pose": poses[i], "betas": betas[i], "trans": trans[i]})
        write_pickle(fr / "obj01" / "fit01" / "obj01_fit.pkl", {"angle": matrix_to_axis_angle(rot[i]), "trans": otr[i]})
    loaded = load_sequence(seq)
    assert loaded.format == "behave" and loaded.sequence.object_name == "suitcase1"
    assert loaded.sequence.gender == "female"  # InterCap subject 03
    _assert_standing(loaded.sequence, tol=0.03)


def test_contact_labels_from_hand_vertices(root, tmp_path):
    """The box is put on the left wrist for the first half of the frames: left contact there only."""
    from repho.data.body_model import load_body_model

    poses, betas, trans, rot, otr = _params()
    model = load_body_model("male", root / "models")
    from scipy.spatial.transform import Rotation

    j = model.rest_joints(np.zeros(10))
    wrist = Rotation.from_rotvec(poses[:, :3]).apply(j[20] - j[0]) + j[0] + trans
    otr[: T // 2] = wrist[: T // 2]
    data = dict(poses=poses, betas=betas, trans=trans, obj_angles=np.swapaxes(rot, 1, 2), obj_trans=otr,
                obj_scales=np.ones(T), gender="male")
    p = tmp_path / "Date03_Sub03_boxtiny_k1.pkl"
    joblib.dump(data, p)
    seq = load_sequence(p, options=LoadOptions(body_models=root / "models",
                                               object_mesh=root / "objects/boxtiny/boxtiny_f1000.ply")).sequence
    assert seq.contact[: T // 2, 0].all() and not seq.contact[T // 2:, 0].any()
    assert not seq.contact[:, 1].any()


@pytest.mark.parametrize("name", sorted(WRITERS))
def test_inspect_and_convert_through_the_cli(inputs, root, name, tmp_path, capsys):
    path = inputs[name]
    assert main(["inspect", str(path), "--body-models", str(root / "models")]) == 0
    out = capsys.readouterr().out
    assert f"frames:   {T}" in out and "ground from" in out and "contact:" in out
    target = tmp_path / "out.npz"
    fmt = name.replace("-30fps", "")
    assert main(["convert", str(path), str(target), "--format", fmt, "--up-axis", "-y"]) == 0
    assert target.is_file()
