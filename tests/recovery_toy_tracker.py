"""A toy :class:`repho.recovery.tracker.Tracker`: a rollout passes every frame whose tracking target
is clean and gives up at the first noisy one.

States are ``[frame, direction, 0, 0]``; each direction has its own target, noisy at the frames
given. ``set_tracking_target`` makes the frames it writes clean (they now hold states some rollout
really reached), which is what the tracking-target update of Alg. 3 is for. Its state for a
checkpoint (``state_arrays``) is which frames are clean.
"""

from __future__ import annotations

import numpy as np

from repho.recovery.inference import InferenceRollout
from repho.recovery.rollout import Rollout

D = 4
H = 32


class ToyTracker:
    """Forward and backward targets over ``num_frames`` frames, noisy where given."""

    def __init__(self, num_frames: int, noisy_forward: tuple[int, ...] = (), noisy_backward: tuple[int, ...] = ()):
        self.num_frames = num_frames
        self.clean = {1: np.ones(num_frames, dtype=bool), -1: np.ones(num_frames, dtype=bool)}
        self.clean[1][list(noisy_forward)] = False
        self.clean[-1][list(noisy_backward)] = False
        self.calls: list[tuple[int, int]] = []
        self.replaced: dict[int, set[int]] = {1: set(), -1: set()}
        self.tables: list[int] = []
        """Directions of the contact tables set, in order."""
        self.held: dict[tuple[int, int], InferenceRollout] = {}
        """(frame, direction) -> the farthest rollout returned from there so far."""

    def rollout(self, frame, state, direction, max_steps, budget_s=None, until_stuck=False) -> InferenceRollout:
        self.calls.append((int(frame), int(direction)))
        end = self.num_frames - 1 if direction == 1 else 0
        frames = [int(frame)]
        terminated = False
        while frames[-1] != end and len(frames) - 1 < max_steps:
            nxt = frames[-1] + direction
            if not self.clean[direction][nxt]:
                terminated = True
                break
            frames.append(nxt)
        n = len(frames)
        states = np.zeros((n, D))
        states[:, 0], states[:, 1] = frames, direction
        rollout = Rollout(direction, np.asarray(frames, dtype=np.int64), states, np.full((n, H), -1, dtype=np.int32),
                          np.ones(n - 1))
        joints = np.tile([0.0, 0.0, 1.0], (n, 52, 1))
        run = InferenceRollout(rollout, joints, np.zeros((n, 4, 3)), np.zeros((n, 2), dtype=bool),
                               terminated=terminated, nonfinite=False, causes=("object",) if terminated else ())
        key = (int(frame), int(direction))
        if key not in self.held or n > len(self.held[key].rollout.frames):
            self.held[key] = run
        return run

    def held_rollout(self, frame, direction) -> InferenceRollout | None:
        key = (int(frame), int(direction))
        return self.held[key] if key in self.held else None

    def set_tracking_target(self, direction, frames, states, source_direction) -> None:
        self.clean[direction][np.asarray(frames, dtype=np.int64)] = True
        self.replaced[direction].update(int(f) for f in frames)

    def set_contact_table(self, direction, table) -> None:
        assert table.shape == (self.num_frames, H)
        self.tables.append(int(direction))

    def time_reversed(self, states):
        out = np.array(states, dtype=np.float64, copy=True)
        out[:, 1] *= -1.0
        return out

    def state_arrays(self) -> dict[str, np.ndarray]:
        return {"clean/forward": self.clean[1].copy(), "clean/backward": self.clean[-1].copy()}

    def load_state_arrays(self, arrays, where) -> None:
        self.clean = {1: np.array(arrays["clean/forward"]), -1: np.array(arrays["clean/backward"])}


def kinematic_states(num_frames: int) -> dict[int, np.ndarray]:
    """K in both directions' time for the toy: ``[t, d, 0, 0]``."""
    out = {}
    for d in (1, -1):
        k = np.zeros((num_frames, D))
        k[:, 0], k[:, 1] = np.arange(num_frames), d
        out[d] = k
    return out
