"""Build the configured simulator backend, so callers never name an implementation."""

from __future__ import annotations

from typing import TYPE_CHECKING

from repho.errors import RephoError
from repho.sim.backend import SimBackend
from repho.sim.config import SimConfig

if TYPE_CHECKING:
    from repho.assets.scene import Scene

BACKENDS = ("mujoco_cpu",)
"""Names accepted by ``SimConfig.backend``."""


def make_backend(scene: Scene, num_envs: int, cfg: SimConfig) -> SimBackend:
    """The ``cfg.backend`` implementation of :class:`SimBackend` with ``num_envs`` envs of ``scene``."""
    if cfg.backend == "mujoco_cpu":
        from repho.sim.mujoco_cpu import MujocoCPUBackend

        return MujocoCPUBackend(scene, num_envs, cfg)
    raise RephoError(f"sim.backend: unknown backend {cfg.backend!r}; known: {', '.join(BACKENDS)}")
