"""The CPU backend: native MuJoCo, E envs stepped on C worker threads (``mujoco.batch``).

``mujoco.batch.Batch`` (MuJoCo >= 4) keeps each env's state in a row (``mjSTATE_INTEGRATION``)
and steps the envs on ``num_threads`` C threads. With ``SimConfig.persistent`` (the default) it
keeps one ``MjData`` per env, so the position and velocity stages computed for the frame after a
control step are reused by the next physics step instead of being computed again; otherwise one
``MjData`` per thread is shared by its envs. Both give bit-identical states (tested). Which is
faster depends on the CPU's caches: on an AMD EPYC 2-core machine, persistent gave 3-12 % more
physics steps per second in the stepping loop (64 and 256 envs, 1 and 2 threads, 2026-12-17); on
an Intel Xeon 2-core machine earlier, per-thread data was 2-10 % faster (cache misses).

It is the batched counterpart of ``mujoco.rollout`` with two things rollout lacks and this backend
needs (``bench/sim_engines.py``):

- its state rows include the solver warmstart, so ``set_state(get_state())`` followed by steps
  reproduces an uninterrupted run bit-exactly (``mujoco.rollout`` restarts each call from a cold
  warmstart: ~1e-6 drift per restart);
- ``step(stage=mjSTAGE_VEL)`` recomputes positions, velocities and their sensors at the new state
  (a few % of a step), while rollout's sensordata lags one substep behind its returned state.

Contact sensors (hand forces, max contact force) are acceleration-stage quantities: they are the
forces of the last physics substep, i.e. the forces that produced the new state.

Envs that turn non-finite (NaN/Inf) or explode (|qvel| > ``SimConfig.max_abs_qvel``) are flagged in
``SimFrame.finite`` and are no longer stepped, so they neither crash nor slow the batch; MuJoCo's
automatic reset on bad accelerations is disabled so that divergence shows instead of silently
restarting the env from the model's default pose.
"""

from __future__ import annotations

import copy
import os
from typing import TYPE_CHECKING

import mujoco
import numpy as np
import torch
from mujoco import batch as mj_batch

from repho.errors import RephoError
from repho.sim.backend import SimFrame
from repho.sim.config import SimConfig
from repho.sim.sensors import SensorLayout
from repho.sim.state import STATE_SPEC, StateLayout

if TYPE_CHECKING:
    from repho.assets.scene import Scene

ROW_SPEC = int(mujoco.mjtState.mjSTATE_INTEGRATION)
"""The ``mjtState`` bits of a ``mujoco.batch`` state row."""

NUM_ACTUATORS = 153
"""51 joints x 3 hinges, SMPL-H joint 1..51 x (x, y, z) (docs/architecture.md, Actuators)."""


def state_row_index(model: mujoco.MjModel) -> np.ndarray:
    """Indices, in a batch state row (:data:`ROW_SPEC`), of the entries of a :data:`STATE_SPEC` vector."""
    idx: list[np.ndarray] = []
    row_offset = 0
    for b in range(int(mujoco.mjtState.mjNSTATE)):
        flag = 1 << b
        size = mujoco.mj_stateSize(model, flag)
        if STATE_SPEC & flag:
            if not ROW_SPEC & flag:
                raise ValueError(f"state component {flag} is not part of a batch row")
            idx.append(np.arange(row_offset, row_offset + size))
        if ROW_SPEC & flag:
            row_offset += size
    return np.concatenate(idx)


def check_actuators(scene: Scene) -> None:
    """The scene must have 153 actuators, actuator i driving hinge ``hinge_qpos.flat[i]``."""
    model = scene.model
    if model.nu != NUM_ACTUATORS:
        raise RephoError(f"scene: actuators: {model.nu} found, expected {NUM_ACTUATORS} (51 joints x 3 hinges)")
    joints = model.actuator_trnid[:, 0]
    driven = model.jnt_qposadr[joints]
    want = np.asarray(scene.hinge_qpos).reshape(-1)
    bad = np.flatnonzero(driven != want)
    if bad.size:
        i = int(bad[0])
        raise RephoError(f"scene: actuator {i}: drives qpos {int(driven[i])}, expected hinge qpos {int(want[i])}")


