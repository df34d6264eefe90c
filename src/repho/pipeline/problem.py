"""What training needs from one input: env factories, reference states and the result writer."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np

from repho.rl.evaluate import TrackResult
from repho.rl.protocols import StepOutLike, VecEnv


@dataclass(frozen=True)
class TrainingProblem:
    """What training needs from a sequence: envs and the reference states to start them in."""

    make_env: Callable[[int], VecEnv]
    """``num_envs -> env`` over the sequence, for training."""
    make_eval_env: Callable[[], VecEnv]
    """A 1-env env for the frame-0 evaluation (no time limit: it may run the whole sequence)."""
    reference_states: Callable[[int], np.ndarray]
    """``direction -> (T, S)`` simulator states of every reference frame (reference state init)."""
    num_frames: int
    """T, frames of the reference."""
    output: Callable[[], OutputRecorder] | None
    """Makes the recorder that turns the evaluation rollout into the run result files; None: no
    result sequence (problems without a HOISequence, e.g. the toy env of the tests)."""


class OutputRecorder(Protocol):
    """Sees each evaluation step, then writes the run result files."""

    def record(self, out: StepOutLike) -> None:
        """One step of the evaluation rollout."""
        ...

    def write(self, root: Path, tracked: TrackResult, start_state: np.ndarray) -> None:
        """Write result.npz and friends into the run folder ``root``."""
        ...
