"""The shared PhysHOI BallPlay clips in the simulator: scene, start state of the ball, PD replay (issue #18)."""

from __future__ import annotations

import json
from pathlib import Path

import mujoco
import numpy as np
import pytest

from repho.assets.config import SceneConfig
from repho.assets.scene import GROUND_GEOM, build_scene
from repho.cli.main import main
from repho.data.loaders.physhoi import SIDE_DISTANCE
from repho.data.loaders.registry import load_sequence
from repho.data.skeleton import LEFT_HAND, RIGHT_HAND
from repho.sim.state import StateLayout, reference_states

CLIPS = Path(__file__).resolve().parents[2] / "shared" / "data" / "physhoi_ballplay"
pytestmark = pytest.mark.skipif(not CLIPS.exists(), reason="../shared/data/physhoi_ballplay (reference clips) not present")

BALL_RADIUS = 0.12
"""``ball.urdf`` beside the clips."""
START = {
    "backdribble": "flying", "backspin": "left", "changeleg": "right", "fingerspin": "both",
    "pass": "both", "rebound": "flying", "toss": "right", "walkpick": "ground",
}
"""Where each reference has the ball at frame 0 (left / right / both hands, on the ground, in flight)."""
ON_GROUND = 0.05
"""Metres: a ball this close above the ground rests on it (walkpick's reference holds it 4.4 cm up)."""
FLYING_SPEED = 0.5
"""m/s: a ball in flight at frame 0 moves at least this fast (backdribble 2.1, rebound 2.0)."""
RESTING_SPEED = 0.1
"""m/s: a ball resting on the ground moves slower than this (walkpick 0.03)."""


def _gap(model: mujoco.MjModel, data: mujoco.MjData, geom: int, others: list[int]) -> float:
    """Smallest signed distance (m, capped at 1) from ``geom`` to any of ``others``."""
    fromto = np.zeros(6)
    return min(mujoco.mj_geomDistance(model, data, geom, g, 1.0, fromto) for g in others)


@pytest.mark.parametrize("clip", sorted(START))
def test_ball_starts_where_the_reference_has_it(clip):
    seq = load_sequence(CLIPS / f"{clip}.pt").sequence
    scene = build_scene(seq, SceneConfig())
    assert scene.object_geometry.kind == "sphere" and scene.object_geometry.size[0] == pytest.approx(BALL_RADIUS)
    ref = reference_states(seq.slice(0, 3), StateLayout.from_scene(scene))
    model, data = scene.model, mujoco.MjData(scene.model)
    data.qpos[:] = ref.qpos[0]
    mujoco.mj_forward(model, data)
    np.testing.assert_allclose(data.xpos[scene.object_body], seq.object_pos[0], atol=1e-9)
    (ball,) = np.flatnonzero(model.geom_bodyid == scene.object_body)
    hands = [_gap(model, data, ball, list(np.flatnonzero(np.isin(model.geom_bodyid, scene.joint_body[list(h)]))))
             for h in (LEFT_HAND, RIGHT_HAND)]
    ground = _gap(model, data, ball, [model.geom(GROUND_GEOM).id])
    held = [h < SIDE_DISTANCE for h in hands]
    want = START[clip]
    assert held == [want in ("left", "both"), want in ("right", "both")] == list(seq.contact[0])
    assert ground > -1e-3 and (ground < ON_GROUND) == (want == "ground")
    speed = np.linalg.norm(ref.qvel[0, scene.object_dof:scene.object_dof + 3])
    if want == "flying":
        assert speed > FLYING_SPEED
    if want == "ground":
        assert speed < RESTING_SPEED


@pytest.mark.parametrize("clip", sorted(START))
def test_pd_replay_runs_to_a_failure_or_the_end(clip, tmp_path, capsys):
    out = tmp_path / "replay"
    assert main(["replay", str(CLIPS / f"{clip}.pt"), "--out", str(out), "--no-video", "--json"]) == 0
    capsys.readouterr()
    report = json.loads((out / "replay.json").read_text())
    assert report["format"] == "physhoi" and report["first_nonfinite_frame"] is None
    # every clip gets past its first frames (9 to 34 of them, docs/inputs.md) before an S.6 rule fires
    assert 5 <= report["frames_until_failure"] <= report["frames"]
