"""The allow-list of repho.utils.safe_pickle is not tighter than the files repho reads.

Files holding what real VisTracker / BEHAVE / InterCap / InterTrack / SMPL-H files hold (joblib
arrays of every kind, joblib compression, every pickle protocol, Python 2 era names, tensors inside
plain pickles, scipy sparse regressors, object members of ``.npz`` files, InterTrack's OmegaConf
config and train state) load with the same values a trusting ``pickle`` / ``joblib`` / ``torch``
load gives, and so does every ``.pt`` in ``../shared/data``.
"""

from __future__ import annotations

import dataclasses
import pickle
import sys
import types
import typing
from pathlib import Path

import joblib
import numpy as np
import pytest
import scipy.sparse
import torch
from _realworld_fakes import fake_model_dict, standing_params, write_box_mesh, write_fake_models, write_pickle

from repho.data import body_model as bm
from repho.data.default_skeleton import DEFAULT_SKELETON_OFFSETS
from repho.data.loaders.intertrack import read_checkpoint
from repho.data.loaders.pt_tensor import read_tensor
from repho.data.loaders.registry import LoadOptions, load_sequence
from repho.errors import RephoError
from repho.utils.inert import Inert, InertSparse, inert_class
from repho.utils.safe_pickle import load_npz, load_pickle

SHARED = Path(__file__).resolve().parents[2] / "shared" / "data"


def _contents() -> dict:
    """Values of the kinds packed results and fits hold."""
    return {
        "poses": np.random.default_rng(0).normal(size=(5, 156)), "f32_fortran": np.asfortranarray(np.ones((3, 4), np.float32)),
        "big_endian": np.arange(6, dtype=">i4").reshape(2, 3), "recon_exist": np.array([True, False]),
        "names": np.array(["t0001.000", "t0002.000"]), "objects": np.array([{"a": 1}, None], dtype=object),
        "scalar": np.float64(2.5), "frames": ["t0001.000"], "gender": "male", "ids": {1, 2}, "raw": b"\x00\xff",
        "empty": np.zeros((0, 3)),
    }


def _equal(a, b) -> bool:
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(_equal(a[k], b[k]) for k in a)
    if isinstance(a, np.ndarray):
        return (isinstance(b, np.ndarray) and a.shape == b.shape and a.dtype.kind == b.dtype.kind
                and (list(a) == list(b) if a.dtype.hasobject else bool(np.array_equal(a, b))))
    return type(a) is type(b) and a == b


@pytest.mark.parametrize("compress", [0, 3, "gzip", "bz2", "xz", "lzma"])
@pytest.mark.parametrize("protocol", [2, 4, 5])
def test_joblib_files_load_as_joblib_loads_them(tmp_path, compress, protocol):
    p = tmp_path / "Date03_Sub03_boxtiny_k1.pkl"
    joblib.dump(_contents(), p, compress=compress, protocol=protocol)
    assert _equal(joblib.load(p), load_pickle(p))


@pytest.mark.parametrize("protocol", [0, 1, 2, 3, 4, 5])
def test_plain_pickles_of_every_protocol_load(tmp_path, protocol):
    p = tmp_path / "k1.smpl.pkl"
    p.write_bytes(pickle.dumps(_contents(), protocol=protocol))
    loaded = load_pickle(p)
    assert _equal(_contents(), loaded)
    assert loaded["poses"].flags.writeable


def test_intercap_frames_holding_torch_tensors_load(tmp_path):
    """Tensors in a plain pickle store their storage as torch.save bytes (read back through the same
    restricted unpickler)."""
    frames = [{"global_orient": torch.zeros(1, 3), "body_pose": torch.zeros(1, 63), "betas": torch.zeros(1, 10),
               "transl": torch.tensor([[0.0, 0.3, 3.0]]), "ob_pose": torch.zeros(1, 3), "ob_trans": torch.tensor([[0.5, 0.8, 3.0]])}
              for _ in range(3)]
    p = write_pickle(tmp_path / "Res" / "03" / "01" / "Seg_0" / "res.pkl", frames)
    assert torch.equal(load_pickle(p)[2]["ob_trans"], frames[2]["ob_trans"])
    write_box_mesh(tmp_path / "objs" / "01.ply")
    assert load_sequence(p).sequence.num_frames == 3


