"""Offscreen rendering: labels, side-by-side panels, PNG/MP4 writing (GL in a subprocess)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from repho.sim.render import label_image

SRC = Path(__file__).resolve().parents[1] / "src"

SCRIPT = r"""
import json, sys
import numpy as np
from repho.assets.config import SceneConfig
from repho.assets.scene import build_scene
from repho.data.example import generate_example
from repho.errors import RephoError
from repho.sim.config import RenderConfig
from repho.sim.render import render_side_by_side, write_png, write_video
from repho.sim.state import StateLayout, reference_states

seq = generate_example().slice(0, 3)
scene = build_scene(seq, SceneConfig())
ref = reference_states(seq, StateLayout.from_scene(scene))
cfg = RenderConfig(width=96, height=80)
try:
    frames = list(render_side_by_side(scene.model, [ref.qpos, ref.qpos], ["same", "same"], seq.root_pos, cfg))
except RephoError as exc:
    print(json.dumps({"skip": str(exc)}))
    sys.exit(0)
out = sys.argv[1]
write_png(frames[0], out + "/f.png")
write_video(frames, out + "/v.mp4", 30)
left, right = frames[0][:, :96], frames[0][:, 96:]
print(json.dumps({"shape": list(frames[0].shape), "n": len(frames), "same": bool((left == right).all()),
                  "std": float(frames[0].std())}))
"""


def test_label_image_draws_and_keeps_shape():
    image = np.full((40, 60, 3), 128, dtype=np.uint8)
    out = label_image(image, "ref")
    assert out.shape == image.shape and out.dtype == np.uint8
    assert (out != image).any() and (image == 128).all()


def test_side_by_side_png_and_mp4(tmp_path):
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"), PYTHONPATH=str(SRC))
    proc = subprocess.run([sys.executable, "-c", SCRIPT, str(tmp_path)], env=env, capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    if "skip" in result:
        pytest.skip(f"no OpenGL for offscreen rendering: {result['skip']}")
    assert result["shape"] == [80, 192, 3] and result["n"] == 3
    assert result["same"]  # both panels show the same state from the same camera
    assert result["std"] > 5  # not a blank image
    assert (tmp_path / "f.png").stat().st_size > 0 and (tmp_path / "v.mp4").stat().st_size > 0
