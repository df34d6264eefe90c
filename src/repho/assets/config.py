"""Configuration of the simulated scene: humanoid, object, ground and the Table S.1 physics values.

Every Table S.1 row lands in one field here; :mod:`repho.assets.scene` says, row by row, how the
value is written into MuJoCo. Defaults are the paper's values (``paper`` preset) except where a
field says otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class PDGains:
    """Proportional and derivative gain of the ``<position>`` actuators of one joint group."""

    kp: float
    """Stiffness, N m / rad (MuJoCo ``<position kp>``)."""
    kv: float
    """Damping, N m s / rad (MuJoCo ``<position kv>``; integrated implicitly by ``implicitfast``)."""


@dataclass(frozen=True)
class JointGains:
    """PD gains per joint group, the IsaacGym-lineage values (InterMimic/PHC humanoid files)."""

    legs: PDGains = PDGains(800.0, 80.0)
    """Hips, knees, ankles."""
    toes: PDGains = PDGains(500.0, 50.0)
    """Toes (the source humanoids give them 500/50)."""
    spine: PDGains = PDGains(1000.0, 100.0)
    """Torso (spine1), spine (spine2), chest (spine3)."""
    neck: PDGains = PDGains(500.0, 50.0)
    """Neck and head."""
    arms: PDGains = PDGains(500.0, 50.0)
    """Collars (thorax), shoulders, elbows."""
    wrists: PDGains = PDGains(300.0, 30.0)
    """Wrists."""
    fingers: PDGains = PDGains(100.0, 10.0)
    """All 30 finger joints."""


@dataclass(frozen=True)
class SegmentDensities:
    """Density of the humanoid's collision geoms per segment group, kg/m^3.

    The geoms are simple capsules, boxes and spheres that leave out soft tissue, so their volume is
    smaller than a real body's; densities above water compensate, as in the source humanoids
    (InterMimic's omomo humanoid uses 1000-4630). These values give the default skeleton 70.3 kg
    distributed like de Leva's (1996) male segment fractions (theirs in brackets): trunk with
    pelvis and collars 42.7 % (43.5), thigh 14.0 % (14.2), shank 5.0 % (4.3), foot 1.4 % (1.4),
    head with neck 7.4 % (6.9), upper arm 3.0 % (2.7), forearm 1.5 % (1.6), hand 0.6 % (0.6).
    """

    pelvis: float = 2750.0
    """Pelvis sphere."""
    trunk: float = 1650.0
    """Torso, spine, chest capsules."""
    thighs: float = 2600.0
    """Upper legs."""
    shanks: float = 1000.0
    """Lower legs."""
    feet: float = 1300.0
    """Foot and toe boxes."""
    head: float = 1000.0
    """Neck capsule and head sphere."""
    arms: float = 1000.0
    """Collars, upper arms, forearms."""
    hands: float = 1000.0
    """Palm boxes and finger capsules."""


@dataclass(frozen=True)
class CoacdConfig:
    """Parameters of the CoACD convex decomposition of object meshes (``coacd.run_coacd``).

    Measured on this project's 2-core machine (one OpenMP thread, other jobs running) for the InterAct
    meshes: with these defaults largebox 23.6 s (17 hulls), largetable 12.4 s (8), woodchair 43.4 s
    (32); with preprocess_resolution 20, resolution 500, mcts_iterations 20: 20.0 s (13), 6.2 s (8),
    21.1 s (44). Each mesh is decomposed once and then read from the hull cache (~0.05 s).
    """

    max_convex_hulls: int = 64
    """Table S.1 "Object max convex hulls" = 64 (CoACD ``max_convex_hull``)."""
    threshold: float = 0.05
    """Concavity threshold in [0.01, 1]; lower = more, finer hulls (CoACD default 0.05)."""
    preprocess_resolution: int = 30
    """Voxel resolution of CoACD's manifold pre-processing (CoACD default 50; 30 is faster)."""
    resolution: int = 1000
    """Surface samples per hull for the concavity measure (CoACD default 2000; halved for speed)."""
    mcts_iterations: int = 60
    """Monte-Carlo tree search iterations per cut (CoACD default 150; reduced for speed)."""
    seed: int = 0
    """Random seed, so a mesh always gives the same hulls."""


@dataclass(frozen=True)
class SceneConfig:
    """How a HOISequence becomes a MuJoCo scene (humanoid + object + ground), Table S.1 included."""

    timestep: float = 1.0 / 60.0
    """MuJoCo ``<option timestep>``, seconds. Table S.1 "Sim dt" = 1/60 s with 2 substeps, i.e.
    PhysX steps at 1/120 s (:meth:`paper`); the default 1/60 s is the ``cpu`` preset's (:meth:`cpu`).
    The control step (1/30 s) is ``SimConfig`` substeps x timestep in :mod:`repho.sim`."""
    integrator: str = "implicitfast"
    """MuJoCo integrator. ``implicitfast`` integrates actuator damping (kv) implicitly; with
    ``Euler`` the light finger and wrist bodies blow up within a few steps at dt = 1/60."""
    solver_iterations: int = 4
    """Table S.1 "Number of pos iterations" = 4 (MuJoCo ``<option iterations>`` of the Newton
    solver, which usually converges in 2-4 iterations)."""
    rest_offset: float = 0.0
    """Table S.1 "Rest offset" = 0 m: rest distance of human and ground geoms (MuJoCo ``margin``).
    Table S.1's "Contact offset" (0.02 m, PhysX's early-detection distance) has no MuJoCo
    counterpart: see :mod:`repho.assets.scene`."""
    object_rest_offset: float = 0.015
    """Table S.1 "Object contact rest offset" = 0.015 m: contacts with the object settle at this
    separation (MuJoCo ``margin`` of the object geoms)."""
    friction: float = 0.9
    """Table S.1 "Object & ground friction" = 0.9 (sliding friction of every geom)."""
    ground_restitution: float = 0.7
    """Table S.1 "Ground restitution" = 0.7 (mapped to the ground's solref damping ratio)."""
    object_restitution: float = 0.1
    """Table S.1 "Object contact restitution" = 0.1 (mapped to the object's solref damping ratio)."""
    min_damping_ratio: float = 0.6
    """Lower bound on the solref damping ratio of the object's contacts. Below it a box resting on
    the ground hops in a limit cycle at dt = 1/60 (measured: 3 mm at 0.5 and 0.3, none at 0.6), so
    the Table S.1 restitutions (object-ground 0.4 -> 0.28, object 0.1 -> 0.59) are raised to 0.6;
    a 0.5 m drop then rebounds with e = 0.22 instead of 0.4."""
    object_contact_stiffness: float = 30000.0
    """Table S.1 "Object contact stiffness" = 30000 N/m (mapped to the object's solref time
    constant with the object's mass)."""
    object_density: float = 500.0
    """Table S.1 "Object density" = 500 kg/m^3."""
    coacd: CoacdConfig = field(default_factory=CoacdConfig)
    """Convex decomposition of non-convex object meshes (Table S.1 max hulls = 64)."""
    hull_cache_dir: str | None = None
    """Folder of cached hull meshes; None = ``$REPHO_CACHE/hulls`` if REPHO_CACHE is set, else
    ``~/.cache/repho/hulls``."""
    gains: JointGains = field(default_factory=JointGains)
    """PD gains of the 153 ``<position>`` actuators per joint group."""
    armature: float = 0.02
    """Rotor inertia added to every hinge, kg m^2 (the source humanoids' value); it keeps the
    light finger joints stable."""
    body_range_deg: float = 720.0
    """Hinge limit of body joints, +-degrees; also the actuators' ctrlrange. The source humanoids use
    +-180 (practically free: the tracked reference decides the pose, not the model), but the hinge
    angles that follow a motion continuously through the intrinsic-XYZ singularity leave +-pi: on
    7 of the 48 shared InterAct clips wrists and elbows reach up to 6.73 rad
    (OMOMO_retarget/sub2_woodchair_002), and wrapping them would make a PD target jump by 2 pi.
    +-720 keeps the joints free without clipping those targets."""
    finger_range_deg: float = 90.0
    """Hinge limit of finger joints, +-degrees: wide enough for every finger pose in the data
    (the source humanoid's tighter, hand-specific limits would clip references)."""
    densities: SegmentDensities = field(default_factory=SegmentDensities)
    """Humanoid geom densities per segment group (masses are density x geom volume)."""
    self_collision: bool = True
    """Human bodies collide with each other, except parent-child pairs (MuJoCo's default filter,
    the same rule as PhysX articulations in the IsaacGym lineage) and pairs whose geoms already
    overlap in the rest pose (they could never separate)."""
    finger_palm_collision: bool = True
    """A finger's segments collide with their own palm (the wrist body's palm box). The palm box
    spans the wrist and the four finger bases (:mod:`repho.assets.humanoid_geoms`), so a thumb or
    little finger bent as the data bends it lies inside the box (on the reference poses of the
    built-in example up to 6 mm, of sub8_largebox_000 11 mm, of sub2_largetable_000 9 mm), and the
    contact pushes each hand's fingers with 100-130 N while the PD holds them there (the example's
    squat). Turning it off removes those forces, but on the built-in example it made the sampling
    tracker lose the walk-in (seeds 0 and 1, frames 0-95: 94 / 85 frames, MPJPE 21.4 / 15.1 cm, 10
    backtracks each, against 97 frames, 6.8 / 7.2 cm and none with it on; 2026-12-18, docs/tracking.md), so it stays
    on. Only with ``self_collision``."""
    body_frame_sensors: bool = True
    """Add framepos / framequat / framelinvel / frameangvel sensors for the 52 bodies and the
    object, so ``mujoco.rollout`` (which returns only state and sensordata) yields them."""
    max_contact_sensor: bool = True
    """Add a ``contact`` sensor (reduce = maxforce) over the humanoid subtree: the largest contact
    force on any human body."""

    @classmethod
    def paper(cls) -> SceneConfig:
        """Table S.1 as PhysX ran it: each 1/60 s sim step split into 2 substeps, i.e. a 1/120 s
        physics step (with :meth:`repho.sim.config.SimConfig.paper`'s 4 steps per control step)."""
        return cls(timestep=1.0 / 120.0)

    @classmethod
    def cpu(cls) -> SceneConfig:
        """A 1/60 s physics step: half the physics cost of :meth:`paper` for the same control rate.
        Measured cost: the PD replay (no policy) of OMOMO_retarget sub8_largebox_000 /
        sub2_largetable_000 / sub2_woodchair_000 stays upright 26 / 20 / 24 frames at 1/60 s and
        39 / 42 / 36 at 1/120 s (the built-in example 25 vs 24)."""
        return cls()
