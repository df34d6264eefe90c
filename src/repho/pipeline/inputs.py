"""Preparing a loaded sequence for simulation: one reference frame per control step, then the
input corrections of the run's :class:`repho.data.config.InputConfig`.

The policy acts once per control step (Table S.1: 2 physics steps of 1/60 s = 1/30 s), and the
tracking env advances the reference by one frame per control step, so a sequence recorded at
another rate (PhysHOI BallPlay: 25 fps) is resampled to the control rate first
(:func:`repho.data.resample.resample`). Then, where the config asks, the human (and object) are
low-passed over time (:mod:`repho.data.low_pass`) and the body is levelled on its standing feet
(:mod:`repho.data.level`). Every pipeline that simulates a sequence calls :func:`for_simulation`
once on the input as given, so the run folder's ``input.npz`` is the sequence that was tracked;
code that reads a run's ``input.npz`` back uses it as it is (:func:`at_control_rate` only checks).
"""

from __future__ import annotations

from repho.data.config import InputConfig
from repho.data.level import level_sequence
from repho.data.low_pass import low_pass_sequence
from repho.data.resample import resample
from repho.data.sequence import HOISequence
from repho.errors import input_error


def control_rate(timestep: float, substeps: int) -> float:
    """Control steps per second for a physics ``timestep`` and ``substeps`` per control step."""
    return 1.0 / (timestep * substeps)


def for_simulation(seq: HOISequence, timestep: float, substeps: int,
                   prep: InputConfig) -> tuple[HOISequence, list[str]]:
    """``seq`` at the control rate with ``prep``'s corrections applied, and a note for each thing
    done to it."""
    rate = control_rate(timestep, substeps)
    notes = []
    if abs(seq.fps - rate) >= 1e-6:
        out = resample(seq, rate)
        notes.append(f"resampled from {seq.fps:g} fps ({seq.num_frames} frames) to the control rate "
                     f"{rate:g} Hz ({out.num_frames} frames)")
        seq = out
    if prep.low_pass_frames > 0 or prep.object_low_pass_frames > 0:
        seq = low_pass_sequence(seq, prep.low_pass_frames, prep.object_low_pass_frames)
        notes.append(f"low-passed over time (Gaussian sigma: human {prep.low_pass_frames:g}, "
                     f"object {prep.object_low_pass_frames:g} frames; input.low_pass_frames)")
    if prep.level_fraction > 0:
        seq, tilt = level_sequence(seq, prep)
        notes.append(f"levelled on its standing feet ({prep.level_fraction:g} of their tilt: mean "
                     f"{tilt.mean():.1f}, max {tilt.max():.1f} deg; input.level_fraction)")
    return seq, notes


def at_control_rate(seq: HOISequence, timestep: float, substeps: int) -> HOISequence:
    """A run's stored ``input.npz`` (already prepared by :func:`for_simulation`), checked to be
    at the control rate; it is not prepared again."""
    rate = control_rate(timestep, substeps)
    if abs(seq.fps - rate) >= 1e-6:
        raise input_error(seq.source or "<sequence>", "fps", f"{seq.fps:g}, not the control rate {rate:g} Hz: "
                                                             "not an input.npz this config prepared")
    return seq
