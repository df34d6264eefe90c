"""``repho recover --tracker sampling``: the RePHO recovery on the sampling tracker, in a run folder.

:class:`repho.recovery.search_recovery.SearchRecovery` runs Algorithms 2-3 with searches as
rollouts (:class:`repho.recovery.search_tracker.SearchTracker`), then the result pass. The wall
budget (``--budget-minutes``, else ``search_recovery.seconds_per_frame`` x frames) is split: an
epoch starts only while the time left exceeds the result pass's reserve (:func:`result_reserve`)
plus the last epoch's duration, the result pass gets the rest (after a tracking-target update it
searches the whole clip again, so it must fit). When the budget ended the epochs and the pass left
time (``search_recovery.epochs_after_result``), epochs run in a share of it (:func:`epoch_deadline`),
then another pass in the rest, until no epoch fits; the result is the best pass by the input's
rules (:func:`best_pass`).

Outputs in the run folder (besides config.json and run.json):

| file | content |
|---|---|
| result.npz, result_frames.npz, input.npz | the run result contract (docs/architecture.md) |
| segments.json | simulated frame ranges and what ended each (like Table S.5) |
| buffers.npz | per frame and slot: L, R, writer direction, epoch, for each buffer and direction |
| buffers_L.png | heatmap of L (frames x slots, both directions) |
| recovery_log.json | every epoch's rollouts, Alg. 3 updates and timings |
| recover.mp4 | input and result side by side (needs OpenGL) |
| checkpoints/search.npz | the resumable checkpoint after the last completed epoch (pipeline/search_checkpoint.py) |
| result.json | the summary ``repho recover`` prints |

``resume`` continues from ``checkpoints/search.npz`` with the next epoch, exactly as the
uninterrupted run would (the checkpoint holds the rollout cache too, so nothing is searched twice);
the budget is the run's total, the time of completed epochs counted, that of a lost one not.
"""

from __future__ import annotations

import dataclasses
import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from repho.control.candidates import make_simulator
from repho.control.search import Progress
from repho.control.start_state import valid_start_state
from repho.control.start_velocity import StartVelocities
from repho.data.sequence import HOISequence
from repho.errors import RephoError
from repho.pipeline.recovery_problem import kinematic_check
from repho.pipeline.run_folder import RunFolder, store_config, write_result
from repho.pipeline.run_result import write_run_result
from repho.pipeline.search_checkpoint import (Fingerprint, RunProgress, SearchCheckpoint, load_search_checkpoint,
                                              run_fingerprint, save_search_checkpoint)
from repho.pipeline.track import TrackProblem, build_track_problem
from repho.presets import RunConfig
from repho.recovery.buffers import to_arrays
from repho.recovery.config import SearchRecoveryConfig
from repho.recovery.plots import close_figure, length_heatmap
from repho.recovery.result import KinematicCheck, RecoveryResult, failure_position, longest_simulated, merge_fallback
from repho.recovery.search_recovery import Phase, SearchEpoch, SearchRecovery
from repho.recovery.search_tracker import SearchTracker
from repho.sim.config import RenderConfig
from repho.sim.factory import make_backend
from repho.sim.render import render_side_by_side, write_video
from repho.sim.state import sequence_from_states
from repho.task.reference import StateTargets
from repho.utils.atomic import atomic_path, write_text_atomic

SEGMENTS_JSON = "segments.json"
BUFFERS_NPZ = "buffers.npz"
HEATMAP_PNG = "buffers_L.png"
LOG_JSON = "recovery_log.json"
VIDEO_MP4 = "recover.mp4"


RESULT_MARGIN = 1.5
"""The result pass's reserve is this many times frames x the measured search time per frame (a
search that backtracks takes longer than the average frame)."""


def result_reserve(budget_s: float, seconds_per_frame: float | None, num_frames: int) -> float:
    """Seconds kept for the result pass: a third of the budget before anything is measured, else
    :data:`RESULT_MARGIN` x frames x the measured seconds per frame."""
    if seconds_per_frame is None:
        return budget_s / 3
    return RESULT_MARGIN * seconds_per_frame * num_frames


def epoch_deadline(now: float, deadline: float, budget_s: float, seconds_per_frame: float | None, num_frames: int,
                   last_epoch_s: float, last_pass_s: float | None, after: SearchRecoveryConfig) -> float | None:
    """When the next epoch must end (monotonic s), None when none fits (module doc). Before any
    result pass: :func:`result_reserve` before ``deadline``, if the last epoch's duration fits
    before that. After one (``last_pass_s``): the share ``after.after_result_epoch_share`` of the
    time left less :data:`RESULT_MARGIN` x that pass's duration, if that is at least
    ``after.min_epoch_after_result_s``; the rest is the next pass's, which may have to search
    where the epochs' states now promise a longer piece."""
    if last_pass_s is None:
        end = deadline - result_reserve(budget_s, seconds_per_frame, num_frames)
        return end if now + last_epoch_s < end else None
    share = (deadline - now - RESULT_MARGIN * last_pass_s) * after.after_result_epoch_share
    return now + share if share >= after.min_epoch_after_result_s else None


