"""PhysHOI [T, 331] loader: generated files, and the shared BallPlay clips when present."""

from pathlib import Path

import numpy as np
import pytest

from _data_fakes import physhoi_root, physhoi_tensor, save_tensor, y_up_motion
from repho.data.kinematics import forward_kinematics
from repho.data.loaders.physhoi import ball_radius
from repho.data.loaders.registry import load_sequence
from repho.errors import RephoError

SHARED = Path(__file__).resolve().parents[2] / "shared" / "data"
needs_shared = pytest.mark.skipif(not SHARED.exists(), reason="../shared/data (reference clips) not present")


def test_generated_clip(tmp_path):
    path, m = physhoi_root(tmp_path)
    loaded = load_sequence(path)
    seq = loaded.sequence
    assert loaded.format == "physhoi" and seq.fps == 25.0 and seq.object_name == "ball"
    np.testing.assert_allclose(np.linalg.norm(seq.object_vertices, axis=1), 0.12, rtol=1e-9)
    np.testing.assert_allclose(forward_kinematics(seq.root_pos, seq.joint_rot, seq.skeleton_offsets)[0], m["body_pos"], atol=1e-5)
    want = np.zeros((12, 2), bool)
    want[3:7, 1] = True  # column 330 frames; the ball is beside the right hand only
    np.testing.assert_array_equal(seq.contact, want)
    np.testing.assert_allclose(seq.object_rot, np.broadcast_to(np.eye(3), (12, 3, 3)))


def test_rotations_corrected_to_positions(tmp_path):
    path, m = physhoi_root(tmp_path)
    x = physhoi_tensor(y_up_motion(m))
    x[:, 9:162] += 0.05  # stored rotations that miss the stored positions
    save_tensor(path, x)
    loaded = load_sequence(path)
    np.testing.assert_allclose(
        forward_kinematics(loaded.sequence.root_pos, loaded.sequence.joint_rot, loaded.sequence.skeleton_offsets)[0],
        m["body_pos"], atol=1e-5)
    assert any("corrected to the positions" in w for w in loaded.warnings)


def test_ball_urdf_and_missing_files(tmp_path):
    path, _ = physhoi_root(tmp_path)
    assert ball_radius(tmp_path / "ball.urdf") == 0.12
    (tmp_path / "ball.urdf").write_text("<robot><link><collision><geometry><sphere radius='-1'/></geometry></collision></link></robot>")
    with pytest.raises(RephoError, match="radius: must be a positive number"):
        load_sequence(path)
    (tmp_path / "ball.urdf").unlink()
    with pytest.raises(RephoError, match="ball.urdf not found"):
        load_sequence(path)
    (tmp_path / "smplx_capsule.xml").unlink()
    with pytest.raises(RephoError, match="smplx_capsule.xml not found"):
        load_sequence(path)


@needs_shared
@pytest.mark.parametrize("clip", ["toss", "backdribble"])
def test_shared_clips(clip):
    import torch

    from repho.data.mjcf_skeleton import load_mjcf_skeleton

    path = SHARED / "physhoi_ballplay" / f"{clip}.pt"
    seq = load_sequence(path).sequence
    raw = torch.load(path, map_location="cpu", weights_only=True).numpy().astype(np.float64)
    assert seq.num_frames == raw.shape[0] and seq.contact.shape == (raw.shape[0], 2)
    skel = load_mjcf_skeleton(SHARED / "physhoi_ballplay" / "smplx_capsule.xml")
    stored = skel.to_smplh(raw[:, 162:318].reshape(-1, 52, 3))
    gap = np.linalg.norm(forward_kinematics(seq.root_pos, seq.joint_rot, seq.skeleton_offsets)[0] - stored, axis=-1)
    # toss: every bone matches the humanoid; backdribble: its pelvis is refitted, one ankle bone is 1 cm off
    assert gap[:, 1:].max() < (1e-5 if clip == "toss" else 0.03)
    assert not seq.contact[raw[:, 330] < 0.5].any()


CLIPS = ("backdribble", "backspin", "changeleg", "fingerspin", "pass", "rebound", "toss", "walkpick")
"""The PhysHOI BallPlay clips of ../shared/data/physhoi_ballplay."""


@needs_shared
@pytest.mark.parametrize("clip", CLIPS)
def test_shared_clips_turned_z_up_keep_world_joints(clip):
    from repho.data.loaders.physhoi import pose_in_humanoid_frame
    from repho.data.loaders.pt_tensor import drop_zero_frames, read_tensor
    from repho.data.mjcf_skeleton import load_mjcf_skeleton
    from repho.data.rest_pose import upright_problem

    path = SHARED / "physhoi_ballplay" / f"{clip}.pt"
    seq = load_sequence(path).sequence
    skel = load_mjcf_skeleton(SHARED / "physhoi_ballplay" / "smplx_capsule.xml")
    assert upright_problem(skel.offsets) is not None  # the file is written y-up
    assert upright_problem(seq.skeleton_offsets) is None
    data = drop_zero_frames(read_tensor(path), slice(0, 330), [], path)
    root_pos, joint_rot, _ = pose_in_humanoid_frame(path, data, skel, [])
    before = forward_kinematics(root_pos, joint_rot, skel.offsets)[0]  # the y-up skeleton the loader used to keep
    np.testing.assert_allclose(seq.joint_positions(), before, atol=1e-6)
    np.testing.assert_allclose(np.linalg.norm(seq.skeleton_offsets, axis=1), np.linalg.norm(skel.offsets, axis=1), atol=1e-12)
