"""Start states made valid (``repho.control.start_state``) on real clips (docs/tracking.md).

For each clip and each noise seed (or the clean clip): every frame's kinematic state as a start
state (the forward start is frame 0, the backward start the last frame, the recovery starts
anywhere), through :func:`valid_start_state`, and through it without the separation step (the
ground steps alone: the function before the object was moved out of the body). Prints, as a
markdown table, the human-object penetration of the state as given, after the ground steps and
after separation (all geoms, and the body's without the hands), the object's translation, the
separation steps and the time per call.

    python bench/start_states.py --clips sub8_largebox_000 --noise-seeds none,0,1,2

Clip names are OMOMO_retarget clips from ../shared/data/interact.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

SHARED = Path(__file__).resolve().parents[2] / "shared" / "data" / "interact" / "OMOMO_retarget"


def _reports(problem, states: np.ndarray, separate: bool) -> tuple[list, list[float]]:
    """StartReports of ``states`` (n, S) and the seconds of each call; ``separate`` False: with
    ``MAX_STEPS`` = 0, the ground steps alone."""
    from repho.control import start_state

    steps = start_state.MAX_STEPS
    start_state.MAX_STEPS = steps if separate else 0
    try:
        reports, seconds = [], []
        for state in states:
            t0 = time.perf_counter()
            reports.append(start_state.valid_start_state(problem.scene.model, problem.layout, state)[1])
            seconds.append(time.perf_counter() - t0)
    finally:
        start_state.MAX_STEPS = steps
    return reports, seconds


def _cm(values) -> str:
    """'frames penetrating / mean / max' of (n,) metres."""
    from repho.control.start_state import TOLERANCE

    v = np.asarray(values)
    return f"{int((v > TOLERANCE).sum())} / {100 * v.mean():.2f} / {100 * v.max():.1f}"


def measure(clip: str, noise: str, noise_seed: str) -> list[str]:
    """The table row of one clip (``noise_seed`` "none": the clean clip)."""
    from repho.data.loaders.registry import LoadOptions, load_sequence
    from repho.eval.noise import add_noise
    from repho.pipeline.track import build_track_problem
    from repho.presets import preset

    seq = load_sequence(SHARED / f"{clip}.pt", None, LoadOptions()).sequence
    if noise_seed != "none":
        seq = add_noise(seq, noise, int(noise_seed))
    problem = build_track_problem(seq, preset("cpu"))
    t = problem.sequence.num_frames
    states = np.concatenate([problem.reference.kinematic_states(np.arange(t), 1),
                             problem.reference.kinematic_states(np.array([t - 1]), -1)])
    new, seconds = _reports(problem, states, True)
    ground, _ = _reports(problem, states, False)
    frames, ground = new[:t], ground[:t]
    moved = np.array([r.object_translation_norm for r in frames])
    return [f"{clip} ({t})", "clean" if noise_seed == "none" else noise_seed, _start(new[0]), _start(new[-1]),
            _cm([r.human_object_penetration_before for r in frames]),
            _cm([r.human_object_penetration for r in ground]), _cm([r.human_object_penetration for r in frames]),
            _cm([r.body_object_penetration for r in ground]), _cm([r.body_object_penetration for r in frames]),
            f"{100 * moved.mean():.2f} / {100 * moved.max():.1f}", str(max(r.separation_steps for r in new)),
            f"{1e3 * np.mean(seconds):.1f} / {1e3 * np.max(seconds):.1f}"]


def _start(r) -> str:
    """One start state's figures: penetration as given -> after, the object's move."""
    return (f"{100 * r.human_object_penetration_before:.1f} -> {100 * r.human_object_penetration:.1f} cm "
            f"(moved {100 * r.object_translation_norm:.1f} cm)")


HEADER = ("clip (frames)", "noise seed", "frame 0", "last frame (backward)", "given: frames / mean / max cm",
          "ground steps only", "separated", "body only: ground steps only", "body only: separated",
          "object moved mean / max cm", "steps max", "ms mean / max")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--clips", default="sub8_largebox_000")
    ap.add_argument("--noise", default="medium")
    ap.add_argument("--noise-seeds", default="none,0,1,2", help="'none' is the clean clip")
    args = ap.parse_args()
    print("| " + " | ".join(HEADER) + " |")
    print("|---|---|---|---|" + "---:|" * (len(HEADER) - 4))
    for clip in args.clips.split(","):
        for ns in args.noise_seeds.split(","):
            print("| " + " | ".join(measure(clip, args.noise, ns)) + " |", flush=True)


if __name__ == "__main__":
    main()
