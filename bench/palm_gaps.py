"""How far the reference's holding palms are from the object, before and after the reach feed-forward.

For each clip (clean, or its noisy versions): on every frame where the reference has a hand in
contact, the signed distance of that palm (the wrist body's geoms) to the nearest object geom
(``repho.control.reach.palm_gap``; negative: inside), and the same distance at the reference pose
with the reach offsets of ``repho.control.reach.reach_offsets`` added to the arm hinges
(kinematically, no physics: what the feed-forward asks the PD loop for). Prints a markdown table
(docs/tracking.md, "Reaching the object's surface").

    python bench/palm_gaps.py --clips sub8_largebox_000,sub2_largetable_000 --noise-seeds none,0

Clip names are the built-in ``example`` or OMOMO_retarget clips from ../shared/data/interact.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import mujoco
import numpy as np

SHARED = Path(__file__).resolve().parents[2] / "shared" / "data" / "interact" / "OMOMO_retarget"


def _sequence(clip: str, noise_seed: str):
    from repho.data.example import generate_example
    from repho.data.loaders.registry import LoadOptions, load_sequence
    from repho.eval.noise import add_noise

    seq = generate_example() if clip == "example" else load_sequence(SHARED / f"{clip}.pt", None,
                                                                     LoadOptions()).sequence
    return seq if noise_seed == "none" else add_noise(seq, "medium", int(noise_seed))


def _gaps(model, states: np.ndarray, contact: np.ndarray) -> list[np.ndarray]:
    """Per hand, the signed palm-object distances (m) on the frames that hand holds."""
    from repho.control.reach import palm_gap, reach_geoms
    from repho.sim.state import STATE_SPEC

    data = mujoco.MjData(model)
    _, palms, objects = reach_geoms(model)
    out = []
    for h in (0, 1):
        gaps = []
        for t in np.flatnonzero(contact[:, h]):
            mujoco.mj_setState(model, data, states[t], STATE_SPEC)
            mujoco.mj_kinematics(model, data)
            gaps.append(palm_gap(model, data, palms[h], objects)[0])
        out.append(np.asarray(gaps))
    return out


def _with_offsets(model, layout, states: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    from repho.sim.state import STATE_SPEC

    data = mujoco.MjData(model)
    out = states.copy()
    qpos = np.asarray(layout.hinge_qpos).reshape(-1)
    for t in range(states.shape[0]):
        mujoco.mj_setState(model, data, states[t], STATE_SPEC)
        data.qpos[qpos] += offsets[t]
        mujoco.mj_getState(model, data, out[t], STATE_SPEC)
    return out


def _fmt(gaps: np.ndarray) -> str:
    if gaps.size == 0:
        return "-"
    p10, p50, p90 = np.percentile(gaps, [10, 50, 90]) * 100
    return f"{p50:+.1f} ({p10:+.1f} .. {p90:+.1f})"


def main() -> None:
    from repho.assets.scene import build_scene
    from repho.control.config import TrackerConfig
    from repho.control.reach import reach_offsets
    from repho.presets import resolve
    from repho.sim.state import StateLayout, reference_states

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--clips", default="sub8_largebox_000,sub2_largetable_000,sub8_plasticbox_001,example")
    ap.add_argument("--noise-seeds", default="none,0", help="'none' (the clean clip) and medium noise seeds")
    args = ap.parse_args()
    cfg = resolve("cpu")
    tc = TrackerConfig()
    print(f"palm signed distance to the object on the reference's contact frames, cm: median (p10 .. p90); "
          f"reach gap {tc.reach_gap * 100:+.1f} cm, max shift {tc.reach_max_shift * 100:.0f} cm, "
          f"smoothing {tc.reach_smoothing_frames} frames\n")
    print("| clip | noise seed | frames L / R | left as given | left with reach | right as given | right with reach |")
    print("|---|---|---:|---|---|---|---|")
    for clip in args.clips.split(","):
        for ns in args.noise_seeds.split(","):
            seq = _sequence(clip, ns)
            scene = build_scene(seq, cfg.scene)
            layout = StateLayout.from_scene(scene)
            states = reference_states(seq, layout).states
            contact = np.asarray(seq.contact, dtype=bool)
            before = _gaps(scene.model, states, contact)
            offsets = reach_offsets(scene.model, layout, states, contact, tc.reach_gap, tc.reach_max_shift,
                                    tc.reach_smoothing_frames)
            after = _gaps(scene.model, _with_offsets(scene.model, layout, states, offsets), contact)
            print(f"| {clip} | {ns} | {before[0].size} / {before[1].size} | {_fmt(before[0])} | {_fmt(after[0])} | "
                  f"{_fmt(before[1])} | {_fmt(after[1])} |", flush=True)


if __name__ == "__main__":
    main()
