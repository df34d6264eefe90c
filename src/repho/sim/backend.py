"""The simulator interface every stage above ``sim`` uses (docs/architecture.md, sim -> SimBackend).

A backend holds E parallel envs of one scene. States are float64 numpy rows (the
:data:`repho.sim.state.STATE_SPEC` vector, layout in :class:`repho.sim.state.StateLayout`);
observable quantities come back as a :class:`SimFrame` of torch float32 tensors on the backend's
device, so a GPU backend (MuJoCo Warp) can keep them on the GPU without callers changing.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np
import torch

if TYPE_CHECKING:
    from repho.assets.scene import Scene


@dataclass(frozen=True)
class SimFrame:
    """What the envs look like after the last ``step`` / ``set_state``; world frame, SMPL-H order."""

    body_pos: torch.Tensor
    """(E, 52, 3) body (joint) positions."""
    body_quat: torch.Tensor
    """(E, 52, 4) body orientations, wxyz."""
    body_linvel: torch.Tensor
    """(E, 52, 3) linear velocity of each body origin."""
    body_angvel: torch.Tensor
    """(E, 52, 3) angular velocity of each body."""
    object_pos: torch.Tensor
    """(E, 3) object frame origin."""
    object_quat: torch.Tensor
    """(E, 4) object orientation, wxyz."""
    object_linvel: torch.Tensor
    """(E, 3) linear velocity of the object frame origin."""
    object_angvel: torch.Tensor
    """(E, 3) object angular velocity."""
    hinge_pos: torch.Tensor
    """(E, 51, 3) hinge angles of SMPL-H joints 1..51 (x, y, z)."""
    hinge_vel: torch.Tensor
    """(E, 51, 3) hinge angle rates."""
    hand_force: torch.Tensor
    """(E, 2) contact force magnitude on the left / right hand (N), from the last physics substep."""
    max_contact_force: torch.Tensor
    """(E,) largest contact force magnitude on any human body (N), from the last physics substep."""
    finite: torch.Tensor
    """(E,) bool; False once an env's state held NaN/Inf or exploding velocities (it then stays
    frozen until the caller sets a new state)."""


@runtime_checkable
class SimBackend(Protocol):
    """E parallel envs of one scene, stepped together with PD targets."""

    num_envs: int
    """E."""
    scene: Scene
    """The scene the envs simulate."""
    state_dim: int
    """Length of one state row."""

    def set_state(self, env_ids: np.ndarray, states: np.ndarray, contact_forces: bool = True) -> None:
        """Put ``states`` (n, state_dim) float64 into envs ``env_ids`` (n,); the frame follows.

        ``contact_forces=False`` may skip the contact solve: the frame then reports zero contact
        forces for those envs until their next step (positions and velocities stay current)."""

    def get_state(self, env_ids: np.ndarray | None = None) -> np.ndarray:
        """(n, state_dim) float64 copy of the states of ``env_ids`` (all envs when None)."""

    def step(self, targets: torch.Tensor | np.ndarray, env_ids: np.ndarray | None = None) -> None:
        """One control step (Table S.1: 2 substeps of 1/60 s) towards hinge targets (E, 153).

        ``env_ids`` (n,): step only these envs; the others keep their state (their frame rows
        describe it, their contact forces those of their last step). None: all envs."""

    def frame(self, env_ids: np.ndarray | None = None) -> SimFrame:
        """The current :class:`SimFrame` of all envs (cached until the next step / set_state), or of
        ``env_ids`` (n,) only, rows in that order."""

    def close(self) -> None:
        """Release worker threads and buffers."""