def default_budget_s(cfg: RunConfig, num_frames: int) -> float:
    """The wall budget of a run given none: ``seconds_per_frame`` x frames."""
    return cfg.search_recovery.seconds_per_frame * num_frames


def recover_search(seq: HOISequence, folder: RunFolder, cfg: RunConfig, budget_s: float | None = None,
                   on_phase: Callable[[Phase], None] | None = None, render: bool = True,
                   resume: bool = False) -> dict[str, Any]:
    """Recover ``seq`` into ``folder`` (module doc); returns the result.json summary.

    ``resume``: continue from the folder's checkpoint with the next epoch (:func:`resume_point`);
    ``budget_s`` is the run's total budget, the wall time already spent counting against it
    (None: the budget the run had)."""
    started = time.monotonic()
    problem = build_track_problem(seq, cfg)
    t_all = problem.sequence.num_frames
    fingerprint = run_fingerprint(problem.sequence, cfg)
    saved = resume_point(folder, fingerprint) if resume else None
    progress = run_progress(saved, budget_s, default_budget_s(cfg, t_all))
    budget = progress.budget_s
    t0 = started - progress.elapsed_s
    deadline = t0 + budget
    check = kinematic_check(problem.reference)
    backend = make_backend(problem.scene, cfg.control.samples, cfg.sim)

    current = ["start"]

    def phase(name: str) -> None:
        current[0] = name
        if on_phase is not None:
            on_phase(Phase(name, time.monotonic() - t0, budget))

    def window(p: Progress) -> None:
        if on_phase is not None:
            on_phase(Phase(f"{current[0]}, frame {p.frame}", time.monotonic() - t0, budget))

    try:
        sim = make_simulator(backend, problem.scene, problem.reference, cfg.task, cfg.control, cfg.sim.substeps)
        model, layout = problem.scene.model, problem.layout
        tracker = SearchTracker(sim, cfg.control, problem.reference, StateTargets(problem.scene), layout.qvel,
                                lambda s: valid_start_state(model, layout, s)[0],
                                cfg.task.contact_point_distance, cfg.rl.seed,
                                StartVelocities(problem.reference, layout, cfg.control.start_velocity_windows))
        tracker.on_progress = window
        kin = {d: problem.reference.kinematic_states(np.arange(t_all), d) for d in (1, -1)}
        recovery = SearchRecovery(tracker, kin, cfg.recovery, cfg.search_recovery, cfg.rl.seed,
                                  lambda run: failure_position(run, check, cfg.task.termination)[0] is None)
        if saved is not None:
            recovery.load_state_arrays(saved.arrays, str(folder.search_checkpoint))
        passes: list[ResultPass] = []
        while True:
            stopped_by = "max_epochs"
            while recovery.epoch < cfg.search_recovery.max_epochs:
                if recovery.whole:
                    break
                explore_deadline = epoch_deadline(time.monotonic(), deadline, budget, tracker.stats.seconds_per_frame,
                                                  t_all, progress.last_epoch_s,
                                                  passes[-1].seconds if passes else None, cfg.search_recovery)
                if explore_deadline is None:
                    stopped_by = "budget"
                    break
                report = _epoch(recovery, explore_deadline, phase, folder)
                progress.last_epoch_s = report.seconds
                progress.log.append({"epoch": report.epoch, "seconds": round(report.seconds, 2),
                                     "counts": report.counts, "events": report.events})
                progress.elapsed_s = time.monotonic() - t0
                save_search_checkpoint(folder.search_checkpoint, recovery, progress, fingerprint)
            if recovery.whole:
                stopped_by = "whole"
            if passes and passes[-1].after_epoch == recovery.epoch:
                break
            phase("result")
            passes.append(_result_pass(recovery, check, cfg, deadline))
            if stopped_by != "budget" or not cfg.search_recovery.epochs_after_result:
                break
        kept = best_pass(passes)
        res = kept.result
    finally:
        backend.close()
    outputs = write_outputs(folder.root, problem, recovery, res, progress.log, render)
    outputs["checkpoint"] = folder.search_checkpoint
    summary = {
        "run_folder": str(folder.root),
        "tracker": "sampling",
        "epochs": recovery.epoch,
        "stopped_by": stopped_by,
        "result_from": kept.source,
        "result_pass_longest_segment": kept.pass_longest,
        "result_later_piece_from": kept.later_start,
        "result_passes": [p.to_json() for p in passes],
        "result_kept_pass": passes.index(kept) + 1,
        "resumed_after_epoch": None if saved is None else saved.epoch,
        "budget_s": round(budget, 1),
        "fraction_simulated": res.fraction_simulated,
        "segments": res.to_json()["segments"],
        "buffers": recovery.summary(),
        "searches": {"rollouts": tracker.stats.rollouts, "frames": tracker.stats.frames,
                     "cache_hits": tracker.cache.hits, "control_steps": tracker.stats.control_steps,
                     "seconds": round(tracker.stats.seconds, 1)},
        "outputs": {k: str(v) for k, v in outputs.items()},
        "wall_s": round(time.monotonic() - t0, 1),
    }
    write_result(folder, summary)
    return summary


