"""DAgger (Ross et al., AISTATS 2011) with the sampling tracker as the expert.

A cloned policy drifts into states the demonstrations never visited. :func:`rollout_policy` rolls
it out (deterministic, 1-env :class:`repho.task.env.TrackingEnv`) and keeps the observation and
state before each step; :func:`label_states` starts a short :class:`repho.control.search.SamplingTracker`
search from each visited state (:attr:`DAggerConfig.search_frames` frames) and labels the state
with the action of the search's first PD target (:func:`repho.rl.demonstrations.actions_for_targets`).
A state the search cannot get past gets no label. The new pairs' returns are the discounted
rewards of the policy's own rollout (terminated at its S.6 failure), a target for the critic.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import torch

from repho.control.search import SamplingTracker, new_search, result_of
from repho.rl.bc import discounted_returns
from repho.rl.config import DAggerConfig
from repho.rl.demonstrations import actions_for_targets, reached_hinges
from repho.rl.ppo import PPOAgent
from repho.task.actions import pd_targets


@dataclass(frozen=True, eq=False)
class PolicyRollout:
    """A deterministic rollout of m steps."""

    obs: np.ndarray
    """(m, obs_dim) float32 observation before each step."""
    actions: np.ndarray
    """(m, A) the policy's (mean) action at each step."""
    states: np.ndarray
    """(m, S) state before each step (the start state first)."""
    frames: np.ndarray
    """(m,) reference frame of each of those states."""
    rewards: np.ndarray
    """(m,) reward of each step."""
    terminated: np.ndarray
    """(m,) bool, an S.6 rule (or non-finite physics) ended the rollout at that step."""
    direction: int
    """+1 forward, -1 backward."""
    frames_tracked: int
    """Frames reached before the failing step (all m when it did not fail), as
    :func:`repho.rl.evaluate.track_from` counts them."""
    causes: tuple[str, ...]
    """The rules that ended it (empty when it reached the end or ``max_steps``)."""


def rollout_policy(env, agent: PPOAgent, start_state: np.ndarray, start_frame: int, direction: int,
                   max_steps: int) -> PolicyRollout:
    """Act with the policy mean in env 0 of a 1-env env from ``start_state`` at ``start_frame``
    until an S.6 failure, the reference's end or ``max_steps`` steps."""
    if env.num_envs != 1:
        raise ValueError(f"rollout_policy needs a 1-env env, got {env.num_envs}")
    current = env.reset(np.array([0]), np.array([start_frame]), np.asarray(start_state, np.float64)[None], direction)
    state = env.backend.get_state(np.array([0]))[0]
    obs, actions, states, frames, rewards, terminated = [], [], [], [], [], []
    frame, causes = int(start_frame), ()
    for _ in range(max_steps):
        obs.append(current[0].cpu().numpy().copy())
        states.append(state)
        frames.append(frame)
        with torch.no_grad():
            action, _, _ = agent.act(agent.normalize(current, update=False), deterministic=True)
        actions.append(action[0].cpu().numpy().astype(np.float64))
        out = env.step(action)
        current, state, frame = out.obs, out.info["state"][0].copy(), int(out.info["frame"][0])
        rewards.append(float(out.reward[0]))
        terminated.append(bool(out.terminated[0]))
        if bool(out.done[0]):
            if terminated[-1]:
                causes = tuple(k for k, v in out.info["termination"].items() if bool(v[0]))
            break
    m = len(obs)
    return PolicyRollout(np.stack(obs), np.stack(actions), np.stack(states), np.asarray(frames), np.asarray(rewards),
                         np.asarray(terminated), int(direction), m - int(terminated[-1]), causes)


def policy_plan(tracker: SamplingTracker, env, rollout: PolicyRollout, k: int) -> np.ndarray:
    """(knots, 153) a constant search plan that repeats the policy's own PD target at step ``k`` of
    ``rollout`` (as an offset from the search's nominal targets): a label search centred on it
    keeps the policy's action unless it finds a better one (its unperturbed candidate is this plan)."""
    reached = int(rollout.frames[k]) + rollout.direction
    nxt = reached_hinges(env, np.array([reached]), rollout.direction).double()
    target = pd_targets(torch.as_tensor(rollout.actions[k:k + 1], dtype=torch.float64), nxt, env.cfg.action)
    offset = target[0].numpy() - tracker.sim.nominal_targets(reached, rollout.direction)
    return np.repeat(offset[None], tracker.cfg.knots, axis=0)


@dataclass(frozen=True, eq=False)
class Labels:
    """Expert labels of some of a rollout's states."""

    index: np.ndarray
    """(k,) rollout steps that got a label."""
    obs: np.ndarray
    """(k, obs_dim) their observations."""
    actions: np.ndarray
    """(k, A) float64 labelled actions (clipped to the env's range)."""
    returns: np.ndarray
    """(k,) discounted returns of the rollout from those steps."""
    tried: int
    """States a search was started from (``tried - k`` searches gave up)."""
    clipped: int
    """Labelled actions with an entry beyond the env's clip."""
    seconds: float
    """Wall time of the searches."""


def label_states(tracker: SamplingTracker, env, rollout: PolicyRollout, gamma: float, cfg: DAggerConfig) -> Labels:
    """Label every ``cfg.label_every``-th state of ``rollout`` (not one at the reference's last
    frame) with a ``cfg.search_frames``-frame search from it; ``env`` gives the reference and the
    action mapping (the env the rollout ran in)."""
    started = time.perf_counter()
    last = env.reference.num_frames - 1 if rollout.direction == 1 else 0
    returns = discounted_returns(rollout.rewards, rollout.terminated, gamma, 0.0)
    index, targets, tried = [], [], 0
    for k in range(0, len(rollout.frames), cfg.label_every):
        if rollout.frames[k] == last:
            continue
        tried += 1
        plan = policy_plan(tracker, env, rollout, k) if cfg.centre_on_policy else None
        search = new_search(rollout.states[k], int(rollout.frames[k]), last, rollout.direction, cfg.seed + k, plan)
        result = result_of(tracker.run(search, max_frames=cfg.search_frames))
        if result.targets.shape[0]:
            index.append(k)
            targets.append(result.targets[0])
    idx = np.asarray(index, dtype=np.int64)
    if idx.size == 0:
        empty = np.zeros((0, env.action_dim))
        return Labels(idx, rollout.obs[:0], empty, returns[:0], tried, 0, time.perf_counter() - started)
    nxt = reached_hinges(env, rollout.frames[idx] + rollout.direction, rollout.direction)
    fit = actions_for_targets(np.stack(targets), nxt, env.cfg.action, env.action_dim)
    clip = env.cfg.action.clip  # a clipped label is the action the env applies
    return Labels(idx, rollout.obs[idx], np.clip(fit.actions, -clip, clip), returns[idx], tried, int(fit.clipped.any(axis=1).sum()),
                  time.perf_counter() - started)
