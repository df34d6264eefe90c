"""Where a PPO fine-tune from a cloned policy starts (issue #15, docs/learning.md).

``pretrain.json`` gives the frames the clone tracks from frame 0 with its action mean; the first
epochs of ``repho train --init`` report the mean episode length of stochastic episodes from
uniformly drawn reference frames (RSI), with the observation normaliser updating. This measures
the clone under each of those differences, one at a time: 64 episodes each, every env run to its
first S.6 failure, the clip's end or the 300-step limit (no reset, no PPO update).

Then the first PPO update itself: one horizon collected by the clone (train's RSI sampler, its
normaliser frozen) and one ``PPOAgent.update`` on it per variant (as configured; without the
bounds loss; with the constant Table S.3 actor rate instead of the adaptive one), each measured by
the exact KL from the clone to the updated actor over the batch and the RMS change of the action
mean (radians).

    python bench/finetune_start.py --input runs/ex.npz --init runs/pre/checkpoints/last.pt \
        --out runs/finetune_start.json
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

import numpy as np
import torch

NUM_ENVS = 64


def first_update(problem, cfg, policy) -> list[dict]:
    """KL(clone || updated actor) and the RMS mean change after one PPO update, per variant."""
    from repho.rl.losses import gaussian_kl
    from repho.rl.ppo import PPOAgent
    from repho.rl.runner import Runner
    from repho.rl.samplers import UniformStartSampler

    rl = dataclasses.replace(cfg.rl, critic_warmup_epochs=1)  # the collection: clone and normaliser as loaded
    env = problem.make_env(rl.num_envs)
    agent = PPOAgent(env.obs_dim, env.action_dim, rl)
    agent.load_state_dict(policy, policy_only=True)
    runner = Runner(env, agent, UniformStartSampler(problem.reference_states(1), 0, problem.num_frames - 2), rl)
    torch.manual_seed(0)
    runner.start()
    storage = runner.collect()
    env.backend.close()
    obs = storage.obs.reshape(-1, env.obs_dim)
    with torch.no_grad():
        clone_mean = agent.actor(obs)
    variants = {"as configured": cfg.rl, "no bounds loss": dataclasses.replace(cfg.rl, bounds_loss_coef=0.0),
                "constant actor rate": dataclasses.replace(cfg.rl, lr_schedule="constant")}
    rows = []
    for name, variant in variants.items():
        trial = PPOAgent(env.obs_dim, env.action_dim, variant)
        trial.load_state_dict(policy, policy_only=True)
        torch.manual_seed(1)
        stats = trial.update(storage)
        with torch.no_grad():
            mean = trial.actor(obs)
            log_std = trial.actor.log_std.expand_as(mean)
            kl = float(gaussian_kl(clone_mean, log_std, mean, log_std))
        rms = float((mean - clone_mean).square().mean().sqrt()) * cfg.task.action.scale
        rows.append({"variant": name, "kl_after": kl, "mean_change_rms_rad": rms, "kl_logged": stats["kl"],
                     "critic_loss": stats["loss/critic"],
                     "bounds_loss": stats["loss/bounds"], "lr_after": stats["lr/actor"]})
        print(f"first update, {name:28s} KL {kl:8.3f}  mean change {rms:.4f} rad  logged KL {stats['kl']:.3f}  "
              f"critic loss {stats['loss/critic']:.4f}  bounds {stats['loss/bounds']:.4f}",
              flush=True)
    return rows


def first_episode_lengths(env, agent, frames: np.ndarray, states: np.ndarray, deterministic: bool,
                          update_normalizer: bool, max_steps: int) -> tuple[np.ndarray, dict[str, int]]:
    """(E,) steps of each env's first episode from ``frames`` / ``states``, and how they ended."""
    n = len(frames)
    obs = env.reset(np.arange(n), frames, states, 1)
    length = np.zeros(n, dtype=np.int64)
    ended: dict[str, int] = {}
    for step in range(1, max_steps + 1):
        with torch.no_grad():
            actions, _, _ = agent.act(agent.normalize(obs, update=update_normalizer), deterministic=deterministic)
        out = env.step(actions)
        obs = out.obs
        done = out.done.cpu().numpy().astype(bool) & (length == 0)
        for e in np.flatnonzero(done):
            length[e] = step
            fired = [k for k, v in out.info["termination"].items() if bool(torch.as_tensor(v)[e])]
            cause = ",".join(fired) if bool(out.terminated[e]) else "truncated"
            ended[cause] = ended.get(cause, 0) + 1
        if (length > 0).all():
            break
    open_envs = length == 0
    length[open_envs] = max_steps
    if open_envs.any():
        ended["time_limit"] = int(open_envs.sum())
    return length, ended


def main() -> None:
    from repho.pipeline.tracking_problem import build_problem
    from repho.pipeline.init_policy import init_policy_state
    from repho.presets import resolve
    from repho.rl.ppo import PPOAgent

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--input", type=Path, required=True)
    parser.add_argument("--init", type=Path, required=True, help="the clone: repho pretrain's checkpoints/last.pt")
    parser.add_argument("--out", type=Path, required=True, help="JSON file to write")
    parser.add_argument("--preset", default="cpu")
    parser.add_argument("--demo-frames", type=int, default=60, help="frames the demonstration covered (from 0)")
    parser.add_argument("--skip-rollouts", action="store_true", help="only the first-update part")
    args = parser.parse_args()

    cfg = resolve(args.preset)
    problem = build_problem(args.input, None, cfg)
    env = problem.make_env(NUM_ENVS)
    policy = init_policy_state(args.init, cfg)
    ref = problem.reference_states(1)
    rng = np.random.default_rng(0)
    starts = {
        "frame 0": np.zeros(NUM_ENVS, dtype=np.int64),
        "RSI, frames 0..T-2": rng.integers(0, problem.num_frames - 1, NUM_ENVS),
        f"RSI, frames 0..{args.demo_frames - 1}": rng.integers(0, args.demo_frames, NUM_ENVS),
    }
    rows = []
    for start, frames in ({} if args.skip_rollouts else starts).items():
        for deterministic, update in ((True, False), (False, False), (False, True)):
            agent = PPOAgent(env.obs_dim, env.action_dim, cfg.rl)
            agent.load_state_dict(policy, policy_only=True)
            lengths, ended = first_episode_lengths(env, agent, frames, ref[frames].copy(), deterministic, update,
                                                   cfg.rl.max_episode_length)
            row = {"start": start, "actions": "mean" if deterministic else "sampled (fixed std)",
                   "normaliser": "updating" if update else "loaded", "mean_length": float(lengths.mean()),
                   "median_length": float(np.median(lengths)), "min": int(lengths.min()), "max": int(lengths.max()),
                   "ended": ended}
            rows.append(row)
            print(f"{start:22s} {row['actions']:20s} {row['normaliser']:9s} mean {row['mean_length']:6.1f} "
                  f"median {row['median_length']:5.1f} [{row['min']}, {row['max']}] {ended}", flush=True)
    env.backend.close()
    updates = first_update(problem, cfg, policy)
    args.out.write_text(json.dumps({"input": str(args.input), "init": str(args.init), "envs": NUM_ENVS,
                                    "rows": rows, "first_update": updates}, indent=2) + "\n")


if __name__ == "__main__":
    main()
