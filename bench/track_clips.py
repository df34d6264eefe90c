"""The sampling tracker's benchmark (issue "sampling tracker", reported in docs/tracking.md).

For each clip, each noise seed (or the clean clip) and each tracker seed: ``repho track`` with its
default settings (no per-clip tuning), then the result scored against the **clean** clip, beside
the input's own error against the clean clip. Resumable: finished runs are kept.

    python bench/track_clips.py --out runs/track_bench --clips example,sub8_largebox_000 --seeds 0,1,2
    python bench/track_clips.py --out runs/track_bench_noisy --noise medium --noise-seeds 0,1,2 --seeds 0

Clip names are the built-in ``example`` or OMOMO_retarget clips from ../shared/data/interact
(frame 0 of those files is zeros and is dropped by the loader). Writes ``results.json`` and
``table.md`` in ``--out``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

SHARED = Path(__file__).resolve().parents[2] / "shared" / "data" / "interact" / "OMOMO_retarget"

KEYS = ("mpjpe_cm", "object_pos_cm", "object_rot_deg", "penetration_mean_cm", "ground_penetration_mean_cm",
        "foot_skating_cm", "jitter_ms2", "contact_precision", "contact_recall")


def clean_input(name: str, folder: Path) -> Path:
    """The clean clip as a native file (written once)."""
    from repho.data.example import generate_example
    from repho.data.loaders.registry import LoadOptions, load_sequence
    from repho.data.sequence import save

    path = folder / f"{name}.npz"
    if not path.is_file():
        seq = generate_example() if name == "example" else load_sequence(SHARED / f"{name}.pt", None,
                                                                          LoadOptions()).sequence
        save(seq, path)
    return path


def noisy_input(clean: Path, level: str, seed: int, folder: Path) -> Path:
    from repho.data.sequence import load, save
    from repho.eval.noise import add_noise

    path = folder / f"{clean.stem}_{level}{seed}.npz"
    if not path.is_file():
        save(add_noise(load(clean), level, seed), path)
    return path


def evaluate(pred: Path, gt: Path) -> dict:
    from repho.pipeline.evaluate import evaluate_path, summary

    return summary(evaluate_path(pred, gt))


def _pick(metrics: dict, keys) -> dict:
    return {k: metrics.get(k) for k in keys}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--clips", default="example,sub8_largebox_000,sub2_largetable_000,sub2_woodchair_000,"
                                       "sub8_plasticbox_000,sub8_plasticbox_001")
    ap.add_argument("--seeds", default="0,1,2", help="tracker seeds")
    ap.add_argument("--noise", default="none", help="none (clean clips) or a noise level")
    ap.add_argument("--noise-seeds", default="0", help="noise seeds (with --noise)")
    ap.add_argument("--set", action="append", default=[], help="config override passed to repho track")
    ap.add_argument("--budget-minutes", type=float, default=None)
    args = ap.parse_args()
    out = args.out
    (out / "inputs").mkdir(parents=True, exist_ok=True)
    results_path = out / "results.json"
    results = json.loads(results_path.read_text()) if results_path.is_file() else {}
    for clip in args.clips.split(","):
        clean = clean_input(clip, out / "inputs")
        inputs = [(clip, clean)] if args.noise == "none" else [
            (f"{clip}_{args.noise}{ns}", noisy_input(clean, args.noise, int(ns), out / "inputs"))
            for ns in args.noise_seeds.split(",")]
        for name, inp in inputs:
            for seed in args.seeds.split(","):
                key = f"{name}/seed{seed}"
                run = out / "runs" / name / f"seed{seed}"
                if key in results:
                    continue
                cmd = [sys.executable, "-m", "repho.cli.main", "track", str(inp), "--out", str(run), "--seed", seed,
                       "--no-video"] + [x for kv in args.set for x in ("--set", kv)]
                if args.budget_minutes is not None:
                    cmd += ["--budget-minutes", str(args.budget_minutes)]
                if (run / "search_state.npz").is_file() and not (run / "track.json").is_file():
                    cmd = cmd[:5] + ["--out", str(run), "--resume", "--seed", seed, "--no-video"]
                t0 = time.time()
                proc = subprocess.run(cmd, capture_output=True, text=True, env={**os.environ, "MUJOCO_GL": "egl"})
                if proc.returncode != 0:
                    print(f"{key}: failed: {proc.stderr.strip()[-500:]}", flush=True)
                    continue
                track = json.loads((run / "track.json").read_text())
                row = {"frames": track["frames"], "frames_tracked": track["frames_tracked"],
                       "finished": track["finished"], "stopped": track["stopped"], "seconds": track["seconds"],
                       "wall_s": round(time.time() - t0, 1), "control_steps": track["control_steps"],
                       "backtracks": track["backtracks"], "start_state": track["start_state"],
                       "result_vs_clean": _pick(evaluate(run, clean), KEYS)}
                if inp != clean:
                    row["input_vs_clean"] = _pick(evaluate(inp, clean), KEYS)
                row["clean_itself"] = _pick(evaluate(clean, clean), ("foot_skating_cm", "jitter_ms2"))
                results[key] = row
                results_path.write_text(json.dumps(results, indent=2) + "\n")
                r = row["result_vs_clean"]
                print(f"{key}: {row['frames_tracked']}/{row['frames']} frames, {row['seconds']:.0f} s, "
                      f"MPJPE {r['mpjpe_cm']}, obj {r['object_pos_cm']} cm / {r['object_rot_deg']} deg, "
                      f"stopped: {row['stopped']}", flush=True)
    write_table(results, out / "table.md")


def _fmt(v) -> str:
    return "-" if v is None else (f"{v:.1f}" if isinstance(v, float) else str(v))


def write_table(results: dict, path: Path) -> None:
    lines = ["| run | frames | SR-B | wall s | control steps | MPJPE cm | obj cm | obj deg | pen cm | skate cm "
             "(clean) | jitter (clean) | contact P / R | input MPJPE / obj cm |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for key, row in results.items():
        r, c, i = row["result_vs_clean"], row["clean_itself"], row.get("input_vs_clean")
        lines.append(
            f"| {key} | {row['frames_tracked']}/{row['frames']} | {100 if row['finished'] else 0} | {row['seconds']:.0f} | "
            f"{row['control_steps']} | {_fmt(r['mpjpe_cm'])} | {_fmt(r['object_pos_cm'])} | {_fmt(r['object_rot_deg'])} | "
            f"{_fmt(r['penetration_mean_cm'])} | {_fmt(r['foot_skating_cm'])} ({_fmt(c['foot_skating_cm'])}) | "
            f"{_fmt(r['jitter_ms2'])} ({_fmt(c['jitter_ms2'])}) | {_fmt(r['contact_precision'])} / "
            f"{_fmt(r['contact_recall'])} | "
            f"{'-' if i is None else _fmt(i['mpjpe_cm']) + ' / ' + _fmt(i['object_pos_cm'])} |")
    finished = [row for row in results.values()]
    if finished:
        mp = [row["result_vs_clean"]["mpjpe_cm"] for row in finished if row["result_vs_clean"]["mpjpe_cm"] is not None]
        lines.append("")
        lines.append(f"{sum(r['finished'] for r in finished)} of {len(finished)} runs reached the last frame; "
                     f"mean MPJPE {np.mean(mp):.1f} cm over the runs (tracked frames only).")
    path.write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
