"""The benchmark's ``baseline`` on the sampling tracker: the tracker without the paper's mechanism.

Issue "recovery on the sampling tracker": the baseline is the same tracker with the same budget
and the same restart rule, but no buffers written, no kinematics update, no backward direction and
no tracking-target update. Here that is :func:`repho.pipeline.recover_search.recover_search` with
no epoch (``search_recovery.max_epochs = 0``): only its result pass runs, the forward search from
frame 0 over the noisy input, checked against the input by S.6; after a failure it goes on from
the next frame (``search_recovery.restart_min_length = 0``) from the only state it holds there, the
input made valid (:func:`repho.control.start_state.valid_start_state`), the frames in between kept
kinematic. The recovery restarts the same way, from its buffer states (where they hold
L >= L_valid,1), so the two results are stitched by one rule; the baseline's rule is the more
permissive one (the very next frame).

Its run folder is a ``repho recover`` run folder (segments.json, result.npz, ...); ``repho track``
(one forward search, no restart) stays the ``track`` method.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from repho.presets import RunConfig


def baseline_config(cfg: RunConfig) -> RunConfig:
    """``cfg`` for the baseline: sampling tracker, no epoch, restart at the next frame."""
    return dataclasses.replace(cfg, search_recovery=dataclasses.replace(
        cfg.search_recovery, tracker="sampling", max_epochs=0, restart_min_length=0))


def run_for_benchmark(input_path: Path, run_dir: Path, budget_s: float, init: Path | None, cfg: RunConfig) -> None:
    """``repho benchmark`` / ``repho batch`` entry (pipeline/methods.py): the baseline within
    ``budget_s`` (``init`` unused: the tracker learns nothing). No video. A folder that already
    holds the run is resumed like a recovery's."""
    from repho.pipeline.recover_search import benchmark_run

    benchmark_run(input_path, run_dir, budget_s, baseline_config(cfg))
