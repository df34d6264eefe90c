"""Per-epoch-window numbers of ``repho train`` runs (the fine-tune table of docs/learning.md).

For each run folder: the mean episode length, the mean reward, the critic loss and its explained
variance, and the actor's KL, each averaged over windows of epochs; the frames the final policy
tracks from frame 0 (``result.json``).

    python bench/finetune_curves.py runs/ft_w0 runs/ft_w10 runs/ft_scratch --windows 1,2-5,6-10,11-20,21-60,61-120
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

TAGS = ("episode/length", "reward/mean", "loss/critic", "value/explained_variance", "kl")


def scalars(run: Path) -> dict[str, dict[int, float]]:
    """``{tag: {epoch: value}}`` of :data:`TAGS` from the run's tensorboard folder."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    acc = EventAccumulator(str(run / "tb"), size_guidance={"scalars": 0})
    acc.Reload()
    present = set(acc.Tags()["scalars"])
    return {tag: {e.step: e.value for e in acc.Scalars(tag)} for tag in TAGS if tag in present}


def window_mean(series: dict[int, float], first: int, last: int) -> float:
    """Mean over epochs ``first..last`` (NaN values and missing epochs left out)."""
    values = [v for epoch, v in series.items() if first <= epoch <= last and np.isfinite(v)]
    return float(np.mean(values)) if values else float("nan")


def parse_windows(text: str) -> list[tuple[int, int]]:
    """``"1,2-5"`` -> ``[(1, 1), (2, 5)]``."""
    out = []
    for part in text.split(","):
        first, _, last = part.partition("-")
        out.append((int(first), int(last or first)))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", type=Path, nargs="+")
    parser.add_argument("--windows", default="1,2-5,6-10,11-20,21-60,61-120")
    parser.add_argument("--json", type=Path, help="also write the numbers here")
    args = parser.parse_args()
    windows = parse_windows(args.windows)
    table = {}
    for run in args.runs:
        data = scalars(run)
        result_path = run / "result.json"
        result = json.loads(result_path.read_text()) if result_path.is_file() else {}
        row = {tag: {f"{a}-{b}": window_mean(series, a, b) for a, b in windows} for tag, series in data.items()}
        row["from_frame_0"] = result.get("from_frame_0")
        table[str(run)] = row
        print(run)
        for tag in TAGS:
            if tag in row:
                cells = "  ".join(f"{k}: {v:.4g}" for k, v in row[tag].items())
                print(f"  {tag:26s} {cells}")
        if row["from_frame_0"] is not None:
            print(f"  from frame 0: {row['from_frame_0']['frames_tracked']} frames {row['from_frame_0']['causes']}")
    if args.json is not None:
        args.json.write_text(json.dumps(table, indent=2) + "\n")


if __name__ == "__main__":
    main()
