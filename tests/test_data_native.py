"""Native .npz: bit-exact round trip, and bad files giving one error line through the CLI."""

import numpy as np
import pytest
import trimesh

from _data_fakes import fake_motion
from repho.cli.main import main
from repho.data.default_skeleton import DEFAULT_SKELETON_OFFSETS
from repho.data.sequence import HOISequence, load, save
from repho.errors import RephoError


def _seq() -> HOISequence:
    m = fake_motion(6)
    box = trimesh.creation.box(extents=(0.3, 0.2, 0.1))
    contact = np.zeros((6, 2), bool)
    contact[2:4, 1] = True
    return HOISequence(
        fps=30.0, skeleton_offsets=DEFAULT_SKELETON_OFFSETS.copy(), root_pos=m["root_pos"],
        joint_rot=m["joint_rot"].astype(np.float32), object_name="box", object_pos=m["obj_pos"],
        object_rot=m["obj_rot"], object_vertices=np.asarray(box.vertices), object_faces=np.asarray(box.faces, np.int32),
        betas=np.arange(10, dtype=np.float64), gender="female", contact=contact, valid=np.ones(6, bool),
    )


def _arrays(path):
    with np.load(path) as npz:
        return {k: npz[k] for k in npz.files}


def _rewrite(src, dst, **changes):
    data = _arrays(src)
    for k, v in changes.items():
        if v is None:
            data.pop(k)
        else:
            data[k] = v
    with open(dst, "wb") as fh:
        np.savez(fh, **data)
    return dst


def test_round_trip_bit_exact(tmp_path):
    seq = _seq()
    path = save(seq, tmp_path / "a.npz")
    back = load(path)
    for key in ("skeleton_offsets", "root_pos", "joint_rot", "object_pos", "object_rot", "object_vertices",
                "object_faces", "betas", "contact", "valid"):
        a, b = getattr(seq, key), getattr(back, key)
        assert a.dtype == b.dtype and a.shape == b.shape and np.array_equal(a, b), key
    assert (back.fps, back.object_name, back.gender) == (30.0, "box", "female")
    save(back, tmp_path / "b.npz")
    first, second = _arrays(tmp_path / "a.npz"), _arrays(tmp_path / "b.npz")
    assert first.keys() == second.keys()
    for k in first:
        assert first[k].dtype == second[k].dtype and np.array_equal(first[k], second[k]), k


def _bad_files(tmp_path):
    good = save(_seq(), tmp_path / "good.npz")
    data = _arrays(good)
    trunc = tmp_path / "truncated.npz"
    trunc.write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    nan_rot = data["joint_rot"].copy()
    nan_rot[3, 7, 1] = np.nan
    skew = data["object_rot"].copy()
    skew[2] *= 1.1
    faces = data["object_faces"].copy()
    faces[0, 0] = 99
    return {
        "truncated": (trunc, "not a readable .npz"),
        "wrong_shape": (_rewrite(good, tmp_path / "shape.npz", root_pos=data["root_pos"][:, :2]), "root_pos: shape"),
        "nan": (_rewrite(good, tmp_path / "nan.npz", joint_rot=nan_rot), "joint_rot: non-finite value at index (3, 7, 1)"),
        "missing_key": (_rewrite(good, tmp_path / "missing.npz", object_pos=None), "object_pos: missing"),
        "schema": (_rewrite(good, tmp_path / "schema.npz", schema=np.array("repho.hoi/9")), "schema: unknown schema"),
        "not_rotation": (_rewrite(good, tmp_path / "rot.npz", object_rot=skew), "object_rot: frame 2 is not a rotation"),
        "one_frame": (_rewrite(good, tmp_path / "short.npz", **{k: data[k][:1] for k in
                      ("root_pos", "joint_rot", "object_pos", "object_rot", "contact", "valid")}), "at least 2 frames"),
        "face_index": (_rewrite(good, tmp_path / "faces.npz", object_faces=faces), "object_faces: face index out of range"),
        "empty_mesh": (_rewrite(good, tmp_path / "empty.npz", object_vertices=np.zeros((0, 3)),
                                object_faces=np.zeros((0, 3), np.int64)), "object mesh is empty"),
    }


@pytest.mark.parametrize("case", ["truncated", "wrong_shape", "nan", "missing_key", "schema", "not_rotation",
                                  "one_frame", "face_index", "empty_mesh"])
def test_bad_native_file_one_line_error(tmp_path, capsys, case):
    path, message = _bad_files(tmp_path)[case]
    out = tmp_path / "out" / "converted.npz"
    code = main(["convert", str(path), str(out), "--format", "native"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code != 0 and len(err) == 1, err
    assert err[0].startswith(f"repho: error: {path}") and message in err[0], err[0]
    assert not out.exists()
    assert not out.parent.exists() or not list(out.parent.iterdir())
    assert main(["inspect", str(path), "--format", "native"]) != 0
    assert len(capsys.readouterr().err.strip().splitlines()) == 1



def test_simulated_flags_round_trip_and_slice_and_old_files_without_them(tmp_path):
    seq = _seq()
    simulated = np.array([True, True, False, True, True, False])
    hand = np.zeros((6, 2), bool)
    hand[3, 0] = True
    flagged = seq.replace(simulated=simulated, simulated_contact=hand)
    back = load(save(flagged, tmp_path / "flagged.npz"))
    assert back.simulated.tolist() == simulated.tolist() and np.array_equal(back.simulated_contact, hand)
    assert back.slice(2, 5).simulated.tolist() == [False, True, True]
    assert back.slice(2, 5).simulated_contact[1].tolist() == [True, False]
    plain = load(save(seq, tmp_path / "plain.npz"))  # a file without the keys (as every older file)
    assert plain.simulated is None and plain.simulated_contact is None
    assert "simulated" not in _arrays(tmp_path / "plain.npz")


def test_simulated_flags_are_checked():
    seq = _seq()
    with pytest.raises(RephoError, match="simulated_contact: given without simulated"):
        seq.replace(simulated_contact=np.zeros((6, 2), bool))
    with pytest.raises(RephoError, match="simulated: must be boolean"):
        seq.replace(simulated=np.ones(6))
    with pytest.raises(RephoError, match="simulated: has 5 frames"):
        seq.replace(simulated=np.ones(5, bool))
