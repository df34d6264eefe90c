"""TrackingEnv: E simulated humans + objects tracking one reference, forward or backward per env.

Contract (docs/architecture.md, task -> TrackingEnv): no auto reset; the caller (rl runner or the
recovery) picks start frames and states and calls :meth:`TrackingEnv.reset` for done envs. One step
advances every env one control step and one reference frame in its direction; rewards (S.2,
Eq. 1-15), terminations (S.6) and observations are pure functions of the simulated and reference
quantities (:mod:`repho.task.rewards`, :mod:`repho.task.terminations`, :mod:`repho.task.observations`).

Episode ends: ``terminated`` (no bootstrap) when an S.6 rule fires or the physics went non-finite;
``truncated`` (bootstrap) at the end of the reference or after ``max_episode_length`` steps
(Table S.3: 300). Non-finite envs are done, counted in :attr:`TrackingEnv.nonfinite_count`, and get
zero reward and zero observation (never NaN to PPO); with ``nonfinite_dir`` set, the state before
the failing step and its actions are saved there as a replayable ``.npz``.
"""

from __future__ import annotations

import contextlib
import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from repho.errors import RephoError
from repho.task.actions import ACTION_DIM, pd_targets
from repho.task.config import ActionConfig, TaskConfig
from repho.task import rewards as R
from repho.task import terminations as T
from repho.task.observations import PhysState, RefFrames, observation_dim, observe, phys_state_from_frame
from repho.task.reference import HAND_JOINTS, Reference
from repho.utils.atomic import atomic_path

BODY_HINGES = 63
"""Hinges of the 21 body joints (SMPL-H joints 1-21); the 90 after them move the 30 fingers. The
action dimension with ``task.action.fingers = reference``."""


def action_dim(action: ActionConfig) -> int:
    """The policy's action dimension: 153 hinges, or the 63 body hinges when the fingers follow the
    reference."""
    return BODY_HINGES if action.fingers == "reference" else ACTION_DIM


@dataclass(frozen=True)
class StepOut:
    """Result of one :meth:`TrackingEnv.step` for all E envs (torch, on the env's device)."""

    obs: torch.Tensor
    """(E, obs_dim) observation after the step (before any reset); zeros where non-finite."""
    reward: torch.Tensor
    """(E,) reward of the step; 0 where non-finite."""
    done: torch.Tensor
    """(E,) bool, terminated | truncated."""
    terminated: torch.Tensor
    """(E,) bool, an S.6 rule fired or the physics went non-finite (no bootstrap)."""
    truncated: torch.Tensor
    """(E,) bool, end of the reference or max episode length (bootstrap)."""
    info: dict[str, Any]
    """``frame (E,)`` reference frame reached; ``reward_terms`` {h, o, c, d, e, and the errors};
    ``termination`` {object, contact, root_height, joints, nonfinite, end, time_limit} -> (E,) bool;
    ``state (E, S)`` float64 numpy after the step; ``nonfinite (E,)``; ``hand_contact (E, 2)``,
    ``ref_contact (E, 2)``, ``hand_joints (E, 32, 3)`` (left then right hand)."""


