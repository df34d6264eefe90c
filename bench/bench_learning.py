"""Benchmark: does the baseline tracker learn in a fixed CPU budget? (issue: tracking task and PPO)

Runs ``repho train`` with the ``cpu`` preset on the built-in example and on
``OMOMO_retarget/sub8_largebox_000`` (the clean OMOMO reference, from ``../shared/data``), side by
side, one process per clip with one CPU thread each (physics and torch), each stopped after
``--minutes`` wall minutes. Then it prints what ``repho curves`` reports for the run folders (mean
episode length and reward at the start and end, growth, fraction of frames tracked from frame 0)
as JSON and writes the curves to ``OUT/curves.png``.

Usage: ``python bench/bench_learning.py --out runs/learning [--minutes 60] [--data ../shared/data]``
(skips the OMOMO clip with a note when the data folder is absent). Extra ``--set KEY=VALUE``
overrides go to both runs.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

CLIPS = {"example": None, "sub8_largebox_000": "interact/OMOMO_retarget/sub8_largebox_000.pt"}
"""Run name -> input path under the data folder (None: the built-in example, written first)."""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--minutes", type=float, default=60.0)
    parser.add_argument("--data", type=Path, default=Path(__file__).resolve().parents[2] / "shared" / "data")
    parser.add_argument("--set", dest="overrides", action="append", default=[])
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)

    inputs = {}
    for name, rel in CLIPS.items():
        if rel is None:
            path = args.out / "example.npz"
            subprocess.run([sys.executable, "-m", "repho.cli.main", "example", "--out", str(path)], check=True)
            inputs[name] = path
        elif (args.data / rel).is_file():
            inputs[name] = args.data / rel
        else:
            print(f"note: {args.data / rel} not found; skipping {name}", file=sys.stderr)

    env = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    procs = []
    for name, path in inputs.items():
        cmd = [sys.executable, "-m", "repho.cli.main", "train", str(path), "--out", str(args.out / name),
               "--preset", "cpu", "--epochs", "1000000", "--budget-minutes", str(args.minutes),
               "--set", "sim.num_threads=1", "--json"]
        for item in args.overrides:
            cmd += ["--set", item]
        log = open(args.out / f"{name}.log", "w")
        procs.append((name, subprocess.Popen(cmd, env=env, stdout=log, stderr=subprocess.STDOUT), log))
    for name, proc, log in procs:
        if proc.wait() != 0:
            raise SystemExit(f"{name}: repho train failed (see {args.out / (name + '.log')})")
        log.close()

    folders = [str(args.out / name) for name in inputs]
    curves = subprocess.run(
        [sys.executable, "-m", "repho.cli.main", "curves", *folders, "--out", str(args.out / "curves.png"), "--json"],
        check=True, capture_output=True, text=True, env=env,
    )
    report = json.loads(curves.stdout)
    report["minutes_per_run"] = args.minutes
    report["threads_per_run"] = 1
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
