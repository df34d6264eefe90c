"""The ground fit on real human-object motion: OMOMO clips (z-up, floor known) seen from a pitched
camera (y down) must come back upright. Skipped without ../shared/data."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from repho.data.config import GroundConfig
from repho.data.ground import estimate_ground
from repho.data.loaders.registry import load_sequence

SHARED = Path(__file__).resolve().parents[2] / "shared" / "data"
CLIPS = SHARED / "interact" / "OMOMO"

pytestmark = pytest.mark.shared_data


@pytest.mark.skipif(not CLIPS.exists(), reason="../shared/data/interact/OMOMO is absent")
def test_ground_tilt_on_omomo_clips_in_a_pitched_camera():
    cam = Rotation.from_euler("x", 115.0, degrees=True)  # world z-up -> camera y-down, pitched 25 deg
    up = cam.apply([0.0, 0.0, 1.0])
    errors = []
    for clip in sorted(CLIPS.glob("*.pt"))[::2]:  # every other clip keeps the test ~10 s
        seq = load_sequence(clip).sequence
        j, ov = seq.joint_positions(), seq.object_vertices_world()
        jc = cam.apply(j.reshape(-1, 3)).reshape(j.shape) + [0.2, 1.0, 3.0]
        oc = cam.apply(ov.reshape(-1, 3)).reshape(ov.shape) + [0.2, 1.0, 3.0]
        fit = estimate_ground(jc, oc, GroundConfig())
        errors.append(np.degrees(np.arccos(np.clip(fit.normal @ up, -1.0, 1.0))))
    assert len(errors) >= 5
    # measured at commit time over all 18 clips: median 0.6 deg, max 4.4 deg
    assert np.median(errors) < 2.0 and np.max(errors) < 8.0, errors
