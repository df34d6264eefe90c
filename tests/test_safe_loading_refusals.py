"""No input file, body model or checkpoint runs code when repho reads it.

Every pickle-based format gets a file whose unpickling would create a marker file, once through
``os.system`` (a shell command) and once through ``builtins.open``: repho refuses it with the one-line
``<file>: refused: it would import <module>.<name> (...)``, exit status 2, and the marker never appears.
"""

from __future__ import annotations

import builtins
import os
import pickle
from collections.abc import Callable
from pathlib import Path

import joblib
import numpy as np
import pytest
import torch
from _realworld_fakes import fake_model_dict, object_track, standing_params, write_box_mesh, write_json, write_pickle

from repho.cli.main import main
from repho.data import body_model as bm
from repho.errors import RefusedInput
from repho.rl.checkpoint import FORMAT, load_checkpoint
from repho.utils.safe_pickle import load_pickle

T = 4


class _Shell:
    """Unpickles as ``os.system("touch <marker>")``."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return os.system, (f"touch '{self.marker}'",)


class _Open:
    """Unpickles as ``open(<marker>, "w")``."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return builtins.open, (str(self.marker), "w")


PAYLOADS: dict[str, tuple[type, str]] = {
    "shell": (_Shell, f"{os.system.__module__}.system"),
    "open": (_Open, f"{builtins.open.__module__}.open"),
}
"""Payload class and the global its refusal names."""


def _pack(evil) -> dict:
    poses, betas, trans, cam = standing_params(T)
    rot, otr = object_track(T, cam)
    return dict(poses=evil, betas=betas, trans=trans, obj_angles=np.swapaxes(rot, 1, 2), obj_trans=otr,
                obj_scales=np.ones(T), gender="male")


def _vistracker_joblib(root: Path, evil) -> Path:
    p = root / "recon" / "Date03_Sub03_boxtiny_k1.pkl"
    p.parent.mkdir(parents=True)
    joblib.dump(_pack(evil), p)
    return p


def _vistracker_pickle(root: Path, evil) -> Path:
    return write_pickle(root / "recon" / "Date03_Sub03_boxtiny_k1.pkl", _pack(evil))


def _vistracker_frames(root: Path, evil) -> Path:
    seq = root / "Date03_Sub03_boxtiny"
    for i in range(2):
        frame = seq / f"t000{i}.000" / "vt"
        write_pickle(frame / "k1.smpl.pkl", {"pose": evil, "betas": np.zeros(10), "trans": np.zeros(3)})
        write_pickle(frame / "k1.object.pkl", {"rot": np.eye(3), "trans": np.zeros(3)})
    return seq


def _behave(root: Path, evil) -> Path:
    seq = root / "sequences" / "Date03_Sub03_boxtiny_move"
    write_json(seq / "info.json", {"cat": "boxtiny", "gender": "male"})
    for i in range(2):
        write_pickle(seq / f"t000{i}.000" / "person" / "fit02" / "person_fit.pkl",
                     {"pose": evil, "betas": np.zeros(10), "trans": np.zeros(3)})
        write_pickle(seq / f"t000{i}.000" / "boxtiny" / "fit01" / "boxtiny_fit.pkl", {"angle": np.zeros(3), "trans": np.zeros(3)})
    return seq


def _behave_npz(root: Path, evil) -> Path:
    seq = root / "Date03_Sub03_boxtiny"
    seq.mkdir()
    times = np.array([f"t0010.{i:03d}" for i in range(T)])
    np.savez(seq / "smpl_fit_all.npz", poses=np.array([evil], dtype=object), betas=np.zeros((T, 10)),
             trans=np.zeros((T, 3)), frame_times=times)
    np.savez(seq / "object_fit_all.npz", angles=np.zeros((T, 3)), trans=np.zeros((T, 3)), frame_times=times)
    return seq


def _intercap(root: Path, evil) -> Path:
    return write_pickle(root / "Res" / "03" / "01" / "Seg_0" / "res.pkl", [{"global_orient": evil}, {}])


def _intertrack(root: Path, evil) -> Path:
    p = root / "checkpoint-Date03_Sub03_boxtiny_k1.pth"
    torch.save({"poses_hum": torch.zeros(T, 156), "cfg": evil}, p)
    return p


def _motion_pt(root: Path, evil) -> Path:
    p = root / "clip.pt"
    torch.save(evil, p)
    return p


FORMATS: dict[str, Callable[[Path, object], Path]] = {
    "vistracker-joblib": _vistracker_joblib, "vistracker-pickle": _vistracker_pickle,
    "vistracker-frames": _vistracker_frames, "behave": _behave, "behave-30fps": _behave_npz,
    "intercap": _intercap, "intertrack": _intertrack, "interact-physhoi-pt": _motion_pt,
}
"""An input of every pickle-based format with the payload in the first file its loader reads."""


