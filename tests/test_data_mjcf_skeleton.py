"""Humanoid MJCF -> SMPL-H skeleton offsets by body name."""

from pathlib import Path

import numpy as np
import pytest

from _data_fakes import MJCF_ORDER, write_mjcf
from repho.data.default_skeleton import DEFAULT_SKELETON_OFFSETS
from repho.data.mjcf_skeleton import load_mjcf_skeleton
from repho.data.skeleton import JOINT_NAMES
from repho.errors import RephoError

SHARED = Path(__file__).resolve().parents[2] / "shared" / "data"


def test_offsets_in_smplh_order(tmp_path):
    skel = load_mjcf_skeleton(write_mjcf(tmp_path / "h.xml"))
    np.testing.assert_allclose(skel.offsets[1:], DEFAULT_SKELETON_OFFSETS[1:])
    assert skel.offsets[0].tolist() == [0, 0, 0] and skel.root_pos.tolist() == [0, 0, 1]
    assert skel.body_names == tuple(JOINT_NAMES[j] for j in MJCF_ORDER)
    per_body = np.arange(52)[:, None].astype(float)
    assert skel.to_smplh(per_body)[:, 0].tolist() == [MJCF_ORDER.index(j) for j in range(52)]


def test_rejects_rotated_bodies_and_bad_files(tmp_path):
    with pytest.raises(RephoError, match="rotated body frames"):
        load_mjcf_skeleton(write_mjcf(tmp_path / "r.xml", rotate_body="L_Knee"))
    with pytest.raises(RephoError, match="humanoid MJCF not found"):
        load_mjcf_skeleton(tmp_path / "none.xml")
    bad = tmp_path / "bad.xml"
    bad.write_text("<mujoco><worldbody><body name='Pelvis'/></worldbody></mujoco>")
    with pytest.raises(RephoError, match="1 bodies"):
        load_mjcf_skeleton(bad)
    broken = tmp_path / "broken.xml"
    broken.write_text("<mujoco><worldbody>")
    with pytest.raises(RephoError, match="not a readable"):
        load_mjcf_skeleton(broken)


@pytest.mark.skipif(not SHARED.exists(), reason="../shared/data (reference humanoids) not present")
def test_reference_humanoids():
    omomo = load_mjcf_skeleton(SHARED / "interact" / "omomo.xml")
    np.testing.assert_allclose(omomo.offsets[1], [-0.0111, 0.0758, -0.0952])
    capsule = load_mjcf_skeleton(SHARED / "physhoi_ballplay" / "smplx_capsule.xml")
    np.testing.assert_allclose(capsule.offsets[1], [0.0582, -0.0928, -0.026])
