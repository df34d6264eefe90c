"""Learning curves of run folders (``repho train`` and ``repho recover``): read, summarise, compare.

A run folder's ``tb/`` holds one scalar per epoch (``episode/length``, ``reward/mean``, ...; a
recovery prefixes them with ``forward/`` and ``backward/``). :func:`read_run_curves` turns them
into :class:`Curve` objects with the epoch and the wall minutes since the run's first epoch;
:func:`summarise` gives the numbers a learning report quotes (start, end, maximum, growth).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from repho.errors import RephoError

CURVE_TAGS = ("episode/length", "reward/mean")
"""Scalars read from every policy of a run."""
POLICY_PREFIXES = ("", "forward/", "backward/")
"""Tag prefixes of the policies a run folder may hold (train: none; recover: forward, backward)."""


@dataclass(frozen=True)
class Curve:
    """One scalar over a run's epochs."""

    epochs: np.ndarray
    """(N,) epoch of each value (1-based)."""
    minutes: np.ndarray
    """(N,) wall minutes from the run's first logged epoch."""
    values: np.ndarray
    """(N,) the scalar; NaN where an epoch finished no episode."""


def summarise(values: np.ndarray, head: int = 5, tail: int = 10) -> dict[str, float]:
    """``start`` = mean of the first ``head`` values, ``end`` = mean of the last ``tail``, ``max``,
    ``growth`` = end / start (NaN values ignored; NaN when start is 0 or nothing is finite)."""
    v = np.asarray(values, dtype=np.float64)
    if v.size == 0 or not np.isfinite(v).any():
        nan = float("nan")
        return {"start": nan, "end": nan, "max": nan, "growth": nan}
    start = _nanmean(v[:head])
    end = _nanmean(v[-tail:])
    growth = end / start if start and math.isfinite(start) else float("nan")
    return {"start": start, "end": end, "max": float(np.nanmax(v)), "growth": growth}


def _nanmean(v: np.ndarray) -> float:
    finite = v[np.isfinite(v)]
    return float(finite.mean()) if finite.size else float("nan")


def read_run_curves(run_dir: Path) -> dict[str, Curve]:
    """``{prefix + tag: Curve}`` for every :data:`CURVE_TAGS` scalar of every policy in ``run_dir/tb``."""
    tb = Path(run_dir) / "tb"
    if not tb.is_dir():
        raise RephoError(f"{run_dir}: no tb/ folder (not a repho train / recover run folder)")
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    acc = EventAccumulator(str(tb), size_guidance={"scalars": 0})
    acc.Reload()
    tags = set(acc.Tags()["scalars"])
    events = {p + t: acc.Scalars(p + t) for p in POLICY_PREFIXES for t in CURVE_TAGS if p + t in tags}
    if not events:
        raise RephoError(f"{run_dir}: tb/ has no {' / '.join(CURVE_TAGS)} scalars yet")
    t0 = min(e[0].wall_time for e in events.values() if e)
    return {
        tag: Curve(
            epochs=np.array([e.step for e in ev], dtype=np.int64),
            minutes=(np.array([e.wall_time for e in ev]) - t0) / 60.0,
            values=np.array([e.value for e in ev], dtype=np.float64),
        )
        for tag, ev in events.items()
    }


def run_summary(run_dir: Path) -> dict[str, object]:
    """Per-curve :func:`summarise` plus epochs, minutes and, when the run finished, the fraction of
    frames tracked from frame 0 (``result.json``)."""
    curves = read_run_curves(run_dir)
    out: dict[str, object] = {"run": str(run_dir)}
    for tag, c in curves.items():
        out[tag] = {**summarise(c.values), "epochs": int(c.epochs[-1]), "minutes": float(c.minutes[-1])}
    result = Path(run_dir) / "result.json"
    if result.is_file():
        data = json.loads(result.read_text())
        if "fraction_tracked_from_frame_0" in data:
            out["fraction_tracked_from_frame_0"] = float(data["fraction_tracked_from_frame_0"])
    return out