def _assert_refused(capsys, status: int, refused_file: Path, name: str, marker: Path) -> None:
    err = capsys.readouterr().err
    assert status == 2
    assert err.count("\n") == 1 and err.startswith("repho: error: "), err
    assert f"refused: it would import {name} (a file repho reads may hold data only)" in err, err
    assert str(refused_file) in err
    assert not marker.exists()


@pytest.mark.parametrize("payload", sorted(PAYLOADS))
@pytest.mark.parametrize("fmt", sorted(FORMATS))
def test_inspect_refuses_a_file_that_would_run_code(tmp_path, capsys, fmt, payload):
    cls, name = PAYLOADS[payload]
    marker = tmp_path / "ran.txt"
    write_box_mesh(tmp_path / "objects" / "boxtiny" / "boxtiny_f1000.ply")
    path = FORMATS[fmt](tmp_path, cls(marker))
    status = main(["inspect", str(path)])
    _assert_refused(capsys, status, path, name, marker)


def test_convert_writes_nothing_for_a_refused_file(tmp_path, capsys):
    marker, out = tmp_path / "ran.txt", tmp_path / "out.npz"
    write_box_mesh(tmp_path / "objects" / "boxtiny" / "boxtiny_f1000.ply")
    path = _vistracker_joblib(tmp_path, _Shell(marker))
    status = main(["convert", str(path), str(out)])
    _assert_refused(capsys, status, path, PAYLOADS["shell"][1], marker)
    assert not out.exists()


@pytest.mark.parametrize("suffix", ["pkl", "npz"])
def test_body_model_file_that_would_run_code_is_refused(tmp_path, capsys, suffix):
    marker = tmp_path / "ran.txt"
    models = tmp_path / "models"
    models.mkdir()
    d = fake_model_dict()
    if suffix == "pkl":
        d["J_regressor"] = _Shell(marker)
        write_pickle(models / "SMPLH_MALE.pkl", d)
    else:
        np.savez(models / "SMPLH_MALE.npz", **{**d, "J_regressor": np.array(_Shell(marker), dtype=object)})
    with pytest.raises(RefusedInput, match="refused: it would import"):
        bm.load_body_model("male", models)
    assert not marker.exists()
    write_box_mesh(tmp_path / "objects" / "boxtiny" / "boxtiny_f1000.ply")
    good = _vistracker_joblib(tmp_path, standing_params(T)[0])
    status = main(["inspect", str(good), "--body-models", str(models)])
    _assert_refused(capsys, status, models / f"SMPLH_MALE.{suffix}", PAYLOADS["shell"][1], marker)


def _evil_checkpoint(path: Path, marker: Path) -> Path:
    torch.save({"format": FORMAT, "agents": {"policy": {}}, "runners": {}, "rng": {}, "extra": {"x": _Shell(marker)}}, path)
    return path


def test_checkpoint_that_would_run_code_is_refused(tmp_path):
    marker = tmp_path / "ran.txt"
    path = _evil_checkpoint(tmp_path / "evil.pt", marker)
    with pytest.raises(RefusedInput, match=f"{path}: refused: it would import {PAYLOADS['shell'][1]}"):
        load_checkpoint(path, restore_rng=False)
    assert not marker.exists()


def test_train_init_refuses_a_checkpoint_that_would_run_code(tmp_path, capsys):
    seq = tmp_path / "example.npz"
    assert main(["example", "--out", str(seq)]) == 0
    capsys.readouterr()
    marker = tmp_path / "ran.txt"
    evil = _evil_checkpoint(tmp_path / "evil.pt", marker)
    status = main(["train", str(seq), "--out", str(tmp_path / "run"), "--epochs", "1", "--init", str(evil),
                   "--set", "rl.num_envs=2", "--set", "rl.horizon=4", "--set", "rl.minibatch_size=8",
                   "--set", "rl.actor_hidden=[32]", "--set", "rl.critic_hidden=[32]"])
    _assert_refused(capsys, status, evil, PAYLOADS["shell"][1], marker)
    assert not (tmp_path / "run").exists()  # refused before the run folder is created


def test_pickle_naming_a_global_by_a_python2_alias_is_refused_too(tmp_path):
    marker = tmp_path / "ran.txt"
    p = tmp_path / "Date03_Sub03_boxtiny_k1.pkl"
    p.write_bytes(b"c__builtin__\neval\n(V__import__('os').system('touch " + str(marker).encode() + b"')\ntR.")
    with pytest.raises(RefusedInput, match="it would import builtins.eval"):
        load_pickle(p)
    assert not marker.exists()
    assert pickle.loads(b"c__builtin__\nabs\n(I-3\ntR.") == 3  # the same opcodes run under plain pickle