@dataclasses.dataclass(frozen=True, eq=False)
class ResultPass:
    """One result pass of the run and what it returned (compared by identity, as its result is)."""

    after_epoch: int
    """Epochs completed before it."""
    result: RecoveryResult
    """The sequence it returned."""
    source: str
    """:attr:`SearchRecovery.result_source` of the pass."""
    pass_longest: int
    """:attr:`SearchRecovery.pass_longest` of the pass."""
    later_start: int | None
    """:attr:`SearchRecovery.later_start` of the pass."""
    seconds: float
    """Its wall time."""

    def to_json(self) -> dict[str, Any]:
        """Its entry of result.json's ``result_passes``."""
        return {"after_epoch": self.after_epoch, "longest_segment": longest_simulated(self.result),
                "fraction_simulated": self.result.fraction_simulated, "seconds": round(self.seconds, 1)}


def _result_pass(recovery: SearchRecovery, check: KinematicCheck, cfg: RunConfig, deadline: float) -> ResultPass:
    """The result pass now, its searches given the time left before ``deadline``."""
    started = time.monotonic()
    res = recovery.result(check, cfg.task.termination, deadline)
    return ResultPass(recovery.epoch, res, recovery.result_source, recovery.pass_longest, recovery.later_start,
                      time.monotonic() - started)


def best_pass(passes: list[ResultPass]) -> ResultPass:
    """The pass whose longest simulated piece is longest (the one SR-F counts), then the one
    simulating most frames, then the later one (``search_recovery.epochs_after_result``); judged
    against the input only."""
    return max(reversed(passes), key=lambda p: (longest_simulated(p.result), p.result.fraction_simulated))


def resume_point(folder: RunFolder, fingerprint: Fingerprint) -> SearchCheckpoint | None:
    """The folder's checkpoint, checked against this run; None, said in one line, when the run
    stopped before its first epoch ended (there is nothing to continue: it starts over)."""
    path = folder.search_checkpoint
    if not path.is_file():
        print(f"repho: {path}: no checkpoint yet (the run stopped in its first epoch); starting it again "
              "from the beginning", flush=True)
        return None
    return load_search_checkpoint(path, fingerprint)


def run_progress(saved: SearchCheckpoint | None, budget_s: float | None, default_s: float) -> RunProgress:
    """The run's progress so far (none on a new run) with its total budget: ``budget_s`` when
    given, else the checkpoint's, else ``default_s``."""
    if saved is None:
        return RunProgress(0.0, default_s if budget_s is None else float(budget_s), 0.0, [])
    progress = saved.progress
    if budget_s is not None:
        progress.budget_s = float(budget_s)
    return progress


def _epoch(recovery: SearchRecovery, deadline: float, phase: Callable[[str], None],
           folder: RunFolder) -> SearchEpoch:
    """One epoch; on Ctrl-C (or SIGTERM) says what ``--resume`` continues from, then re-raises."""
    try:
        return recovery.run_epoch(deadline, phase)
    except KeyboardInterrupt:
        done = recovery.epoch - 1
        kept = "--resume starts the run again"
        if done:
            kept = f"{folder.search_checkpoint} holds epoch {done}, --resume continues from it"
        print(f"\nrepho: epoch {done + 1} lost; {kept}", flush=True)
        raise


def set_search_max_epochs(folder: RunFolder, cfg: RunConfig, epochs: int) -> RunConfig:
    """``cfg`` with ``search_recovery.max_epochs = epochs``, stored back into the folder (``--epochs``
    on a resume; the checkpoint's fingerprint leaves it out)."""
    return store_config(folder, dataclasses.replace(cfg, search_recovery=dataclasses.replace(cfg.search_recovery, max_epochs=epochs)))


