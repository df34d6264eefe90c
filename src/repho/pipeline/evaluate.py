"""``repho evaluate``: metrics of one finished run folder or one sequence file.

A run folder is evaluated against its own kinematic input (S.6 rules) with its simulated-frame
mask and simulated hand contact; a plain sequence file against ``ref`` (default ``gt``, else
itself), with the file's own ``simulated`` / ``simulated_contact`` flags when it has them (a run's
result.npz: scored like its folder, fallback frames failing) and as a kinematic prediction (every
frame produced) when it has not.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from repho.data.body_model import BodyModel, load_body_model, model_folder
from repho.data.loaders.registry import LoadOptions, load_sequence
from repho.data.sequence import HOISequence
from repho.eval.config import METRICS, MetricConfig
from repho.eval.report import Metrics, SequenceEvaluation, accuracy_on_frames, evaluate_sequence
from repho.pipeline.run_result import is_run_folder, read_run_result


def _load(path: Path | None) -> HOISequence | None:
    return None if path is None else load_sequence(path, None, LoadOptions()).sequence


def _body_model(folder: Path | None, seqs: list[HOISequence | None]) -> BodyModel | None:
    """The SMPL-H model of the first known gender among ``seqs`` (``neutral`` if none), or None
    when no model folder is given (``--body-models`` / ``$REPHO_BODY_MODELS``)."""
    if model_folder(folder) is None:
        return None
    gender = next((s.gender for s in seqs if s is not None and s.gender is not None), "neutral")
    return load_body_model(gender, folder)


def evaluate_path(pred: Path, gt: Path | None = None, ref: Path | None = None,
                  cfg: MetricConfig = METRICS, body_models: Path | None = None) -> SequenceEvaluation:
    """Evaluate a run folder or a sequence file (see the module docstring); with a body model folder
    the human surface is the SMPL-H mesh."""
    gt_seq = _load(gt)
    if is_run_folder(Path(pred)):
        run = read_run_result(Path(pred))
        reference = _load(ref) or run.input
        model = _body_model(body_models, [gt_seq, reference, run.output])
        return evaluate_sequence(run.output, reference, gt_seq, run.hand_contact, run.simulated, cfg,
                                 body_model=model)
    pred_seq = _load(pred)
    reference = _load(ref) or gt_seq or pred_seq
    model = _body_model(body_models, [gt_seq, reference, pred_seq])
    return evaluate_sequence(pred_seq, reference, gt_seq, pred_seq.simulated_contact, pred_seq.simulated, cfg,
                             body_model=model)


def accuracy_on_run(run_dir: Path, gt: Path | None, frames: np.ndarray, cfg: MetricConfig = METRICS,
                    body_models: Path | None = None) -> Metrics:
    """3D metrics of a finished run's output vs ``gt`` on the (T,) bool ``frames`` (Table 2 protocol:
    the intersection with the baseline's segment), with the surfaces :func:`evaluate_path` uses;
    all None (0 frames) without ``gt``."""
    run, gt_seq = read_run_result(Path(run_dir)), _load(gt)
    model = None if gt_seq is None else _body_model(body_models, [gt_seq, run.input, run.output])
    return accuracy_on_frames(run.output, gt_seq, frames, cfg, model)


def summary(evaluation: SequenceEvaluation) -> dict[str, Any]:
    """The JSON payload of ``repho evaluate``: metrics plus the per-piece rule frames."""
    return {**evaluation.metrics, "failures": evaluation.failures}
