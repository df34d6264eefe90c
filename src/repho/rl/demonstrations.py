"""Demonstrations from the sampling tracker: (observation, action) pairs a policy can be cloned from.

The sampling tracker (:mod:`repho.control`) gives the PD targets of every control step and the
states they produced. :func:`actions_for_targets` turns each target into the action of the env's
action mode (:func:`repho.task.actions.pd_targets` inverted), and :func:`replay_demonstration`
steps a 1-env :class:`repho.task.env.TrackingEnv` with those actions from the tracked start state,
keeping the observation before each step and the env's reward of it.

Exactness: actions are float64 and the env maps float64 actions in float64, so an action whose
target it reproduces exactly (``ActionFit.exact``) gives the tracker's step bit-exactly; the
replayed states then equal the tracked ones (tested). An action beyond ``ActionConfig.clip`` is
clipped by the env and cannot reproduce its target (``ActionFit.clipped``). A float32 action (what
a policy outputs) misses its target by up to half a float32 ulp.

The observation of a pair is the one the env gives on arriving at the state (what a policy acting
in closed loop sees), not that of a reset at it: a reset skips the contact solve, so its
observation reads zero hand forces. Given the tracked states, the replay is put back on them
where it left them by more than :data:`RESYNC_TOLERANCE` (after a clipped action): the env is
reset to the tracked state, and that one pair has the reset observation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from repho.task.actions import ACTION_DIM, pd_targets
from repho.task.config import ActionConfig

NUDGE_ULPS = 4
"""Float64 ulps an action is moved each way to find one whose target equals the wanted one."""

RESYNC_TOLERANCE = 1e-6
"""Largest |replayed - tracked| state entry a replay carries on from; beyond it the env is reset to
the tracked state. Scale-pi rounding (one ulp per target) left 4e-11 after 39 steps; a clipped
action leaves far more."""


@dataclass(frozen=True, eq=False)
class ActionFit:
    """Actions for given PD targets, and how well they reproduce them."""

    actions: np.ndarray
    """(n, A) float64 actions (A = 153, or 63 when the fingers follow the reference)."""
    clipped: np.ndarray
    """(n, A) bool, |action| > ``ActionConfig.clip``: the env clips it, its target is not reached."""
    exact: np.ndarray
    """(n,) bool, the env's float64 mapping of the step's actions gives all 153 targets exactly."""
    max_error: float
    """Largest |env target - wanted target| in radians over all steps and hinges."""


def actions_for_targets(targets: np.ndarray, next_hinges: torch.Tensor, cfg: ActionConfig,
                        action_dim: int) -> ActionFit:
    """Actions whose PD targets (:func:`repho.task.actions.pd_targets`, float64) are ``targets``.

    Args:
        targets: (n, 153) float64 wanted PD targets.
        next_hinges: (n, 153) reference hinge angles of the frame each step reaches
            (:func:`reached_hinges`; float32 as the env keeps them).
        cfg: the env's action mapping.
        action_dim: 153, or 63 (the 90 finger targets are then the reference's; a wanted finger
            target that differs is not reproduced, ``exact`` says so).

    ``absolute``: a = target / scale; ``relative``: a = (target - next reference) / scale, over the
    first ``action_dim`` hinges. Where floating-point rounding makes the env's target differ from
    the wanted one, the action is moved by up to :data:`NUDGE_ULPS` float64 ulps each way to one
    that gives it exactly.
    """
    want = torch.as_tensor(np.asarray(targets, dtype=np.float64))
    if want.ndim != 2 or want.shape[1] != ACTION_DIM or tuple(next_hinges.shape) != tuple(want.shape):
        raise ValueError(f"targets {tuple(want.shape)} and next_hinges {tuple(next_hinges.shape)}: need (n, 153) both")
    ref = next_hinges.to(torch.float64)
    raw = want[:, :action_dim] - (ref[:, :action_dim] if cfg.mode == "relative" else 0.0)
    actions = raw / cfg.scale
    got = pd_targets(actions, next_hinges, cfg)
    for step in range(1, NUDGE_ULPS + 1):
        wrong = got[:, :action_dim] != want[:, :action_dim]
        if not bool(wrong.any()):
            break
        for toward in (float("inf"), float("-inf")):
            candidate = actions
            for _ in range(step):
                candidate = torch.nextafter(candidate, torch.full_like(candidate, toward))
            trial = pd_targets(candidate, next_hinges, cfg)
            fixed = wrong & (trial[:, :action_dim] == want[:, :action_dim])
            actions = torch.where(fixed, candidate, actions)
            got = torch.where(torch.nn.functional.pad(fixed, (0, ACTION_DIM - action_dim)), trial, got)
            wrong = wrong & ~fixed
    return ActionFit(
        actions=actions.numpy(),
        clipped=(actions.abs() > cfg.clip).numpy(),
        exact=(got == want).all(dim=1).numpy(),
        max_error=float((got - want).abs().max()) if want.numel() else 0.0,
    )


@dataclass(frozen=True, eq=False)
class Demonstration:
    """One replayed tracker trajectory of n states: n - 1 (observation, action) pairs."""

    obs: np.ndarray
    """(n - 1, obs_dim) float32 observation before each step (the reset observation first)."""
    actions: np.ndarray
    """(n - 1, A) float64 action of each step."""
    rewards: np.ndarray
    """(n - 1,) float64 env reward of each step (Eq. 1-15)."""
    frames: np.ndarray
    """(n,) reference frame of each state (decreasing for backward)."""
    states: np.ndarray
    """(n, S) float64 states of the replay, the start state first."""
    direction: int
    """+1 forward, -1 backward."""
    terminated: np.ndarray
    """(n - 1,) bool, the env's S.6 rules (or non-finite physics) ended the episode at that step."""
    resynced: np.ndarray
    """(n - 1,) bool, the step left the tracked state (beyond :data:`RESYNC_TOLERANCE`) and the env
    was reset to it; the next pair's observation is a reset observation."""

    @property
    def num_pairs(self) -> int:
        """n - 1."""
        return int(self.actions.shape[0])