def write_outputs(root: Path, problem: TrackProblem, recovery: SearchRecovery, res: RecoveryResult,
                  log: list[dict[str, Any]], render: bool) -> dict[str, Path]:
    """Every output file of the module table but result.json; returns name -> path."""
    seq = problem.sequence
    out = merge_fallback(sequence_from_states(problem.layout, res.states, seq), seq, res.simulated)
    write_text_atomic(root / SEGMENTS_JSON, json.dumps(res.to_json(), indent=2) + "\n")
    write_text_atomic(root / LOG_JSON, json.dumps(log, indent=2) + "\n")
    arrays: dict[str, np.ndarray] = {}
    for bufs in recovery.bufs.values():
        arrays.update(to_arrays(bufs, with_states=False))
    with atomic_path(root / BUFFERS_NPZ) as tmp:
        with open(tmp, "wb") as fh:
            np.savez(fh, **arrays)
    fig = length_heatmap(list(recovery.bufs.values()), recovery.epoch)
    with atomic_path(root / HEATMAP_PNG) as tmp:
        fig.savefig(tmp, dpi=100, format="png")
    close_figure(fig)
    paths = {"segments": root / SEGMENTS_JSON, "buffers": root / BUFFERS_NPZ, "heatmap": root / HEATMAP_PNG,
             "log": root / LOG_JSON}
    if render:
        kin = problem.reference.kinematic_states(np.arange(seq.num_frames), 1)
        q = problem.layout.qpos
        try:
            images = render_side_by_side(problem.scene.model, [kin[:, q], res.states[:, q]], ["input", "result"],
                                         seq.root_pos, RenderConfig())
            paths["video"] = write_video(images, root / VIDEO_MP4, seq.fps)
        except RephoError as exc:  # no OpenGL here: the run's results stand without the video
            print(f"repho: {VIDEO_MP4} not rendered: {exc}", flush=True)
    write_run_result(root, out, seq, res.simulated, res.hand_contact)
    paths["result"] = root / "result.npz"
    return paths


def run_for_benchmark(input_path: Path, run_dir: Path, budget_s: float, init: Path | None, cfg: RunConfig,
                      **ablation: bool) -> None:
    """``repho benchmark`` / ``repho batch`` entry (pipeline/methods.py): recover within ``budget_s``
    (``init`` is unused: the sampling tracker learns no policy). No video. ``ablation``:
    :class:`RecoveryConfig` switches to change. A folder that already holds this run is resumed
    (its stored config; ``budget_s`` stays the total)."""
    cfg = dataclasses.replace(cfg, search_recovery=dataclasses.replace(cfg.search_recovery, tracker="sampling"),
                              recovery=cfg.recovery.replace(**ablation))
    benchmark_run(input_path, run_dir, budget_s, cfg)


def benchmark_run(input_path: Path, run_dir: Path, budget_s: float, cfg: RunConfig) -> None:
    """:func:`recover_search` of ``input_path`` with ``cfg`` in a new run folder ``run_dir``, no video;
    a folder that already holds the run is resumed with its stored config instead (``budget_s``
    stays the run's total)."""
    from repho.data.loaders.registry import LoadOptions, load_sequence
    from repho.pipeline.run_folder import create, reopen

    seq = load_sequence(Path(input_path), None, LoadOptions()).sequence
    if (Path(run_dir) / "config.json").is_file():
        folder, stored = reopen(Path(run_dir), checkpoint=None)
        recover_search(seq, folder, stored, budget_s=budget_s, render=False, resume=True)
        return
    folder = create(Path(run_dir), cfg, Path(input_path))
    recover_search(seq, folder, cfg, budget_s=budget_s, render=False)


def run_no_backward(input_path: Path, run_dir: Path, budget_s: float, init: Path | None, cfg: RunConfig) -> None:
    """Ablation ``recover_no_backward``: the forward direction only (no dual propagation)."""
    run_for_benchmark(input_path, run_dir, budget_s, init, cfg, forward_only=True)


def run_no_kinematic_update(input_path: Path, run_dir: Path, budget_s: float, init: Path | None,
                            cfg: RunConfig) -> None:
    """Ablation ``recover_no_kin_update``: buffers and targets keep the input."""
    run_for_benchmark(input_path, run_dir, budget_s, init, cfg, kinematic_update=False)


def run_no_adaptive_sampling(input_path: Path, run_dir: Path, budget_s: float, init: Path | None,
                             cfg: RunConfig) -> None:
    """Ablation ``recover_no_adaptive``: traverse RSI only."""
    run_for_benchmark(input_path, run_dir, budget_s, init, cfg, adaptive_sampling=False)
