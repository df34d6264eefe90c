"""The per-frame kinematic buffers of RePHO (S.3, Alg. 2 lines 3-5), stored as arrays.

For each direction d (forward ``+1``, backward ``-1``) there are three buffers, indexed by the
reference frame t (never by a time-reversed index, also for the backward direction):

- self buffer  B_self^d:  3 slots per frame of {Kin, CP, L, R}, initialised to {K[t], None, 0, 0};
  slot 3 (index :data:`INTER_SLOT` = 2) is reserved for inter-direction states (Alg. 3 line 47);
- cross buffer B_cross^d: 3 slots per frame of {Kin, CP, L}, initialised to {K[t], None, 0};
- track buffer B_track^d: 1 slot per frame, the tracking target, initialised to K[t].

Kin is the full simulator state (``SimBackend.state_dim`` float64 values); CP is, per hand joint
(:data:`HAND_JOINTS`), the index of the object vertex it touches or :data:`NO_CONTACT` (S.2); a slot
whose CP entries are all :data:`NO_CONTACT` holds "None". Every slot also records which direction
wrote it (:data:`WRITER_INPUT` while it still holds the kinematic input) and at which epoch
(0 = initialisation).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from repho.data.skeleton import LEFT_HAND, RIGHT_HAND
from repho.errors import RephoError

SLOTS = 3
"""Slots per frame in the self and cross buffers (S.3)."""
INTER_SLOT = 2
"""0-based index of slot 3 of the self buffer, reserved for inter-direction states (Alg. 3 l. 47)."""
FORWARD, BACKWARD = 1, -1
"""Direction flags, as in ``TrackingEnv.reset(direction=...)``."""
DIRECTIONS = (FORWARD, BACKWARD)
WRITER_INPUT = 0
"""``writer`` value of a slot that still holds the kinematic input K[t]."""
NO_CONTACT = -1
"""CP entry of a hand joint without a contact point."""
HAND_JOINTS: tuple[int, ...] = LEFT_HAND + RIGHT_HAND
"""(H = 32,) SMPL-H joints that can hold a contact point: each wrist and its 15 finger joints."""
NUM_HAND_JOINTS = len(HAND_JOINTS)


def direction_name(direction: int) -> str:
    """``forward`` or ``backward``."""
    if direction == FORWARD:
        return "forward"
    if direction == BACKWARD:
        return "backward"
    raise ValueError(f"direction must be +1 or -1, got {direction}")


@dataclass(eq=False)
class SelfBuffer:
    """B_self^d: (T, 3) slots of {Kin, CP, L, R} plus who wrote each slot and when."""

    state: np.ndarray
    """(T, 3, D) float64 simulator state Kin."""
    cp: np.ndarray
    """(T, 3, H) int32 contact points: object vertex index per hand joint, -1 for none."""
    length: np.ndarray
    """(T, 3) int64 rollout length L, in frames along the buffer's direction."""
    ret: np.ndarray
    """(T, 3) float64 discounted return R."""
    writer: np.ndarray
    """(T, 3) int8 direction whose rollout produced the state (0 = kinematic input)."""
    epoch: np.ndarray
    """(T, 3) int64 epoch of the last write (0 = initialisation)."""


@dataclass(eq=False)
class CrossBuffer:
    """B_cross^d: (T, 3) slots of {Kin, CP, L}; L = frames travelled from the rollout's start."""

    state: np.ndarray
    """(T, 3, D) float64 simulator state Kin."""
    cp: np.ndarray
    """(T, 3, H) int32 contact points, -1 for none."""
    length: np.ndarray
    """(T, 3) int64 frames travelled in direction d to reach t: a length for the OPPONENT."""
    writer: np.ndarray
    """(T, 3) int8 direction whose rollout produced the state (0 = kinematic input)."""
    epoch: np.ndarray
    """(T, 3) int64 epoch of the last write (0 = initialisation)."""


@dataclass(eq=False)
class TrackBuffer:
    """B_track^d: the tracking target of direction d, one state per frame."""

    state: np.ndarray
    """(T, D) float64 simulator state tracked at frame t."""
    writer: np.ndarray
    """(T,) int8 direction whose inference rollout produced it (0 = kinematic input)."""
    epoch: np.ndarray
    """(T,) int64 epoch of the last write (0 = initialisation)."""


@dataclass(eq=False)
class DirectionBuffers:
    """The three buffers of one direction."""

    direction: int
    """+1 forward or -1 backward."""
    self_: SelfBuffer
    """B_self^d."""
    cross: CrossBuffer
    """B_cross^d."""
    track: TrackBuffer
    """B_track^d."""

    @property
    def num_frames(self) -> int:
        """T."""
        return int(self.self_.length.shape[0])


def init_direction(kin_states: np.ndarray, direction: int) -> DirectionBuffers:
    """Buffers of one direction initialised from the kinematic input (Alg. 2 lines 3-5).

    ``kin_states`` (T, D): K[t] as simulator states.
    """
    direction_name(direction)
    kin = np.asarray(kin_states, dtype=np.float64)
    if kin.ndim != 2 or kin.shape[0] < 2:
        raise ValueError(f"kin_states must be (T >= 2, D), got {kin.shape}")
    t = kin.shape[0]

    def slots() -> dict[str, np.ndarray]:
        return {
            "state": np.repeat(kin[:, None], SLOTS, axis=1),
            "cp": np.full((t, SLOTS, NUM_HAND_JOINTS), NO_CONTACT, dtype=np.int32),
            "length": np.zeros((t, SLOTS), dtype=np.int64),
            "writer": np.zeros((t, SLOTS), dtype=np.int8),
            "epoch": np.zeros((t, SLOTS), dtype=np.int64),
        }

    return DirectionBuffers(
        direction=direction,
        self_=SelfBuffer(ret=np.zeros((t, SLOTS)), **slots()),
        cross=CrossBuffer(**slots()),
        track=TrackBuffer(
            state=kin.copy(), writer=np.zeros(t, dtype=np.int8), epoch=np.zeros(t, dtype=np.int64)
        ),
    )


_PARTS = {"self": ("state", "cp", "length", "ret", "writer", "epoch"),
          "cross": ("state", "cp", "length", "writer", "epoch"),
          "track": ("state", "writer", "epoch")}


def to_arrays(bufs: DirectionBuffers, with_states: bool = True) -> dict[str, np.ndarray]:
    """Flat ``{"<dir>/<buffer>/<field>": array}`` for an ``.npz`` (states left out unless asked)."""
    name = direction_name(bufs.direction)
    out: dict[str, np.ndarray] = {}
    for part, fields in _PARTS.items():
        obj = {"self": bufs.self_, "cross": bufs.cross, "track": bufs.track}[part]
        for f in fields:
            if f == "state" and not with_states:
                continue
            out[f"{name}/{part}/{f}"] = getattr(obj, f).copy()
    return out


def from_arrays(arrays: dict[str, np.ndarray], direction: int, where: str = "<buffers>") -> DirectionBuffers:
    """Inverse of :func:`to_arrays` (with states); raises RephoError naming a missing key."""
    name = direction_name(direction)

    def get(part: str, f: str) -> np.ndarray:
        key = f"{name}/{part}/{f}"
        if key not in arrays:
            raise RephoError(f"{where}: {key}: missing")
        return np.array(arrays[key])

    return DirectionBuffers(
        direction=direction,
        self_=SelfBuffer(**{f: get("self", f) for f in _PARTS["self"]}),
        cross=CrossBuffer(**{f: get("cross", f) for f in _PARTS["cross"]}),
        track=TrackBuffer(**{f: get("track", f) for f in _PARTS["track"]}),
    )