class MujocoCPUBackend:
    """:class:`repho.sim.backend.SimBackend` on native MuJoCo (CPU threads)."""

    def __init__(self, scene: Scene, num_envs: int, cfg: SimConfig) -> None:
        if num_envs < 1:
            raise RephoError(f"num_envs: must be >= 1, got {num_envs}")
        check_actuators(scene)
        self.scene = scene
        self.num_envs = int(num_envs)
        self.cfg = cfg
        self.model = copy.deepcopy(scene.model)
        self.model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)
        self.layout = StateLayout.from_scene(scene)
        self.state_dim = self.layout.state_dim
        self.sensors = SensorLayout.from_model(self.model)
        self.device = torch.device("cpu")
        threads = cfg.num_threads if cfg.num_threads > 0 else (os.cpu_count() or 1)
        self._batch = mj_batch.Batch(self.model, self.num_envs, nthread=threads, persistent=cfg.persistent)
        if self._batch.nstate != mujoco.mj_stateSize(self.model, ROW_SPEC):
            raise RuntimeError("mujoco.batch state rows are not mjSTATE_INTEGRATION rows")
        self._row_idx = state_row_index(self.model)
        self._rows = self._batch.state
        self._ctrl = self._batch.bind("ctrl")
        self._sensordata = self._batch.bind("sensordata")
        self._qpos_cols = _as_slice(self._row_idx[self.layout.qpos])
        self._qvel_cols = _as_slice(self._row_idx[self.layout.qvel])
        self._hinge_cols = self._qpos_cols.start + self.layout.hinge_qpos.reshape(-1)
        self._frame_idx, self._frame_parts = _frame_gather(self.sensors)
        self._finite = np.ones(self.num_envs, dtype=bool)
        self._forces_valid = np.ones(self.num_envs, dtype=bool)
        self._frame: SimFrame | None = None
        self._batch.reset()

    # --- state -------------------------------------------------------------------------------

    def get_state(self, env_ids: np.ndarray | None = None) -> np.ndarray:
        """(n, state_dim) float64 copy of the states of ``env_ids`` (all envs when None)."""
        rows = self._rows if env_ids is None else self._rows[np.asarray(env_ids, dtype=np.int64)]
        return rows[:, self._row_idx].copy()

    def set_state(self, env_ids: np.ndarray, states: np.ndarray, contact_forces: bool = True) -> None:
        """Put ``states`` (n, state_dim) into envs ``env_ids`` (n,) and recompute their frame.

        The controls of those envs are set to their current hinge angles. With ``contact_forces``
        the full forward dynamics runs, so the contact forces reported before the next step are
        those of holding the pose. Without, only the position and velocity stages run (a reset
        state often penetrates, and its cold constraint solve costs ~5x the rest, measured in
        docs/learning.md): positions and velocities are current, and the frame reports zero
        contact forces for those envs until their next step.
        """
        ids = np.asarray(env_ids, dtype=np.int64).reshape(-1)
        states = np.asarray(states, dtype=np.float64)
        if states.shape != (ids.size, self.state_dim):
            raise ValueError(f"states: shape {states.shape}, expected ({ids.size}, {self.state_dim})")
        if ids.size == 0:
            return
        self._rows[np.ix_(ids, self._row_idx)] = states
        self._ctrl[ids] = self._rows[np.ix_(ids, self._hinge_cols)]
        self._finite[ids] = self._healthy(ids)
        self._forces_valid[ids] = contact_forces
        live = ids[self._finite[ids]]
        if live.size:
            stage = mujoco.mjtStage.mjSTAGE_ACC if contact_forces else mujoco.mjtStage.mjSTAGE_VEL
            self._run(lambda sel: self._batch.forward(sel, stage=int(stage)), np.sort(live))
        self._frame = None

    # --- stepping ----------------------------------------------------------------------------

    def step(self, targets: torch.Tensor | np.ndarray, env_ids: np.ndarray | None = None) -> None:
        """One control step: ``SimConfig.substeps`` physics steps with PD targets (E, 153), of all
        envs or of ``env_ids`` only (the others keep their state; a step depends only on the env's own
        state row, so a stepped env's result does not depend on which others were stepped)."""
        if isinstance(targets, torch.Tensor):
            targets = targets.detach().cpu().numpy()  # a view; the copy into ctrl casts to float64
        targets = np.asarray(targets)
        if targets.shape != (self.num_envs, NUM_ACTUATORS):
            raise ValueError(f"targets: shape {targets.shape}, expected ({self.num_envs}, {NUM_ACTUATORS})")
        ids = slice(None) if env_ids is None else np.unique(np.asarray(env_ids, dtype=np.int64).reshape(-1))
        self._ctrl[ids] = targets[ids]
        live = np.flatnonzero(self._finite) if env_ids is None else ids[self._finite[ids]]
        if live.size:
            stage = int(mujoco.mjtStage.mjSTAGE_VEL)
            sel = None if live.size == self.num_envs else live
            self._run(lambda s: self._batch.step(s, nstep=self.cfg.substeps, stage=stage), sel)
            self._finite[live] &= self._healthy(live)
        self._forces_valid[ids] = True
        self._frame = None

    def _run(self, call, ids: np.ndarray | None) -> None:
        """Run a batch call; envs where MuJoCo raised an error are flagged non-finite."""
        try:
            call(ids)
        except mj_batch.SimulationError as exc:
            self._finite[np.asarray(exc.ids, dtype=np.int64)] = False

    def _healthy(self, ids: np.ndarray) -> np.ndarray:
        """(n,) bool: qpos and qvel finite and every |qvel| below the explosion threshold."""
        rows = self._rows if ids.size == self.num_envs else self._rows[ids]
        qpos = rows[:, self._qpos_cols]
        qvel = rows[:, self._qvel_cols]
        finite = np.isfinite(qpos).all(axis=1) & np.isfinite(qvel).all(axis=1)
        with np.errstate(invalid="ignore"):
            return finite & (np.abs(qvel) <= self.cfg.max_abs_qvel).all(axis=1)

    # --- observation -------------------------------------------------------------------------

    def frame(self, env_ids: np.ndarray | None = None) -> SimFrame:
        """The :class:`SimFrame` of the current states of all envs (cached until the next step /
        set_state), or of ``env_ids`` only (rows in that order; not cached)."""
        if env_ids is not None:
            return self._build_frame(np.asarray(env_ids, dtype=np.int64).reshape(-1))
        if self._frame is None:
            self._frame = self._build_frame(None)
        return self._frame

    def _build_frame(self, ids: np.ndarray | None) -> SimFrame:
        lay = self.layout
        rows = self._rows if ids is None else self._rows[ids]
        sensordata = self._sensordata if ids is None else self._sensordata[ids]
        finite = self._finite if ids is None else self._finite[ids]
        forces_valid = self._forces_valid if ids is None else self._forces_valid[ids]
        e = rows.shape[0]
        qpos = rows[:, self._qpos_cols]
        qvel = rows[:, self._qvel_cols]
        o, od = lay.object_qpos, lay.object_dof
        sensed = sensordata[:, self._frame_idx].astype(np.float32)
        part = {name: sensed[:, a:b] for name, (a, b) in self._frame_parts.items()}
        obj_quat = qpos[:, o + 3 : o + 7]
        with np.errstate(invalid="ignore", over="ignore"):
            obj_quat = obj_quat / np.linalg.norm(obj_quat, axis=1, keepdims=True)
            obj_angvel = _rotate(obj_quat, qvel[:, od + 3 : od + 6])
            hand = np.linalg.norm(part["hand_force"].reshape(e, 2, 3), axis=-1)
            max_contact = np.linalg.norm(part["max_contact"], axis=-1)
        if not forces_valid.all():
            hand[~forces_valid] = 0.0
            max_contact[~forces_valid] = 0.0

        def t(x: np.ndarray) -> torch.Tensor:
            return torch.from_numpy(np.ascontiguousarray(x, dtype=np.float32))

        return SimFrame(
            body_pos=t(part["body_pos"].reshape(e, 52, 3)),
            body_quat=t(part["body_quat"].reshape(e, 52, 4)),
            body_linvel=t(part["body_linvel"].reshape(e, 52, 3)),
            body_angvel=t(part["body_angvel"].reshape(e, 52, 3)),
            object_pos=t(qpos[:, o : o + 3]),
            object_quat=t(obj_quat),
            object_linvel=t(qvel[:, od : od + 3]),
            object_angvel=t(obj_angvel),
            hinge_pos=t(qpos[:, lay.hinge_qpos]),
            hinge_vel=t(qvel[:, lay.hinge_dof]),
            hand_force=t(hand),
            max_contact_force=t(max_contact),
            finite=torch.from_numpy(finite.copy()),
        )

    def close(self) -> None:
        """Stop the worker threads (the backend is unusable afterwards)."""
        self._batch = None
        self._rows = self._ctrl = self._sensordata = None


def _as_slice(idx: np.ndarray) -> slice:
    """A contiguous increasing index array as a slice (rows are then sliced, not gathered)."""
    if idx.size == 0 or not np.array_equal(idx, np.arange(idx[0], idx[0] + idx.size)):
        raise ValueError("expected a contiguous index range")
    return slice(int(idx[0]), int(idx[0]) + idx.size)


def _frame_gather(sensors: SensorLayout) -> tuple[np.ndarray, dict[str, tuple[int, int]]]:
    """One sensordata gather index for all frame quantities, and each quantity's column range in it."""
    names = ("body_pos", "body_quat", "body_linvel", "body_angvel", "hand_force", "max_contact")
    parts, idx, start = {}, [], 0
    for name in names:
        flat = getattr(sensors, name).reshape(-1)
        parts[name] = (start, start + flat.size)
        idx.append(flat)
        start += flat.size
    return np.concatenate(idx), parts


def _rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(n, 4) unit wxyz quaternions rotate (n, 3) vectors: ``v + 2 w (u x v) + 2 u x (u x v)``."""
    w, u = q[:, :1], q[:, 1:]
    uv = np.cross(u, v)
    return v + 2.0 * w * uv + 2.0 * np.cross(u, uv)
