"""Other velocities for a kinematic start state, for the search to choose among.

A reference frame turned into a start state carries the reference's velocities at that frame:
central differences of neighbouring frames by default (``task.state_velocity_window``), which on a
monocular reconstruction are its per-frame jitter divided by 1/30 s. At the first frame of the
``medium`` noisy plastic box 001 of the benchmark's draw 2 that is 1.2 m/s sideways, and the PD
replay from there breaks the S.6 joints rule within 15 control steps. No single other estimate
suits every clip (docs/tracking.md, "Start velocities from a fit, tried": a 9-frame fit took one
noisy clip 53 frames further, another 39 frames less far, and cost the clean large box its end).
So a search that starts from the reference's own state starts from several: that state and the
same positions with the velocities of other fits over ``windows`` frames
(:func:`repho.sim.state.qvel_from_qpos`; 0 frames: at rest) are all elites of its first boundary,
each drawing its share of the first window's candidates, and the cost chooses
(:attr:`repho.control.search.SearchState.start_alternatives`). A physical state (a recovery
buffer's simulated state) keeps its own velocities and has no alternatives.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from repho.sim.state import StateLayout, qvel_from_qpos
from repho.task.reference import Reference


class StartVelocities:
    """The alternatives of the kinematic start states of one reference."""

    def __init__(self, reference: Reference, layout: StateLayout, windows: tuple[int, ...]) -> None:
        """``windows``: frames of each fit (0: at rest); () for no alternatives."""
        self.reference = reference
        self.layout = layout
        self.windows = tuple(int(w) for w in windows)
        qpos = reference.kinematic_states(np.arange(reference.num_frames), 1)[:, layout.qpos]
        self._qvel = np.stack([qvel_from_qpos(layout, qpos, reference.fps, w) for w in self.windows]) \
            if self.windows else np.zeros((0, reference.num_frames, layout.nv))
        """(m, T, nv) forward velocities of each fit at each frame."""

    def alternatives(self, given: np.ndarray, start: np.ndarray, frame: int, direction: int) -> np.ndarray | None:
        """(m', S) ``start`` (the state a search starts from: ``given`` made valid) with the velocities
        of each fit whose velocities differ from ``start``'s, when ``given`` is the reference's
        kinematic state at ``frame`` in ``direction`` (backward: velocities negated, as the
        time-reversed reference's); None otherwise or when no fit differs."""
        if not self.windows:
            return None
        kinematic = self.reference.kinematic_states(np.array([frame]), direction)[0]
        if not np.array_equal(np.asarray(given, dtype=np.float64), kinematic):
            return None
        cols = self.layout.qvel
        out = []
        for qvel in self._qvel[:, frame]:
            velocity = direction * qvel
            if not np.array_equal(velocity, start[cols]):
                alt = np.array(start, dtype=np.float64)
                alt[cols] = velocity
                out.append(alt)
        return np.stack(out) if out else None

    def canonical(self, given: np.ndarray, frame: int, direction: int,
                  start_fix: Callable[[np.ndarray], np.ndarray]) -> np.ndarray:
        """The state a search from ``given`` at ``frame`` is asked for: the reference's kinematic
        state there when ``given`` is one of its alternatives made valid by ``start_fix`` (a
        recovery buffer holds the start a search began from, which may be an alternative, and
        the search that chose it is the one to continue), else ``given`` itself."""
        given = np.asarray(given, dtype=np.float64)
        velocities = direction * self._qvel[:, frame]
        if not any(np.array_equal(given[self.layout.qvel], v) for v in velocities):
            return given
        kinematic = self.reference.kinematic_states(np.array([frame]), direction)[0]
        alternatives = self.alternatives(kinematic, start_fix(kinematic), frame, direction)
        if alternatives is not None and any(np.array_equal(given, alt) for alt in alternatives):
            return kinematic
        return given

    def describe(self, result_start: np.ndarray, start: np.ndarray, direction: int, frame: int) -> str:
        """Which start a search's result began from: ``start`` (its start state) or one fit."""
        if np.array_equal(result_start, start):
            return "the start state's own velocities"
        for w, qvel in zip(self.windows, self._qvel[:, frame]):
            if np.array_equal(result_start[self.layout.qvel], direction * qvel):
                return "at rest" if w == 0 else f"a {w}-frame fit"
        return "unknown"
