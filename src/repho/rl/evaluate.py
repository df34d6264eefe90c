"""Inference rollout from a start frame, with the fraction of frames tracked before failure (S.6)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch

from repho.rl.ppo import PPOAgent
from repho.rl.protocols import StepOutLike, VecEnv


@dataclass(frozen=True)
class TrackResult:
    """Outcome of one deterministic rollout."""

    start_frame: int
    """Reference frame the rollout started at."""
    end_frame: int
    """Reference frame reached at the last step."""
    failed: bool
    """True when an S.6 termination rule ended it; False when it reached the reference end."""
    frames_tracked: int
    """Frames reached without failure (the failing frame excluded)."""
    fraction_tracked: float
    """frames_tracked / frames available in the direction of travel."""
    causes: tuple[str, ...]
    """Termination rules that fired at the end (empty when not failed)."""


def track_from(
    env: VecEnv, agent: PPOAgent, start_state: np.ndarray, num_frames: int, start_frame: int = 0,
    direction: int = 1, record: Callable[[StepOutLike], None] | None = None,
) -> TrackResult:
    """Reset every env to ``start_state (S,)`` at ``start_frame``, act with the policy mean until
    env 0 is done, and report env 0 (all envs run the same deterministic rollout). ``record`` sees
    every step's output (e.g. to keep ``info["state"]`` of env 0)."""
    n = env.num_envs
    ids = np.arange(n)
    states = np.repeat(np.asarray(start_state, dtype=np.float64)[None], n, axis=0)
    obs = env.reset(ids, np.full(n, start_frame), states, direction)
    available = (num_frames - 1 - start_frame) if direction > 0 else start_frame
    for _ in range(num_frames + 1):
        with torch.no_grad():
            actions, _, _ = agent.act(agent.normalize(obs, update=False), deterministic=True)
        out = env.step(actions)
        if record is not None:
            record(out)
        obs = out.obs
        if bool(out.done[0]):
            end = int(np.asarray(torch.as_tensor(out.info["frame"]).cpu())[0])
            failed = bool(out.terminated[0])
            reached = abs(end - start_frame) - (1 if failed else 0)
            causes = tuple(k for k, v in out.info["termination"].items() if bool(torch.as_tensor(v)[0])) if failed else ()
            return TrackResult(start_frame, end, failed, reached, reached / max(available, 1), causes)
    raise RuntimeError(f"env 0 was not done after {num_frames + 1} steps over a {num_frames}-frame reference")
