"""SMPL-H body model loading through smplx on a fake model file, and the SMPL -> repho axis convention."""

from __future__ import annotations

import pickle

import numpy as np
import pytest
import torch
from _realworld_fakes import fake_model_dict, write_fake_models

from repho.data import body_model as bm
from repho.data.default_skeleton import DEFAULT_SKELETON_OFFSETS
from repho.data.kinematics import forward_kinematics
from repho.data.rotations import matrix_to_axis_angle
from repho.errors import RephoError


@pytest.fixture(scope="module")
def models(tmp_path_factory):
    return write_fake_models(tmp_path_factory.mktemp("models"))


def test_axis_change_is_a_rotation_mapping_smpl_up_to_z():
    c = bm.SMPL_TO_REPHO
    assert np.allclose(c @ c.T, np.eye(3)) and np.isclose(np.linalg.det(c), 1.0)
    assert np.allclose(c @ [0, 1, 0], [0, 0, 1])  # SMPL up (y) -> repho up (z)
    assert np.allclose(c @ [0, 0, 1], [1, 0, 0])  # SMPL forward (z) -> repho forward (x)
    assert np.allclose(c @ [1, 0, 0], [0, 1, 0])  # SMPL body-left (x) -> repho left (y)


def test_offsets_from_beta_zero_reproduce_the_skeleton_the_fake_was_built_from(models):
    model = bm.load_body_model("male", models)
    off = model.skeleton_offsets(np.zeros(10))
    assert np.allclose(off, DEFAULT_SKELETON_OFFSETS, atol=1e-9)
    off_b = model.skeleton_offsets(np.full(10, 2.0))
    assert not np.allclose(off_b, off)  # betas change bone lengths


def test_repho_fk_of_converted_pose_equals_smplx_joints(models):
    """The whole convention: FK(repho offsets, C-conjugated locals, R0 C^T root) == smplx joints."""
    model = bm.load_body_model("female", models)
    rng = np.random.default_rng(1)
    t = 3
    poses = rng.normal(0, 0.4, (t, 156))
    trans = rng.normal(0, 1, (t, 3))
    betas = rng.normal(0, 1, 10)
    with torch.no_grad():
        out = model.layer(betas=torch.tensor(betas[None], dtype=torch.float32).expand(t, -1),
                          global_orient=torch.tensor(poses[:, :3], dtype=torch.float32),
                          body_pose=torch.tensor(poses[:, 3:66], dtype=torch.float32),
                          left_hand_pose=torch.tensor(poses[:, 66:111], dtype=torch.float32),
                          right_hand_pose=torch.tensor(poses[:, 111:], dtype=torch.float32),
                          transl=torch.tensor(trans, dtype=torch.float32))
    want = out.joints[:, :52].numpy()
    root, local = bm.smpl_pose_to_repho(poses)
    local[:, 0] = matrix_to_axis_angle(root)
    pelvis = model.rest_joints(betas)[0] + trans
    got, _ = forward_kinematics(pelvis, local, model.skeleton_offsets(betas))
    assert np.abs(got - want).max() < 1e-4


def test_vertex_subset_lbs_equals_smplx_vertices(models):
    model = bm.load_body_model("male", models)
    rng = np.random.default_rng(2)
    poses, trans, betas = rng.normal(0, 0.3, (4, 156)), rng.normal(0, 1, (4, 3)), rng.normal(0, 1, 10)
    ids = np.array([0, 17, 2500, 6889])
    full = model.vertices(poses, betas, trans)
    assert np.abs(model.vertices_subset(ids, poses, betas, trans) - full[:, ids]).max() < 1e-5


def test_hand_vertices_are_the_skinning_argmax_sets():
    w = np.zeros((5, 52))
    w[0, 20] = w[1, 30] = w[2, 21] = w[3, 51] = w[4, 3] = 1.0
    left, right = bm.hand_vertices_from_weights(w)
    assert left.tolist() == [0, 1] and right.tolist() == [2, 3]


def test_find_model_layouts_and_env_var(tmp_path, monkeypatch):
    (tmp_path / "smplh").mkdir()
    (tmp_path / "smplh" / "SMPLH_MALE.pkl").write_bytes(b"x")
    (tmp_path / "female").mkdir()
    (tmp_path / "female" / "model.npz").write_bytes(b"x")
    assert bm.find_model_file("male", tmp_path) == tmp_path / "smplh" / "SMPLH_MALE.pkl"
    assert bm.find_model_file("female", tmp_path) == tmp_path / "female" / "model.npz"
    monkeypatch.setenv(bm.ENV_VAR, str(tmp_path))
    assert bm.model_folder(None) == tmp_path
    monkeypatch.delenv(bm.ENV_VAR)
    assert bm.model_folder(None) is None and bm.load_body_model("male", None) is None


def test_missing_gender_file_is_a_clear_error(tmp_path):
    with pytest.raises(RephoError, match="no SMPL-H model for gender 'male'"):
        bm.load_body_model("male", tmp_path)


def test_mano_v12_file_without_hand_keys_says_how_to_fix(tmp_path):
    d = fake_model_dict()
    for k in ("hands_componentsl", "hands_componentsr", "hands_meanl", "hands_meanr"):
        del d[k]
    path = tmp_path / "SMPLH_MALE.npz"
    np.savez_compressed(path, **d)
    with pytest.raises(RephoError, match="merge_smplh_mano.py"):
        bm.load_body_model("male", tmp_path)


def test_chumpy_pickle_says_how_to_fix(tmp_path):
    # a pickle referencing chumpy, as the MANO v1.2 SMPL-H files do
    payload = b"\x80\x02cchumpy.ch\nCh\nq\x00)\x81q\x01."
    (tmp_path / "SMPLH_MALE.pkl").write_bytes(payload)
    with pytest.raises(RephoError, match="chumpy.*merge_smplh_mano.py"):
        bm.load_body_model("male", tmp_path)


def test_wrong_shapes_and_garbage_files(tmp_path):
    d = fake_model_dict()
    d["weights"] = d["weights"][:, :24]
    with open(tmp_path / "SMPLH_MALE.pkl", "wb") as fh:
        pickle.dump(d, fh)
    with pytest.raises(RephoError, match="weights: shape"):
        bm.load_body_model("male", tmp_path)
    (tmp_path / "SMPLH_FEMALE.pkl").write_bytes(b"\x80\x04garbage")
    with pytest.raises(RephoError, match="not a readable SMPL-H model file"):
        bm.load_body_model("female", tmp_path)


def test_pickle_model_with_sparse_regressor_as_distributed(tmp_path):
    """SMPL-H .pkl files store J_regressor as a scipy sparse matrix and are read with latin1."""
    import scipy.sparse

    d = fake_model_dict()
    d["J_regressor"] = scipy.sparse.csc_matrix(d["J_regressor"])
    d["posedirs"] = d["posedirs"].astype(np.float16)
    with open(tmp_path / "SMPLH_MALE.pkl", "wb") as fh:
        pickle.dump(d, fh, protocol=2)
    model = bm.load_body_model("male", tmp_path)
    assert np.allclose(model.skeleton_offsets(np.zeros(10)), DEFAULT_SKELETON_OFFSETS, atol=1e-9)
