"""Broken inputs of every camera-frame format: one clear one-line error through the CLI, exit 2,
no traceback and no (partial) output file."""

from __future__ import annotations

from pathlib import Path

import joblib
import numpy as np
import pytest
import torch
from _realworld_fakes import object_track, standing_params, write_box_mesh, write_json, write_pickle

from repho.cli.main import main

T = 6


def _good_packed() -> dict:
    poses, betas, trans, cam = standing_params(T, 10.0)
    rot, otr = object_track(T, cam)
    return dict(poses=poses, betas=betas, trans=trans, obj_angles=np.swapaxes(rot, 1, 2), obj_trans=otr,
                obj_scales=np.ones(T), gender="male")


def _packed(root: Path, **changes) -> Path:
    d = _good_packed()
    for k, v in changes.items():
        if v is None:
            del d[k]
        else:
            d[k] = v
    p = root / "Date03_Sub03_boxtiny_k1.pkl"
    joblib.dump(d, p)
    return p


def _with_mesh(root: Path, text: str | None = None) -> None:
    path = root / "objects" / "boxtiny" / "boxtiny_f1000.ply"
    if text is None:
        write_box_mesh(path)
    else:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)


def truncated_pickle(root):
    _with_mesh(root)
    p = _packed(root)
    p.write_bytes(p.read_bytes()[:200])
    return p, None, "not a readable pickle"


def wrong_shape(root):
    _with_mesh(root)
    return _packed(root, poses=np.zeros((T, 72))), None, "poses: shape (6, 72)"


def nan_pose(root):
    _with_mesh(root)
    poses = _good_packed()["poses"]
    poses[2, 10] = np.nan
    return _packed(root, poses=poses), None, "poses: NaN or Inf at frame 2"


def mismatched_frames(root):
    _with_mesh(root)
    return _packed(root, obj_trans=np.zeros((T - 1, 3))), None, "obj_trans: has 5 frames but poses has 6"


def missing_key(root):
    _with_mesh(root)
    return _packed(root, obj_angles=None), None, "obj_angles: missing"


def empty_mesh(root):
    _with_mesh(root, "ply\nformat ascii 1.0\nelement vertex 0\nelement face 0\nend_header\n")
    return _packed(root), None, "empty"


def non_manifold_mesh(root):
    verts = "0 0 0\n1 0 0\n0 1 0\n0 -1 0\n0 0 1\n"
    faces = "3 0 1 2\n3 1 0 3\n3 0 1 4\n"
    _with_mesh(root, "ply\nformat ascii 1.0\nelement vertex 5\nproperty float x\nproperty float y\nproperty float z\n"
                     "element face 3\nproperty list uchar int vertex_indices\nend_header\n" + verts + faces)
    return _packed(root), None, "non-manifold mesh"


def no_mesh_anywhere(root):
    return _packed(root), None, "no mesh for object 'boxtiny': give --object-mesh"


def wrong_format(root):
    _with_mesh(root)
    return _packed(root), "behave", "expected a BEHAVE sequence folder"


def unknown_format(root):
    return _packed(root), "nosuch", "unknown format 'nosuch'"


def behave_bad_json(root):
    seq = root / "sequences" / "Date03_Sub03_boxtiny"
    (seq / "t0001.000" / "person").mkdir(parents=True)
    (seq / "info.json").write_text("{not json")
    return seq, None, "info.json: not valid JSON"


def behave_truncated_fit(root):
    _with_mesh(root)
    seq = root / "sequences" / "Date03_Sub03_boxtiny"
    write_json(seq / "info.json", {"cat": "boxtiny", "gender": "male"})
    for i in range(3):
        write_pickle(seq / f"t000{i}.000" / "person" / "fit02" / "person_fit.pkl",
                     {"pose": np.zeros(156), "betas": np.zeros(10), "trans": np.zeros(3)})
        write_pickle(seq / f"t000{i}.000" / "boxtiny" / "fit01" / "boxtiny_fit.pkl", {"angle": np.zeros(3)})
    return seq, None, "boxtiny_fit.pkl: trans: missing"


def intercap_not_a_list(root):
    return write_pickle(root / "Res" / "01" / "01" / "Seg_0" / "res.pkl", {"a": 1}), None, \
        "expected a list of at least 2 per-frame dicts"


def intercap_missing_object_pose(root):
    fr = {"global_orient": np.zeros(3), "body_pose": np.zeros(63), "betas": np.zeros(10), "transl": np.zeros(3)}
    return write_pickle(root / "Res" / "01" / "01" / "Seg_0" / "res.pkl", [fr, fr]), None, "frame 0: ob_pose: missing"


def intertrack_truncated(root):
    p = root / "checkpoint-Date03_Sub03_boxtiny_k1.pth"
    torch.save({"a": torch.zeros(100)}, p)
    p.write_bytes(p.read_bytes()[:100])
    return p, None, "not a readable torch checkpoint"


def intertrack_missing_key(root):
    p = root / "checkpoint-Date03_Sub03_boxtiny_k1.pth"
    torch.save({"obj_pts_canonical": torch.zeros(1, 10, 3)}, p)
    return p, None, "obj_rot_axis: missing"


def frames_none_reconstructed(root):
    _with_mesh(root)
    seq = root / "Date03_Sub03_boxtiny"
    for i in range(3):
        (seq / f"t000{i}.000" / "vt").mkdir(parents=True)
    write_pickle(seq / "t0000.000" / "vt" / "k1.smpl.pkl", {"pose": np.zeros(156), "betas": np.zeros(10),
                                                           "trans": np.zeros(3)})
    return seq, None, "no frame has a reconstruction"


CASES = [truncated_pickle, wrong_shape, nan_pose, mismatched_frames, missing_key, empty_mesh, non_manifold_mesh,
         no_mesh_anywhere, wrong_format, unknown_format, behave_bad_json, behave_truncated_fit, intercap_not_a_list,
         intercap_missing_object_pose, intertrack_truncated, intertrack_missing_key, frames_none_reconstructed]


@pytest.mark.parametrize("case", CASES, ids=[c.__name__ for c in CASES])
def test_broken_input_gives_one_line_error_and_no_output(case, tmp_path, capsys):
    path, fmt, expected = case(tmp_path)
    out = tmp_path / "out" / "seq.npz"
    args = ["convert", str(path), str(out)] + (["--format", fmt] if fmt else [])
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("repho: error:") and "\n" not in err and "Traceback" not in err
    assert expected in err, err
    assert not out.exists() and not (out.parent.exists() and any(out.parent.iterdir()))