class TrackingEnv:
    """Vectorised tracking env over a :class:`repho.sim.backend.SimBackend`."""

    def __init__(self, backend, reference: Reference, cfg: TaskConfig, nonfinite_dir: str | Path | None = None) -> None:
        """``backend``: a SimBackend whose scene was built from the reference's sequence."""
        self.backend = backend
        self.reference = reference
        self.cfg = cfg
        self.nonfinite_dir = None if nonfinite_dir is None else Path(nonfinite_dir)
        self.num_envs = int(backend.num_envs)
        self.obs_dim = observation_dim(cfg.observation)
        self.action_dim = action_dim(cfg.action)
        self.dt = 1.0 / reference.fps
        self.device = reference.device
        e = self.num_envs
        self.frame = torch.zeros(e, dtype=torch.long, device=self.device)
        self.direction = torch.ones(e, dtype=torch.long, device=self.device)
        self.episode_step = torch.zeros(e, dtype=torch.long, device=self.device)
        self.contact_counter = torch.zeros((e, 2), dtype=torch.long, device=self.device)
        self.prev_hinge_vel = torch.zeros((e, ACTION_DIM), device=self.device)
        self.prev_object_vel = torch.zeros((e, 3), device=self.device)
        self.nonfinite_count = 0
        self._state = np.asarray(backend.get_state(), dtype=np.float64)
        self._hand_idx = torch.as_tensor(HAND_JOINTS, device=self.device)
        self._offsets = torch.as_tensor(cfg.observation.future_offsets, device=self.device)

    # ----------------------------------------------------------------------------- reset
    def reset(self, env_ids, frames, states, direction) -> torch.Tensor:
        """Put envs ``env_ids (n,)`` at reference ``frames (n,)`` in simulator ``states (n, S)``.

        ``direction`` is +1 (forward) or -1 (backward), one int or (n,). Returns their (n, obs_dim)
        observations.
        """
        with _torch_threads(self.cfg.torch_threads, self.device):
            return self._reset(env_ids, frames, states, direction)

    def _reset(self, env_ids, frames, states, direction) -> torch.Tensor:
        ids = np.asarray(env_ids, dtype=np.int64).reshape(-1)
        states = np.asarray(states, dtype=np.float64)
        dirs = np.broadcast_to(np.asarray(direction, dtype=np.int64), ids.shape)
        if np.any((dirs != 1) & (dirs != -1)):
            raise RephoError(f"TrackingEnv.reset: direction: must be +1 or -1, got {sorted(set(dirs.tolist()))}")
        # no contact solve at a reset (a reset pose often penetrates, and its cold solve costs ~5x
        # the rest of the forward pass): an episode's first observation reads zero hand forces
        self.backend.set_state(ids, states, contact_forces=False)
        # a new array (never mutate one handed out in an earlier step's info["state"]); only the
        # reset rows change
        self._state = self._state.copy()
        self._state[ids] = self.backend.get_state(ids)
        t_ids = torch.as_tensor(ids, device=self.device)
        self.frame[t_ids] = torch.as_tensor(np.asarray(frames, dtype=np.int64), device=self.device)
        self.direction[t_ids] = torch.as_tensor(dirs.copy(), device=self.device)
        self.episode_step[t_ids] = 0
        self.contact_counter[t_ids] = 0
        # observe the reset envs only (resets happen every step; the others keep their observation)
        sub = self._sim_frame(ids)
        self.prev_hinge_vel[t_ids] = sub.hinge_vel.reshape(len(ids), -1)
        self.prev_object_vel[t_ids] = sub.object_linvel
        obs = observe(self._phys(sub), self._futures(t_ids), self.cfg.observation)
        return torch.nan_to_num(obs, nan=0.0, posinf=0.0, neginf=0.0)

    # ------------------------------------------------------------------------------ step
    def step(self, actions: torch.Tensor) -> StepOut:
        """Advance all envs one control step with ``actions (E, action_dim)`` (153, or 63 when the
        fingers follow the reference)."""
        with _torch_threads(self.cfg.torch_threads, self.device):
            return self._step(actions)

    def _step(self, actions: torch.Tensor) -> StepOut:
        # 1. actions -> PD targets, physics
        targets = self._pd_targets(actions)
        state_before, frame_before = self._state, self.frame
        self.backend.step(targets)
        self.frame = self.reference.clamp(self.frame + self.direction)
        self.episode_step += 1
        # 2. read the simulator, gather the reference at the reached frame
        sim = self._sim_frame()
        phys = self._phys(sim)
        ref = self.reference.frames(self.frame, self.direction)
        hand_contact = sim.hand_force > self.cfg.contact_force_threshold
        # 3. rewards (Eq. 1-15)
        terms = self._reward_terms(sim, phys, ref, hand_contact)
        reward = R.total_reward(terms, self.cfg.reward)
        # 4. terminations (S.6) and episode ends
        self.contact_counter = T.contact_loss_update(self.contact_counter, ref.contact, hand_contact)
        n_pts = self.cfg.termination.num_object_points
        rules = T.step_failures(
            phys.body_pos, ref.body_pos, self.reference.world_points(phys.object_pos, phys.object_rot, n_pts),
            self.reference.reference_points(self.frame, self.direction, n_pts),
            self.contact_counter, phys.body_pos[:, 0, 2], self.cfg.termination,
        )
        nonfinite = T.physics_failed(sim.finite, phys.body_linvel, phys.body_angvel,
                                     self.cfg.termination.max_body_speed)
        # 5. observations of the new state
        obs = observe(phys, self._futures(), self.cfg.observation)
        nonfinite = nonfinite | ~torch.isfinite(obs.sum(dim=-1) + reward)  # a NaN / Inf anywhere
        end = self.frame == torch.where(self.direction > 0, self.reference.num_frames - 1, 0)
        time_limit = self.episode_step >= self.cfg.termination.max_episode_length
        failed = torch.stack(list(rules.values())).any(dim=0)
        terminated = failed | nonfinite
        truncated = (end | time_limit) & ~terminated
        # 6. never pass non-finite numbers on; remember velocities for the next accelerations
        if nonfinite.any():
            self._on_nonfinite(nonfinite, state_before, frame_before, actions)
            obs = torch.where(nonfinite[:, None], torch.zeros_like(obs), obs)
            reward = torch.where(nonfinite, torch.zeros_like(reward), reward)
            terms = {k: torch.where(nonfinite, torch.zeros_like(v), v) for k, v in terms.items()}
        self.prev_hinge_vel = torch.nan_to_num(phys.hinge_vel.reshape(self.num_envs, -1))
        self.prev_object_vel = torch.nan_to_num(phys.object_linvel)
        self._state = np.asarray(self.backend.get_state(), dtype=np.float64)
        info = {
            "frame": self.frame.clone(),
            "reward_terms": terms,
            "termination": {**rules, "nonfinite": nonfinite, "end": end, "time_limit": time_limit},
            "state": self._state,
            "nonfinite": nonfinite,
            "hand_contact": hand_contact,
            "ref_contact": ref.contact,
            "hand_joints": phys.body_pos[:, self._hand_idx],
        }
        return StepOut(obs, reward, terminated | truncated, terminated, truncated, info)

    # --------------------------------------------------------------------------- helpers
    def _pd_targets(self, actions: torch.Tensor) -> torch.Tensor:
        """(E, action_dim) actions -> (E, 153) hinge PD targets (ActionConfig; float64 actions are
        mapped in float64, :func:`repho.task.actions.pd_targets`)."""
        actions = actions.to(self.device)
        if self.cfg.action.mode == "absolute" and self.action_dim == ACTION_DIM:
            return pd_targets(actions, None, self.cfg.action)
        nxt = self.reference.clamp(self.frame + self.direction)
        ref = self.reference.hinge_at(nxt, self.direction).reshape(self.num_envs, -1)
        return pd_targets(actions, ref, self.cfg.action)

    def _sim_frame(self, env_ids: np.ndarray | None = None):
        """The backend's SimFrame (of all envs, or of ``env_ids``) with every tensor on the
        reference's device (no-op when equal)."""
        frame = self.backend.frame(env_ids)
        if frame.body_pos.device == self.device:
            return frame
        moved = {f.name: getattr(frame, f.name).to(self.device) for f in dataclasses.fields(frame)}
        return type(frame)(**moved)

    def _phys(self, sim) -> PhysState:
        return phys_state_from_frame(sim, self.reference.field)

    def _futures(self, env_ids: torch.Tensor | None = None) -> list[RefFrames]:
        """Reference frames ``cfg.observation.future_offsets`` ahead, of all envs or of ``env_ids``."""
        frame, direction = (self.frame, self.direction) if env_ids is None else (self.frame[env_ids], self.direction[env_ids])
        return [self.reference.frames(frame + direction * int(k), direction) for k in self._offsets]

    def _reward_terms(self, sim, phys: PhysState, ref: RefFrames, hand_contact: torch.Tensor) -> dict[str, torch.Tensor]:
        rc = self.cfg.reward
        e_theta_h = R.body_rotation_error(phys.body_quat, ref.body_quat, rc.joint_reduction)
        e_p_h = R.body_position_error(phys.body_pos, ref.body_pos, rc.joint_reduction)
        e_theta_o, e_p_o, e_pdot_o = R.object_errors(phys.object_quat, ref.object_quat, phys.object_pos,
                                                     ref.object_pos, phys.object_linvel, ref.object_linvel)
        e_c = R.hand_contact_error(hand_contact, ref.contact)
        cp = self.reference.contact_points_at(self.frame, self.direction)
        paired = self.reference.paired_points(cp, phys.object_pos, phys.object_rot)
        e_cp = R.contact_point_error(phys.body_pos[:, self._hand_idx], paired, cp, ref.contact)
        e_d = R.proximity_error(phys.joint_object_distance, ref.distance, rc.joint_reduction)
        hinge_acc = (phys.hinge_vel.reshape(self.num_envs, -1) - self.prev_hinge_vel) / self.dt
        object_acc = (phys.object_linvel - self.prev_object_vel) / self.dt
        e_h_e, e_o_e, e_c_e = R.energy_errors(hinge_acc, object_acc, sim.max_contact_force)
        return {
            "h": R.human_reward(e_theta_h, e_p_h, rc),
            "o": R.object_reward(e_theta_o, e_p_o, e_pdot_o, rc),
            "c": R.contact_reward(e_c, e_cp, rc),
            "d": R.proximity_reward(e_d, rc),
            "e": R.energy_reward(e_h_e, e_o_e, e_c_e, rc),
            "E_theta_h": e_theta_h, "E_p_h": e_p_h, "E_theta_o": e_theta_o, "E_p_o": e_p_o,
            "E_pdot_o": e_pdot_o, "E_c": e_c, "E_cp": e_cp, "E_d": e_d,
            "E_h_e": e_h_e, "E_o_e": e_o_e, "E_c_e": e_c_e,
        }

    def _on_nonfinite(self, nonfinite: torch.Tensor, state_before: np.ndarray, frame_before: torch.Tensor,
                      actions: torch.Tensor) -> None:
        ids = torch.nonzero(nonfinite).flatten().cpu().numpy()
        self.nonfinite_count += int(ids.size)
        if self.nonfinite_dir is None:
            return
        self.nonfinite_dir.mkdir(parents=True, exist_ok=True)
        path = self.nonfinite_dir / f"nonfinite_{self.nonfinite_count:06d}.npz"
        with atomic_path(path) as tmp:
            with open(tmp, "wb") as fh:
                np.savez(
                    fh, env_ids=ids, state_before=state_before[ids],
                    actions=actions.detach().cpu().numpy()[ids],
                    frame=frame_before.cpu().numpy()[ids], direction=self.direction.cpu().numpy()[ids],
                )


@contextlib.contextmanager
def _torch_threads(threads: int, device: torch.device):
    """Run the body with ``threads`` torch intra-op threads on CPU (0: unchanged), then restore."""
    if threads <= 0 or device.type != "cpu":
        yield
        return
    before = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        yield
    finally:
        torch.set_num_threads(before)
