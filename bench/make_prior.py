"""Make the prior shipped with repho (``--init prior``, ``src/repho/rl/priors/cpu.npz``; issue #15).

1. ``repho track`` (forward, the ``cpu`` preset's defaults, one thread, a budget per clip) on each
   training clip; a clip whose run folder already holds a ``track.json`` is not tracked again;
2. ``repho pretrain`` on all the track runs (behaviour cloning, ``--dagger-rounds``);
3. its ``prior.npz`` copied to ``--out`` with the commands that made it added to the file's
   ``meta["made"]`` (clip names relative to the data folder, no paths of this machine).

The training clips leave out the clips the benchmarks score (docs/benchmark.md): those are the
held-out set the prior is evaluated on (``bench/prior_eval.py``).

    python bench/make_prior.py --data ../shared/data --runs runs/prior --out src/repho/rl/priors/cpu.npz
"""

from __future__ import annotations

import argparse
import datetime
import subprocess
import sys
from pathlib import Path

from repho.rl.prior import load_prior, save_prior

TRAIN_CLIPS = ("sub8_largebox_001", "sub8_largebox_002", "sub8_plasticbox_002", "sub2_largetable_001",
               "sub2_woodchair_001", "sub2_largetable_002")
"""OMOMO_retarget clips the prior is cloned from (none of the benchmark clips)."""

HELD_OUT_CLIPS = ("sub8_largebox_000", "sub8_plasticbox_000", "sub8_plasticbox_001", "sub2_largetable_000",
                  "sub2_woodchair_000")
"""The benchmark clips (issues #14 / #19), never seen by the prior."""

CLIP_FOLDER = "interact/OMOMO_retarget"
"""Where the clips lie under the data folder."""


def repho(args: list[str]) -> None:
    """Run one repho command in this interpreter's environment; a failure stops the script."""
    print("+ repho " + " ".join(args), flush=True)
    subprocess.run([sys.executable, "-m", "repho.cli.main", *args], check=True)


def git_commit() -> str:
    """The checkout's commit (the prior's provenance), or ``unknown`` outside a git checkout."""
    out = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, cwd=Path(__file__).parent)
    return out.stdout.strip() if out.returncode == 0 else "unknown"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, required=True, help="the shared data folder (holds interact/)")
    ap.add_argument("--runs", type=Path, required=True, help="folder for the track and pretrain runs")
    ap.add_argument("--out", type=Path, required=True, help="the prior file to write")
    ap.add_argument("--budget-minutes", type=float, default=10.0,
                    help="repho track budget per clip (10: every training clip is tracked to its end with the "
                         "defaults of 2026-12-24, so the demonstrations do not depend on the machine's speed)")
    ap.add_argument("--dagger-rounds", type=int, default=0)
    ap.add_argument("--clips", default=",".join(TRAIN_CLIPS), help="comma-separated training clips")
    args = ap.parse_args()

    clips = [c for c in args.clips.split(",") if c]
    track_args = ["--budget-minutes", f"{args.budget_minutes:g}", "--no-video", "--set", "sim.num_threads=1"]
    commands, runs = [], []
    for clip in clips:
        run = args.runs / f"track_{clip}"
        if not (run / "track.json").is_file():
            repho(["track", str(args.data / CLIP_FOLDER / f"{clip}.pt"), "--out", str(run), *track_args])
        commands.append(" ".join(["repho track", f"{CLIP_FOLDER}/{clip}.pt", "--out", f"track_{clip}", *track_args]))
        runs.append(run)
    pre = args.runs / "pretrain"
    pretrain_args = ["--dagger-rounds", str(args.dagger_rounds)]
    repho(["pretrain", *map(str, runs), "--out", str(pre), *pretrain_args])
    commands.append(" ".join(["repho pretrain", *(r.name for r in runs), "--out pretrain", *pretrain_args]))

    prior = load_prior(pre / "prior.npz")
    made = {**prior.meta["made"], "commands": commands, "held_out_clips": list(HELD_OUT_CLIPS),
            "repho_commit": git_commit(), "date_utc": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d"),
            "script": "bench/make_prior.py"}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    save_prior(args.out, prior.policy_state, prior.meta["spaces"], made, prior.check_obs, prior.check_actions)
    print(f"{args.out}: {args.out.stat().st_size / 1e6:.1f} MB, {made['pairs']} pairs from {len(runs)} clips",
          flush=True)


if __name__ == "__main__":
    main()
