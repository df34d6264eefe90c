"""How much of a noisy input's error could a physical tracker remove? (docs/noise.md)

The benchmark's noise model (``repho.eval.noise``) mixes terms a physical simulation can see
(per-frame jitter of the pelvis, the joints, the fingers and the object, feet floating or sinking,
the object offset from the hands, occlusion jumps of the object) with terms it cannot: a slow
depth error along the camera ray (shared by human and object, plus the object's own) and slow
joint-rotation errors of the body, which give a physically possible motion that is simply not the
true one. A tracker that removed every visible error and followed the rest exactly would still be
as far from the clean clip as an input made with the invisible terms alone. This script scores,
for each clip and noise draw, inputs made with subsets of the terms against the clean clip, with
the benchmark's aligned MPJPE and object errors (``accuracy_on_frames`` on every frame, the
Chamfer distances left out).

Every term draws its random numbers whether its size is 0 or not (the jumps last), so a subset
is the same draw as the full input with the other terms switched off; the script checks that the
full subset reproduces ``add_noise`` exactly.

    python bench/noise_floor.py --clips sub8_largebox_000,sub2_largetable_000,sub2_woodchair_000,\
sub8_plasticbox_000,sub8_plasticbox_001 --level medium --draws 3

Clip k of draw d uses noise seed ``seed + d + k``, as ``repho benchmark --seed SEED --draws N``
does. Clip names are OMOMO_retarget clips of ../shared/data/interact (or paths of any input
repho loads). Prints a markdown table; ``--json`` writes the per-clip numbers.

With ``--runs BENCH_DIR`` (a one-draw ``repho benchmark`` folder made with ``--seed SEED`` and these
clips in this order) it also scores every simulated run on its counted segment: the result against
the clean clip (the benchmark's figure), the noisy input against the clean clip, the result
against its own input (how far the tracker is from what it follows) and against the input made
with the invisible terms alone (what a perfect removal of the visible noise would have given).

    python bench/noise_floor.py --clips ... --level medium --seed 0 --runs bench_draw0
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path

import numpy as np

SHARED = Path(__file__).resolve().parents[2] / "shared" / "data" / "interact" / "OMOMO_retarget"

KEYS = ("mpjpe_cm", "mpjpe_world_cm", "object_pos_cm", "object_rot_deg")

ALL_TERMS = ("depth_std", "object_depth_std", "smooth_pose_deg", "foot_height_std", "root_jitter_std",
             "joint_jitter_deg", "hand_jitter_deg", "object_jitter_std", "object_jitter_deg",
             "contact_offset_std", "jump_rate")
"""The size fields of ``NoiseConfig``, one per term of docs/noise.md."""

INVISIBLE = ("depth_std", "object_depth_std", "smooth_pose_deg")
"""Terms 1, 1b, 4a: slow, and a physically possible motion."""

SUBSETS = {
    "all terms (the benchmark's input)": ALL_TERMS,
    "what physics cannot see: slow depth and body pose (1, 1b, 4a)": INVISIBLE,
    "slow body pose only (4a)": ("smooth_pose_deg",),
    "slow depth only (1, 1b)": ("depth_std", "object_depth_std"),
    "what physics can see (2, 3, 4b, 5, 6, 7)": tuple(t for t in ALL_TERMS if t not in INVISIBLE),
}


def clip_path(name: str) -> Path:
    path = Path(name)
    return path if path.suffix else SHARED / f"{name}.pt"


def with_terms(level_cfg, terms: tuple[str, ...]):
    """``level_cfg`` with every size field not in ``terms`` set to 0."""
    return replace(level_cfg, **{t: 0.0 for t in ALL_TERMS if t not in terms})


def main() -> None:
    from repho.data.loaders.registry import LoadOptions, load_sequence
    from repho.eval.noise import add_noise, apply_noise, level_config
    from repho.eval.report import accuracy_on_frames

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--clips", required=True, help="comma-separated clip names or paths")
    ap.add_argument("--level", default="medium")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--draws", type=int, default=1)
    ap.add_argument("--json", type=Path, help="write the per-clip numbers here")
    ap.add_argument("--runs", type=Path, help="a one-draw benchmark folder whose runs to score as well")
    args = ap.parse_args()
    cfg = level_config(args.level)
    names = args.clips.split(",")
    for name in names:
        if not clip_path(name).exists():
            raise SystemExit(f"{clip_path(name)}: not found (../shared/data absent?)")
    rows: dict[str, list[dict]] = {label: [] for label in SUBSETS}
    for k, name in enumerate(names):
        clean = load_sequence(clip_path(name), None, LoadOptions()).sequence
        frames = np.ones(clean.num_frames, dtype=bool)
        for d in range(args.draws):
            seed = args.seed + d + k
            full = add_noise(clean, args.level, seed)
            for label, terms in SUBSETS.items():
                noisy = apply_noise(clean, with_terms(cfg, terms), np.random.default_rng(seed))
                if terms == ALL_TERMS and not np.array_equal(noisy.root_pos, full.root_pos):
                    raise SystemExit("the all-terms subset does not reproduce add_noise: the draws moved")
                m = accuracy_on_frames(noisy, clean, frames, chamfer=False)
                rows[label].append({"clip": name, "seed": seed, **{key: m[key] for key in KEYS},
                                    "frames": m["accuracy_frames"]})
    print(f"{args.level} noise, {len(names)} clips x {args.draws} draws, frame-weighted means against the clean clips\n")
    print("| noise terms | " + " | ".join(KEYS) + " |")
    print("|---|" + "---:|" * len(KEYS))
    for label, per_clip in rows.items():
        cells = [f"{weighted(per_clip, lambda r: r[key]):.1f}" for key in KEYS]
        print(f"| {label} | " + " | ".join(cells) + " |")
    runs = score_runs(args.runs, names, args.seed, cfg) if args.runs else None
    if args.json:
        args.json.write_text(json.dumps({"inputs": rows, "runs": runs}, indent=1))


PAIRS = {"result vs clean": ("result", "clean"), "input vs clean": ("input", "clean"),
         "result vs input": ("result", "input"), "result vs invisible-only input": ("result", "invisible")}


def score_runs(folder: Path, names: list[str], seed: int, cfg) -> list[dict]:
    """Every run of a one-draw benchmark folder on its counted segment (:data:`PAIRS`, MPJPE and
    object position); prints a table per method and returns the per-run numbers."""
    from repho.data.sequence import load
    from repho.eval.noise import apply_noise
    from repho.eval.report import accuracy_on_frames

    methods = sorted(p.name for p in (folder / "runs").iterdir() if p.is_dir())
    out = []
    for k, name in enumerate(names):  # each clip's inputs made and checked once, for every method
        inputs = folder / "inputs" / Path(name).stem
        clean = load(inputs / "gt.npz")
        if not np.array_equal(apply_noise(clean, cfg, np.random.default_rng(seed + k)).root_pos,
                              load(inputs / "noisy.npz").root_pos):
            raise SystemExit(f"{inputs / 'noisy.npz'}: not the {name} input of noise seed {seed + k} at this "
                             "level: give the folder's --seed, --level and its clips in their order")
        invisible = apply_noise(clean, with_terms(cfg, INVISIBLE), np.random.default_rng(seed + k))
        for method in methods:
            run = folder / "runs" / method / Path(name).stem
            if not (run / "metrics.json").is_file():
                continue
            segment = json.loads((run / "metrics.json").read_text()).get("segment")
            if not segment:
                continue
            first, last = map(int, segment.split("-"))
            seqs = {"clean": clean, "invisible": invisible, "result": load(run / "result.npz"),
                    "input": load(run / "input.npz")}
            frames = np.zeros(clean.num_frames, dtype=bool)
            frames[first:last + 1] = True
            row = {"method": method, "clip": name, "segment": segment, "frames": int(frames.sum())}
            for label, (a, b) in PAIRS.items():
                m = accuracy_on_frames(seqs[a], seqs[b], frames, chamfer=False)
                row[label] = [m["mpjpe_cm"], m["object_pos_cm"]]
            out.append(row)
    out.sort(key=lambda r: methods.index(r["method"]))  # per method, clips in their order
    print(f"\nRuns of {folder.name} on their counted segments (MPJPE cm / object position cm, frame-weighted)\n")
    print("| method | " + " | ".join(PAIRS) + " |")
    print("|---|" + "---:|" * len(PAIRS))
    for method in dict.fromkeys(r["method"] for r in out):
        mine = [r for r in out if r["method"] == method]
        cells = [f"{weighted(mine, lambda r: r[p][0]):.1f} / {weighted(mine, lambda r: r[p][1]):.1f}" for p in PAIRS]
        print(f"| {method} | " + " | ".join(cells) + " |")
    return out


def weighted(rows: list[dict], value) -> float:
    """The mean of ``value(row)`` over ``rows``, weighted by their scored frames."""
    return float(np.average([value(r) for r in rows], weights=[r["frames"] for r in rows]))


if __name__ == "__main__":
    main()
