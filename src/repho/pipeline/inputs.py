"""Preparing a loaded sequence for simulation: one reference frame per control step.

The policy acts once per control step (Table S.1: 2 physics steps of 1/60 s = 1/30 s), and the
tracking env advances the reference by one frame per control step, so a sequence recorded at
another rate (PhysHOI BallPlay: 25 fps) is resampled to the control rate first
(:func:`repho.data.resample.resample`). Every pipeline that simulates a sequence calls
:func:`for_simulation` once, so the run folder's ``input.npz`` is the sequence that was tracked.
"""

from __future__ import annotations

from repho.data.resample import resample
from repho.data.sequence import HOISequence


def control_rate(timestep: float, substeps: int) -> float:
    """Control steps per second for a physics ``timestep`` and ``substeps`` per control step."""
    return 1.0 / (timestep * substeps)


def for_simulation(seq: HOISequence, timestep: float, substeps: int) -> tuple[HOISequence, list[str]]:
    """``seq`` at the control rate, and a warning when it had to be resampled."""
    rate = control_rate(timestep, substeps)
    if abs(seq.fps - rate) < 1e-6:
        return seq, []
    out = resample(seq, rate)
    return out, [f"resampled from {seq.fps:g} fps ({seq.num_frames} frames) to the control rate "
                 f"{rate:g} Hz ({out.num_frames} frames)"]
