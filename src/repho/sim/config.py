"""Configuration of the simulator backend and of offscreen rendering."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class SimConfig:
    """How the batched simulator steps (the MuJoCo values of Table S.1 live in ``SceneConfig``)."""

    backend: str = "mujoco_cpu"
    """Which :class:`repho.sim.backend.SimBackend` :func:`repho.sim.factory.make_backend` builds;
    ``mujoco_cpu`` (native MuJoCo on CPU threads) is the one implemented."""
    substeps: int = 2
    """Physics steps (of the scene's timestep) per control step; substeps x timestep must be Table
    S.1 "Control dt" = 1/30 s: 2 x 1/60 s (``cpu``, the default) or 4 x 1/120 s (``paper``: PhysX's
    real step, Table S.1 "Sim dt" 1/60 s split into "Number of substeps" 2)."""
    num_threads: int = 0
    """Worker threads of the batch (one per core is fastest); 0 = all CPU cores."""
    persistent: bool = True
    """Keep one ``MjData`` per env (``mujoco.batch`` persistent mode) instead of one per thread.
    Persistent, the position and velocity stages computed for the observation after each control
    step are reused by the next physics step instead of being computed twice. Bit-identical states
    either way; which is faster depends on the CPU's caches (see ``repho.sim.mujoco_cpu``). Memory:
    each env's ``MjData`` reserves the model's arena (23 MB for the example scene) and touches a
    part of it: 1024 envs added ~0.8 GB resident (measured 2026-12-17)."""
    max_abs_qvel: float = 1000.0
    """An env whose |qvel| entry exceeds this (m/s or rad/s) counts as exploded (``finite`` False).
    A person's joints stay below ~50 rad/s; the margin keeps hard impacts from being flagged."""

    @classmethod
    def paper(cls) -> SimConfig:
        """4 physics steps of 1/120 s per 1/30 s control step (with ``SceneConfig.paper``)."""
        return cls(substeps=4)

    @classmethod
    def cpu(cls) -> SimConfig:
        """2 physics steps of 1/60 s per control step (with ``SceneConfig.cpu``)."""
        return cls()


@dataclass(frozen=True)
class RenderConfig:
    """Offscreen rendering (``mujoco.Renderer``; needs ``MUJOCO_GL=egl`` or ``osmesa`` headless)."""

    width: int = 480
    """Width of one panel, pixels."""
    height: int = 480
    """Height of one panel, pixels."""
    distance: float = 3.5
    """Camera distance from the tracked point, metres."""
    azimuth: float = 135.0
    """Camera azimuth, degrees (MuJoCo free camera convention)."""
    elevation: float = -25.0
    """Camera elevation, degrees (negative looks down)."""
    lookat_height: float = 0.9
    """Height of the point the camera looks at; its x, y follow the reference pelvis."""
    label_panels: bool = True
    """Write each panel's label (e.g. "reference", "simulation") into its top-left corner."""
    shadows: bool = False
    """Render shadows. Off by default: with software OpenGL (Mesa llvmpipe, a headless machine)
    shadows and reflections cost ~6x (measured 0.43 s vs 0.06 s per 480x480 panel)."""
    reflections: bool = False
    """Render floor reflections (same cost note as ``shadows``)."""
    multisamples: int = 0
    """Anti-aliasing samples of the offscreen buffer (MuJoCo ``offsamples``; 0 = none, fastest)."""
