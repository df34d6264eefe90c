"""What a search returns, and its open-loop replay (which must reproduce it bit-exactly)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from repho.sim.backend import SimBackend


@dataclass(frozen=True, eq=False)
class TrackResult:
    """The best elite's trajectory, n = steps + 1 frames (the start state first)."""

    direction: int
    """+1 forward, -1 backward."""
    frames: np.ndarray
    """(n,) reference frame of each state, in rollout order (decreasing for backward)."""
    states: np.ndarray
    """(n, S) simulator state at each of those frames; ``states[0]`` is the start state."""
    targets: np.ndarray
    """(n - 1, 153) float64 PD targets of each control step (step k takes ``states[k]`` to
    ``states[k + 1]``)."""
    hand_contact: np.ndarray
    """(n, 2) bool simulated hand-object contact (False at the start state: not simulated)."""
    step_cost: np.ndarray
    """(n,) tracking cost of each step (0 at the start)."""
    finished: bool
    """True when the last frame was reached."""
    stopped: str
    """Why the search stopped (``end_of_sequence``, ``budget``, ``max_frames``, or where and why it gave up)."""
    seed: int
    """Seed of the search."""
    control_steps: int
    """Candidate control steps simulated."""
    physics_steps: int
    """Physics steps simulated."""
    seconds: float
    """Wall time of the search."""
    backtracks: int
    """Backtracks used."""
    stall_frame: int
    """:attr:`repho.control.search.SearchState.stall_frame`: where the last window no candidate
    survived starts (-1: none)."""
    stall_deaths: dict[str, int]
    """Its candidates killed per S.6 rule (and ``nonfinite``)."""
    state_dim: int
    """S."""


def replay_controls(backend: SimBackend, start_state: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """Open loop: from ``start_state`` (S,) apply ``targets`` (n, 153) in env 0 of ``backend``
    (one env); returns the (n + 1, S) states, the start first."""
    if backend.num_envs != 1:
        raise ValueError("replay_controls needs a backend with one env")
    out = np.empty((targets.shape[0] + 1, start_state.shape[0]))
    backend.set_state(np.array([0]), start_state[None], contact_forces=False)
    out[0] = backend.get_state(np.array([0]))[0]
    for k in range(targets.shape[0]):
        backend.step(targets[k : k + 1])
        out[k + 1] = backend.get_state(np.array([0]))[0]
    return out