def _fake_module(monkeypatch, name: str, **members) -> None:
    parent = name.rpartition(".")[0]
    if parent and parent not in sys.modules:
        monkeypatch.setitem(sys.modules, parent, types.ModuleType(parent))
    module = types.ModuleType(name)
    for key, value in members.items():
        value.__module__, value.__qualname__ = name, key
        setattr(module, key, value)
    monkeypatch.setitem(sys.modules, name, module)


def _intertrack_extras(monkeypatch) -> dict:
    """A checkpoint's foreign entries as InterTrack writes them: an OmegaConf ``cfg`` over a
    structured dataclass, the ``train_state`` dataclass, optimiser and scheduler state dicts."""

    @dataclasses.dataclass
    class RunConfig:
        name: str = "debug"
        max_steps: int = 100

    @dataclasses.dataclass
    class TrainState:
        epoch: int = 0
        step: int = 0
        best_val: float | None = None

    @dataclasses.dataclass
    class ContainerMetadata:
        ref_type: object = typing.Any
        object_type: object = None
        key_type: object = typing.Any
        element_type: object = typing.Any

    class AnyNode:
        def __init__(self, value) -> None:
            self._val, self._metadata = value, ContainerMetadata(ref_type=float)

    class DictConfig:
        def __init__(self, content: dict) -> None:
            self._content, self._parent = content, None
            self._metadata = ContainerMetadata(object_type=RunConfig, key_type=str)

        def __getstate__(self):
            return dict(self.__dict__)

    _fake_module(monkeypatch, "configs.structured", RunConfig=RunConfig)
    _fake_module(monkeypatch, "training_utils", TrainState=TrainState)
    _fake_module(monkeypatch, "omegaconf.base", ContainerMetadata=ContainerMetadata)
    _fake_module(monkeypatch, "omegaconf.nodes", AnyNode=AnyNode)
    _fake_module(monkeypatch, "omegaconf.dictconfig", DictConfig=DictConfig)
    param = torch.nn.Parameter(torch.zeros(2, 3))
    opt = torch.optim.Adam([param], lr=1e-3)
    param.sum().backward()
    opt.step()
    sched = torch.optim.lr_scheduler.LambdaLR(opt, lambda step: 1.0)
    return {"cfg": DictConfig({"name": AnyNode("x"), "max_steps": AnyNode(5)}), "train_state": TrainState(3, 250),
            "optimizer": opt.state_dict(), "scheduler": sched.state_dict(), "latents": param,
            "image_path": ["a.jpg", "b.jpg"], "init_frame_index": 0}


def test_intertrack_checkpoint_with_config_and_train_state_loads(tmp_path, monkeypatch):
    poses, betas, trans, _ = standing_params(4)
    ck = {"obj_pts_canonical": torch.rand(1, 50, 3), "obj_rot_axis": torch.zeros(2500, 3),
          "obj_trans": torch.nn.Parameter(torch.tensor([[0.5, 0.8, 3.0]] * 2500)), "obj_scale": torch.ones(1),
          "poses_hum": torch.tensor(poses), "betas_hum": torch.tensor(betas[:1]), "transl_smpl": torch.tensor(trans)}
    p = tmp_path / "checkpoint-Date03_Sub03_boxtiny_k1.pth"
    with monkeypatch.context() as m:
        torch.save({**ck, **_intertrack_extras(m)}, p)
    assert "training_utils" not in sys.modules  # the classes cannot be imported when it is read
    loaded = read_checkpoint(p)
    assert isinstance(loaded["train_state"], Inert) and loaded["train_state"].state == {"epoch": 3, "step": 250, "best_val": None}
    assert loaded["cfg"].name == "omegaconf.dictconfig.DictConfig" and loaded["cfg"].state["_content"]["name"].name == "omegaconf.nodes.AnyNode"
    assert isinstance(loaded["latents"], torch.nn.Parameter) and loaded["latents"].shape == (2, 3)
    assert loaded["optimizer"]["param_groups"][0]["lr"] == 1e-3
    assert load_sequence(p).sequence.num_frames == 4


