"""Deterministic (inference-mode) rollouts of one policy from a stored state (Alg. 3 line 59, result).

Runs env 0 of a :class:`~repho.recovery.protocols.RecoveryEnv` with the policy mean until the env
is done (early termination, physics failure or the reference end) and records every frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from repho.recovery.protocols import RecoveryEnv
from repho.recovery.rollout import Rollout
from repho.rl.ppo import PPOAgent


@dataclass(frozen=True, eq=False)
class InferenceRollout:
    """A recorded deterministic rollout (env 0)."""

    rollout: Rollout
    """Frames t_start..t_end, states, contact points, rewards."""
    joints: np.ndarray
    """(n+1, 52, 3) simulated joints per frame (row 0 = after the reset)."""
    object_points: np.ndarray
    """(n+1, P, 3) simulated object points per frame."""
    hand_contact: np.ndarray
    """(n+1, 2) bool simulated hand contact per frame."""
    terminated: bool
    """An early-termination rule ended it (False: reference end or physics failure)."""
    nonfinite: bool
    """The physics failed (non-finite / exploding state) at the last step."""
    causes: tuple[str, ...]
    """Termination rules that fired at the last step."""
    stuck: str = ""
    """Where and why the tracker was stuck when its budget ended it ("" when it was not, or
    cannot say): the sampling tracker's last window with no survivor and the S.6 rules that
    stopped its candidates."""


def _np(x) -> np.ndarray:
    return x.detach().cpu().numpy() if isinstance(x, torch.Tensor) else np.asarray(x)


def infer(
    env: RecoveryEnv, agent: PPOAgent, frame: int, state: np.ndarray, direction: int, max_steps: int
) -> InferenceRollout:
    """Reset every env of ``env`` to ``state (D,)`` at ``frame`` and roll env 0 out deterministically
    for at most ``max_steps`` steps."""
    n = env.num_envs
    states0 = np.repeat(np.asarray(state, dtype=np.float64)[None], n, axis=0)
    obs = env.reset(np.arange(n), np.full(n, frame, dtype=np.int64), states0, direction)
    m = env.measure()
    frames, states, cps, rewards = [int(frame)], [states0[0]], [m.contact_points[0]], []
    joints, points, contact = [m.joints[0]], [m.object_points[0]], [m.hand_contact[0]]
    terminated = nonfinite = False
    causes: tuple[str, ...] = ()
    for _ in range(max_steps):
        with torch.no_grad():
            actions, _, _ = agent.act(agent.normalize(obs, update=False), deterministic=True)
        out = env.step(actions)
        obs = out.obs
        m = env.measure()
        frames.append(int(_np(out.info["frame"])[0]))
        states.append(_np(out.info["state"])[0].astype(np.float64))
        rewards.append(float(_np(out.reward)[0]))
        cps.append(m.contact_points[0])
        joints.append(m.joints[0])
        points.append(m.object_points[0])
        contact.append(m.hand_contact[0])
        if bool(_np(out.done)[0]):
            terminated = bool(_np(out.terminated)[0])
            nonfinite = bool(_np(out.info["nonfinite"])[0]) if "nonfinite" in out.info else False
            causes = tuple(k for k, v in out.info["termination"].items() if bool(_np(v)[0]))
            break
    rollout = Rollout(direction, np.asarray(frames, dtype=np.int64), np.stack(states),
                      np.stack(cps).astype(np.int32), np.asarray(rewards))
    return InferenceRollout(rollout, np.stack(joints), np.stack(points), np.stack(contact).astype(bool),
                            terminated, nonfinite, causes)
