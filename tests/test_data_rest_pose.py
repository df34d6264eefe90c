"""Rest frame change and the upright rest-pose check (schema repho.hoi/1), up to the CLI's one-line error."""

from pathlib import Path

import numpy as np
import pytest

from repho.cli.main import main
from repho.data.body_model import SMPL_TO_REPHO
from repho.data.default_skeleton import DEFAULT_SKELETON_OFFSETS
from repho.data.kinematics import forward_kinematics
from repho.data.rest_pose import rotate_rest_frame, upright_problem
from repho.data.sequence import HOISequence, save
from repho.data.skeleton import JOINT_NAMES
from repho.errors import RephoError
from sim_fixtures import example_sequence

Y_UP = rotate_rest_frame(DEFAULT_SKELETON_OFFSETS, np.zeros((1, 52, 3)), SMPL_TO_REPHO.T)[0]
"""The default skeleton written in SMPL's y-up body frame (as PhysHOI's humanoid is)."""


def test_rotate_rest_frame_keeps_every_world_joint():
    rng = np.random.default_rng(3)
    root = rng.normal(0, 1, (20, 3))
    rot = rng.normal(0, 0.8, (20, 52, 3))
    old_pos, old_rot = forward_kinematics(root, rot, Y_UP)
    offsets, new = rotate_rest_frame(Y_UP, rot, SMPL_TO_REPHO)
    new_pos, new_rot = forward_kinematics(root, new, offsets)
    np.testing.assert_allclose(offsets, DEFAULT_SKELETON_OFFSETS, atol=1e-12)
    np.testing.assert_allclose(new_pos, old_pos, atol=1e-12)
    np.testing.assert_allclose(new_rot, old_rot @ SMPL_TO_REPHO.T, atol=1e-12)  # bodies keep their world orientation
    back_offsets, back = rotate_rest_frame(offsets, new, SMPL_TO_REPHO.T)
    np.testing.assert_allclose(back_offsets, Y_UP, atol=1e-12)
    np.testing.assert_allclose(forward_kinematics(root, back, back_offsets)[0], old_pos, atol=1e-12)


def _lowered_head() -> np.ndarray:
    offsets = DEFAULT_SKELETON_OFFSETS.copy()
    for name in ("Torso", "Spine", "Chest", "Neck", "Head"):
        offsets[JOINT_NAMES.index(name), 2] *= -1.0
    return offsets


def _sideways_leg() -> np.ndarray:
    offsets = DEFAULT_SKELETON_OFFSETS.copy()
    for name in ("R_Knee", "R_Ankle"):
        j = JOINT_NAMES.index(name)
        offsets[j] = [0.0, -abs(offsets[j, 2]), 0.0]
    return offsets


def test_upright_check():
    assert upright_problem(DEFAULT_SKELETON_OFFSETS) is None
    assert upright_problem(0.8 * DEFAULT_SKELETON_OFFSETS) is None
    assert "Head is 9" in upright_problem(Y_UP) and "above Pelvis" in upright_problem(Y_UP)
    assert "Head is 1" in upright_problem(_lowered_head())
    assert "R_Ankle is 9" in upright_problem(_sideways_leg()) and "below R_Hip" in upright_problem(_sideways_leg())
    assert "zero-length" in upright_problem(np.zeros((52, 3)))


def test_sequence_refuses_a_lying_skeleton():
    seq = example_sequence().slice(0, 3)
    with pytest.raises(RephoError, match=r"^clip\.pt: skeleton_offsets: rest pose is not upright: Head"):
        seq.replace(skeleton_offsets=Y_UP, source="clip.pt")
    with pytest.raises(RephoError, match=r"^clip\.pt: skeleton_offsets: rest pose is not upright: R_Ankle"):
        seq.replace(skeleton_offsets=_sideways_leg(), source="clip.pt")
    assert isinstance(seq.replace(skeleton_offsets=0.9 * DEFAULT_SKELETON_OFFSETS), HOISequence)


def test_cli_refuses_an_old_lying_native_file(tmp_path: Path, capsys):
    path = save(example_sequence().slice(0, 4), tmp_path / "old.npz")
    with np.load(path) as npz:
        data = dict(npz)
    data["skeleton_offsets"] = Y_UP  # what the PhysHOI loader wrote before it turned the skeleton z-up
    np.savez(path, **data)
    out = tmp_path / "out"
    assert main(["replay", str(path), "--out", str(out), "--no-video"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"repho: error: {path}: skeleton_offsets: rest pose is not upright: Head")
    assert "\n" not in err and not out.exists()