def test_pickled_smplh_model_with_sparse_regressor_protocol_0(tmp_path):
    d = fake_model_dict()
    d["J_regressor"] = scipy.sparse.csc_matrix(d["J_regressor"])
    d["J_regressor_prior"] = scipy.sparse.csr_matrix(d["J_regressor"][:24])
    (tmp_path / "SMPLH_MALE.pkl").write_bytes(pickle.dumps(d, protocol=0))
    model = bm.load_body_model("male", tmp_path)
    assert np.allclose(model.skeleton_offsets(np.zeros(10)), DEFAULT_SKELETON_OFFSETS, atol=1e-9)


def test_sparse_matrix_arrays_are_checked_before_they_become_dense():
    m = scipy.sparse.csc_matrix(np.array([[0.0, 2.0], [3.0, 0.0], [0.0, 4.0]]))
    sparse = inert_class("scipy.sparse._csc.csc_matrix", InertSparse)()
    sparse.__setstate__({"_shape": m.shape, "data": m.data, "indices": m.indices, "indptr": m.indptr})
    assert np.array_equal(sparse.toarray(), m.toarray())
    sparse.__setstate__({"_shape": m.shape, "data": m.data, "indices": m.indices + 5, "indptr": m.indptr})
    with pytest.raises(ValueError, match="inconsistent"):
        sparse.toarray()


def test_npz_object_members_load_and_broken_ones_are_one_line_errors(tmp_path):
    models = write_fake_models(tmp_path / "models")
    d = dict(np.load(models / "SMPLH_MALE.npz"))
    d["bs_style"] = np.array("lbs", dtype=object)
    d["J_regressor"] = np.array(scipy.sparse.csc_matrix(d["J_regressor"]), dtype=object)
    np.savez(models / "SMPLH_MALE.npz", **d)
    assert bm.load_body_model("male", models) is not None
    assert load_npz(models / "SMPLH_MALE.npz")["bs_style"].item() == "lbs"
    (models / "SMPLH_FEMALE.npz").write_bytes(b"PK\x03\x04 truncated")
    with pytest.raises(RephoError, match="SMPLH_FEMALE.npz: not a readable SMPL-H model file"):
        bm.load_body_model("female", models)


@pytest.mark.shared_data
@pytest.mark.skipif(not SHARED.exists(), reason="../shared/data (reference clips) not present")
def test_every_shared_motion_file_loads_as_torch_loads_it():
    files = sorted(SHARED.rglob("*.pt"))
    assert files
    for path in files:
        expected = torch.load(path, map_location="cpu", weights_only=True).detach().to(torch.float64).numpy()
        assert np.array_equal(read_tensor(path), expected), path


def test_load_options_body_models_from_a_pickled_model(tmp_path):
    """The VisTracker pack and the SMPL-H ``.pkl`` it is read with both go through the safe path."""
    models = tmp_path / "models"
    write_pickle(models / "SMPLH_MALE.pkl", fake_model_dict())
    write_box_mesh(tmp_path / "objects" / "boxtiny" / "boxtiny_f1000.ply")
    poses, betas, trans, cam = standing_params(4)
    p = tmp_path / "Date03_Sub03_boxtiny_k1.pkl"
    joblib.dump({"poses": poses, "betas": betas, "trans": trans, "obj_angles": np.zeros((4, 3)), "obj_trans": trans,
                 "gender": "male"}, p, compress=3)
    loaded = load_sequence(p, options=LoadOptions(body_models=models))
    assert not any("default skeleton" in w for w in loaded.warnings)
