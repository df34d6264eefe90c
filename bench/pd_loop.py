"""How far plain PD replay of a clean clip drifts, and whether gains, damping or armature change it.

The reference's own hinge angles are the PD targets (``repho replay``); for each variant of the
scene's PD loop it reports the frames until the first S.6 failure and, over the first 20 frames
(before any failure), the mean body MPJPE (22 joints), root position and root rotation error
against the reference. Variants scale every group's kp, kv (or both) and set the armature.

    python bench/pd_loop.py ../shared/data/interact/OMOMO_retarget/sub8_largebox_000.pt
"""

from __future__ import annotations

import argparse
import dataclasses
import json

import numpy as np

from repho.assets.config import JointGains, PDGains
from repho.assets.scene import build_scene
from repho.data.loaders.registry import LoadOptions, load_sequence
from repho.data.rotations import axis_angle_to_matrix, quat_to_matrix, rotation_angle_between
from repho.pipeline.inputs import for_simulation
from repho.pipeline.replay import failure_frames, pd_replay
from repho.presets import resolve
from repho.sim.factory import make_backend
from repho.sim.state import StateLayout
from repho.task.terminations import earliest_failure

HEAD = 20
"""Frames over which the drift is measured."""


def scaled(gains: JointGains, kp: float, kv: float) -> JointGains:
    return JointGains(**{f.name: PDGains(getattr(gains, f.name).kp * kp, getattr(gains, f.name).kv * kv)
                         for f in dataclasses.fields(gains)})


def run(seq, cfg, scene_cfg) -> dict:
    scene = build_scene(seq, scene_cfg)
    layout = StateLayout.from_scene(scene)
    backend = make_backend(scene, 1, cfg.sim)
    try:
        rollout, _ = pd_replay(seq, backend, layout)
    finally:
        backend.close()
    first, _ = failure_frames(seq, rollout, cfg.task)
    fail = earliest_failure(first)
    ref = seq.joint_positions()
    k = min(HEAD, seq.num_frames)
    r = layout.root_qpos
    root_rot = quat_to_matrix(rollout.qpos[:k, r + 3:r + 7] / np.linalg.norm(rollout.qpos[:k, r + 3:r + 7], axis=1, keepdims=True))
    ref_rot = axis_angle_to_matrix(seq.joint_rot[:k, 0])
    return {
        "frames_until_failure": seq.num_frames if fail is None else fail,
        "mpjpe_head_cm": round(100 * float(np.linalg.norm(rollout.joints[:k, :22] - ref[:k, :22], axis=-1).mean()), 2),
        "root_head_cm": round(100 * float(np.linalg.norm(rollout.joints[:k, 0] - ref[:k, 0], axis=-1).mean()), 2),
        "root_rot_head_deg": round(float(np.degrees(rotation_angle_between(root_rot, ref_rot)).mean()), 2),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("clip")
    args = ap.parse_args()
    cfg = resolve("cpu")
    seq, _ = for_simulation(load_sequence(args.clip, None, LoadOptions()).sequence, cfg.scene.timestep,
                            cfg.sim.substeps, cfg.input)
    base = cfg.scene
    variants = {
        "default (kp, kv of the source humanoids; armature 0.02)": base,
        "kp x2, kv x2": dataclasses.replace(base, gains=scaled(base.gains, 2, 2)),
        "kp x2, kv x1.41 (same damping ratio)": dataclasses.replace(base, gains=scaled(base.gains, 2, 2 ** 0.5)),
        "kv x2": dataclasses.replace(base, gains=scaled(base.gains, 1, 2)),
        "kp x0.5, kv x0.5": dataclasses.replace(base, gains=scaled(base.gains, 0.5, 0.5)),
        "armature 0.1": dataclasses.replace(base, armature=0.1),
        "armature 0.005": dataclasses.replace(base, armature=0.005),
    }
    out = {name: run(seq, cfg, sc) for name, sc in variants.items()}
    print(json.dumps({"clip": args.clip, "head_frames": HEAD, "variants": out}, indent=2))


if __name__ == "__main__":
    main()