def reached_hinges(env, reached: np.ndarray, direction: int) -> torch.Tensor:
    """(n, 153) reference hinges at the frames ``reached (n,)`` that steps reach (the env's relative
    targets are these plus scale x action); a trajectory's steps from ``frames[:-1]`` reach ``frames[1:]``."""
    f = torch.as_tensor(np.asarray(reached, dtype=np.int64), device=env.device)
    d = torch.full_like(f, int(direction))
    return env.reference.hinge_at(f, d).reshape(len(f), -1).cpu()


def replay_demonstration(env, start_state: np.ndarray, frames: np.ndarray, direction: int, actions: np.ndarray,
                         tracked: np.ndarray | None = None) -> Demonstration:
    """Step env 0 of a 1-env :class:`repho.task.env.TrackingEnv` with ``actions (n - 1, A)`` from
    ``start_state (S,)`` at ``frames[0]``; the env keeps stepping after a termination (no reset).
    With ``tracked (n, S)`` states, a step that leaves its tracked state by more than
    :data:`RESYNC_TOLERANCE` is followed by a reset to it."""
    if env.num_envs != 1:
        raise ValueError(f"replay_demonstration needs a 1-env env, got {env.num_envs}")
    frames = np.asarray(frames, dtype=np.int64)
    n = frames.shape[0]
    if actions.shape != (n - 1, env.action_dim):
        raise ValueError(f"actions {actions.shape}: need ({n - 1}, {env.action_dim}) for {n} frames")
    if np.any(np.diff(frames) != direction):
        raise ValueError(f"frames must advance by the direction {direction} each step")
    if tracked is not None and tracked.shape != (n, start_state.shape[0]):
        raise ValueError(f"tracked states {tracked.shape}: need ({n}, {start_state.shape[0]})")
    obs = np.empty((n - 1, env.obs_dim), dtype=np.float32)
    rewards = np.empty(n - 1)
    terminated = np.zeros(n - 1, dtype=bool)
    resynced = np.zeros(n - 1, dtype=bool)
    states = np.empty((n, start_state.shape[0]))
    current = env.reset(np.array([0]), frames[:1], np.asarray(start_state, dtype=np.float64)[None], direction)
    states[0] = env.backend.get_state(np.array([0]))[0]
    act = torch.as_tensor(np.asarray(actions, dtype=np.float64))
    for k in range(n - 1):
        obs[k] = current[0].cpu().numpy()
        out = env.step(act[k : k + 1])
        current = out.obs
        rewards[k] = float(out.reward[0])
        terminated[k] = bool(out.terminated[0])
        states[k + 1] = out.info["state"][0]
        if int(out.info["frame"][0]) != frames[k + 1]:
            raise ValueError(f"step {k}: the env reached frame {int(out.info['frame'][0])}, expected {frames[k + 1]}")
        if tracked is not None and np.abs(states[k + 1] - tracked[k + 1]).max() > RESYNC_TOLERANCE:
            resynced[k] = True
            current = env.reset(np.array([0]), frames[k + 1 : k + 2], tracked[k + 1 : k + 2], direction)
            states[k + 1] = env.backend.get_state(np.array([0]))[0]
    return Demonstration(obs, np.asarray(actions, dtype=np.float64), rewards, frames, states, int(direction),
                         terminated, resynced)
