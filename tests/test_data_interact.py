"""InterAct / InterMimic [T, 591] loader: generated files, and the shared reference clips when present."""

from pathlib import Path

import numpy as np
import pytest

from _data_fakes import interact_root, interact_tensor, save_tensor
from repho.data.kinematics import forward_kinematics
from repho.data.loaders.interact import object_name_from_clip
from repho.data.loaders.registry import LoadOptions, load_sequence
from repho.data.skeleton import JOINT_NAMES
from repho.errors import RephoError

SHARED = Path(__file__).resolve().parents[2] / "shared" / "data"
needs_shared = pytest.mark.skipif(not SHARED.exists(), reason="../shared/data (reference clips) not present")


def test_object_name_from_clip():
    assert object_name_from_clip("sub8_largebox_000") == "largebox"
    assert object_name_from_clip("sub12_clothesstand_017") == "clothesstand"
    assert object_name_from_clip("mybox_3") == "mybox"


def test_generated_clip_round_trips_rotations_and_positions(tmp_path):
    path, m = interact_root(tmp_path)
    loaded = load_sequence(path)
    seq = loaded.sequence
    assert loaded.format == "interact" and seq.fps == 30.0 and seq.num_frames == 12
    assert seq.object_name == "smallbox" and seq.object_faces.shape == (12, 3)
    np.testing.assert_allclose(seq.joint_rot[:, 1:], m["joint_rot"][:, 1:], atol=1e-6)
    pos = forward_kinematics(seq.root_pos, seq.joint_rot, seq.skeleton_offsets)[0]
    np.testing.assert_allclose(pos, m["body_pos"], atol=1e-5)
    # quaternions are normalised: object rotations are orthonormal
    r = seq.object_rot
    np.testing.assert_allclose(np.swapaxes(r, 1, 2) @ r, np.broadcast_to(np.eye(3), r.shape), atol=1e-9)
    np.testing.assert_allclose(r, m["obj_rot"], atol=1e-6)
    # left hand: L_Index1 label frames 2..5; right: R_Wrist 4..8; the elbow label (0) is ignored
    want = np.zeros((12, 2), bool)
    want[2:6, 0] = True
    want[4:9, 1] = True
    np.testing.assert_array_equal(seq.contact, want)


def test_column_330_vetoes_hand_labels(tmp_path):
    path, m = interact_root(tmp_path)
    x = interact_tensor(m)
    x[3, 330] = 0
    save_tensor(path, x)
    loaded = load_sequence(path)
    assert not loaded.sequence.contact[3].any() and loaded.sequence.contact[2, 0]
    assert any("column 330" in w for w in loaded.warnings)


def test_leading_zero_state_frame_dropped(tmp_path):
    path, m = interact_root(tmp_path)
    x = interact_tensor(m)
    x[0, :330] = 0
    save_tensor(path, x)
    loaded = load_sequence(path)
    assert loaded.sequence.num_frames == 11
    assert any("dropped" in w for w in loaded.warnings)


def test_humanoid_and_mesh_options(tmp_path):
    path, _ = interact_root(tmp_path)
    (tmp_path / "omomo.xml").rename(tmp_path / "other.xml")
    with pytest.raises(RephoError, match="omomo.xml not found"):
        load_sequence(path)
    mesh = tmp_path / "objects" / "smallbox" / "smallbox.obj"
    moved = mesh.rename(tmp_path / "box.obj")
    opts = LoadOptions(humanoid_xml=tmp_path / "other.xml", object_mesh=moved)
    loaded = load_sequence(path, options=opts)
    assert loaded.object_mesh_source == moved and loaded.sequence.object_vertices.shape == (8, 3)
    with pytest.raises(RephoError, match="smallbox.obj not found"):
        load_sequence(path, options=LoadOptions(humanoid_xml=tmp_path / "other.xml"))


def test_bad_tensors(tmp_path):
    path, m = interact_root(tmp_path)
    x = interact_tensor(m)
    x[5, 20] = np.nan
    save_tensor(path, x)
    with pytest.raises(RephoError, match="joints: non-finite value at frame 5"):
        load_sequence(path)
    x = interact_tensor(m)
    x[4, 321:325] = 0
    save_tensor(path, x)
    with pytest.raises(RephoError, match="object_quat: frame 4"):
        load_sequence(path)
    save_tensor(path, interact_tensor(m)[:, :590])
    with pytest.raises(RephoError, match="expected an InterAct tensor"):
        load_sequence(path, fmt="interact")


@needs_shared
@pytest.mark.parametrize("folder", ["OMOMO", "OMOMO_retarget", "OMOMO_new"])
def test_shared_clip_shapes(folder):
    clip = "sub2_largetable_000" if folder == "OMOMO_new" else "sub8_largebox_000"
    loaded = load_sequence(SHARED / "interact" / folder / f"{clip}.pt")
    seq = loaded.sequence
    assert loaded.format == "interact"
    assert seq.joint_rot.shape == (seq.num_frames, 52, 3) and seq.contact.shape == (seq.num_frames, 2)
    assert seq.object_name == clip.split("_")[1]
    assert seq.contact.any(axis=0).all()


@needs_shared
def test_shared_retarget_fk_matches_stored_positions():
    import torch

    path = SHARED / "interact" / "OMOMO_retarget" / "sub8_largebox_000.pt"
    seq = load_sequence(path).sequence
    raw = torch.load(path, map_location="cpu", weights_only=True).detach().numpy().astype(np.float64)[1:]
    from repho.data.mjcf_skeleton import load_mjcf_skeleton

    skel = load_mjcf_skeleton(SHARED / "interact" / "omomo.xml")
    stored = skel.to_smplh(raw[:, 162:318].reshape(-1, 52, 3))
    pos = forward_kinematics(seq.root_pos, seq.joint_rot, seq.skeleton_offsets)[0]
    assert np.abs(pos - stored).max() < 3e-5
    assert skel.body_names[:2] == ("Pelvis", "L_Hip") and set(skel.body_names) == set(JOINT_NAMES)
