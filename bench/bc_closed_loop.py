"""The cloned policy alone, in closed loop, on the clip it was cloned from (issue #15, docs/learning.md).

1. ``repho track INPUT --max-frames N`` (kept when ``--out``/track already holds it): the demonstration.
2. ``repho pretrain`` on it with ``--dagger-rounds R``: BC, then R DAgger rounds (a fresh policy
   cloned on all pairs each round). Each round's rollout measures the policy before it; the final
   policy is measured after the last round. A rollout starts at the tracker's start state at
   frame 0 and runs to an S.6 failure or the clip's end (``TrackingEnv``, policy mean).
3. The same measure for zero actions (relative mode: the reference angles as PD targets, the
   PD-replay baseline) and for the open-loop replay of the tracker's controls.
4. ``--seeds N``: BC alone with N seeds (network init and held-out split), each measured so.
5. ``--label-check K``: the seed-0 BC policy's first K visited states labelled as DAgger does, the
   labels compared with the demonstrated actions at the same frames (RMS, radians).

    python bench/bc_closed_loop.py --input ex.npz --out runs/bc --max-frames 60 --dagger-rounds 2 \
        --seeds 6 --label-check 12
    python bench/bc_closed_loop.py --input ex.npz --out runs/bc --dagger-rounds 2 --label-check 12 --dagger-centred

Writes ``bench_bc.json`` (``bench_bc_centred.json`` with ``--dagger-centred``) in ``--out`` and prints it.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

import numpy as np
import torch


def cpu_model() -> str:
    """The CPU's model name (Linux), else the platform's machine type."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.machine()


def zero_action_frames(track: Path, preset: str) -> int:
    """Frames before an S.6 failure with zero actions from the tracker's start state at its start frame."""
    from repho.pipeline.pretrain import eval_env, load_track_run, problem_of
    from repho.presets import resolve

    cfg = resolve(preset)
    run = load_track_run(track)
    problem = problem_of(run, cfg)
    env = eval_env(problem, cfg)
    try:
        env.reset(np.array([0]), run.frames[:1], run.states[:1], run.direction)
        for k in range(problem.reference.num_frames + 1):
            out = env.step(torch.zeros((1, env.action_dim)))
            if bool(out.done[0]):
                return k + 1 - int(bool(out.terminated[0]))
    finally:
        env.backend.close()
    raise RuntimeError("never done")


def seed_sweep(track: Path, preset: str, seeds: int) -> list[dict]:
    """BC alone (no DAgger) with rl.seed = bc.seed = k, k < ``seeds``: closed-loop frames each."""
    import dataclasses

    from repho.pipeline.pretrain import _clone, closed_loop, demonstration_of, load_track_run, problem_of
    from repho.presets import resolve
    from repho.rl.bc import demonstration_returns
    from repho.rl.config import BCConfig

    cfg = resolve(preset)
    run = load_track_run(track)
    problem = problem_of(run, cfg)
    demo, _ = demonstration_of(run, problem, cfg)
    out = []
    for seed in range(seeds):
        c = dataclasses.replace(cfg, rl=dataclasses.replace(cfg.rl, seed=seed))
        bc = dataclasses.replace(getattr(BCConfig, preset)(), seed=seed)
        agent, report = _clone([demo.obs], [demo.actions], [demonstration_returns(demo, c.rl.gamma, bc.bootstrap_steps)],
                               c, bc)
        loop = closed_loop(agent, run, problem, c)
        out.append({"seed": seed, "frames_tracked": loop["frames_tracked"], "causes": loop["causes"],
                    "held_out_action_rmse_rad": report.action_rmse_after * cfg.task.action.scale})
    return out


def label_check(track: Path, preset: str, states: int, centred: bool = False) -> dict:
    """RMS (rad) of DAgger label - demonstrated action and of policy - demonstrated action at the
    first ``states`` states of the seed-0 BC policy's rollout, with their largest qpos deviation
    from the demonstration's states (m or rad)."""
    from repho.control.candidates import make_simulator
    from repho.control.search import SamplingTracker
    from repho.pipeline.pretrain import _clone, demonstration_of, eval_env, load_track_run, problem_of
    from repho.presets import resolve
    from repho.rl.bc import demonstration_returns
    from repho.rl.config import BCConfig, DAggerConfig
    from repho.rl.dagger import label_states, rollout_policy
    from repho.sim.factory import make_backend

    cfg = resolve(preset)
    run = load_track_run(track)
    problem = problem_of(run, cfg)
    demo, _ = demonstration_of(run, problem, cfg)
    bc = getattr(BCConfig, preset)()
    agent, _ = _clone([demo.obs], [demo.actions], [demonstration_returns(demo, cfg.rl.gamma, bc.bootstrap_steps)],
                      cfg, bc)
    env = eval_env(problem, cfg)
    backend = make_backend(problem.scene, cfg.control.samples, cfg.sim)
    try:
        roll = rollout_policy(env, agent, run.states[0], int(run.frames[0]), run.direction, states)
        sim = make_simulator(backend, problem.scene, problem.reference, cfg.task, cfg.control, cfg.sim.substeps)
        labels = label_states(SamplingTracker(sim, cfg.control), env, roll, cfg.rl.gamma, DAggerConfig(max_steps=states, centre_on_policy=centred))
    finally:
        env.backend.close()
        backend.close()
    with torch.no_grad():
        policy = agent.actor(agent.normalize(torch.as_tensor(roll.obs), update=False)).numpy()
    scale = cfg.task.action.scale
    qpos = problem.layout.qpos
    steps = [int(k) for k in labels.index]
    step = {int(f): i for i, f in enumerate(run.frames[:-1])}

    def rms(a: np.ndarray) -> float:
        return round(float(np.sqrt(np.mean(a ** 2)) * scale), 4)

    return {
        "frames": [int(roll.frames[k]) for k in steps],
        "qpos_deviation": [round(float(np.abs(roll.states[k][qpos] - demo.states[step[int(roll.frames[k])]][qpos]).max()),
                                 4) for k in steps],
        "label_minus_demo_rad": [rms(labels.actions[i] - demo.actions[step[int(roll.frames[k])]])
                                 for i, k in enumerate(steps)],
        "policy_minus_demo_rad": [rms(policy[k] - demo.actions[step[int(roll.frames[k])]]) for k in steps],
        "demo_action_rms_rad": [rms(demo.actions[step[int(roll.frames[k])]]) for k in steps],
        "seconds_per_label": round(labels.seconds / max(labels.tried, 1), 2),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--input", type=Path, required=True)
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--max-frames", type=int, default=60)
    parser.add_argument("--dagger-rounds", type=int, default=2)
    parser.add_argument("--epochs", type=int, default=None)
    parser.add_argument("--preset", default="cpu")
    parser.add_argument("--seed", type=int, default=0, help="tracker seed")
    parser.add_argument("--seeds", type=int, default=0, help="BC-alone seed sweep of this many seeds")
    parser.add_argument("--label-check", type=int, default=0, help="compare DAgger labels on this many states")
    parser.add_argument("--dagger-centred", action="store_true",
                        help="label searches centred on the policy's action (repho pretrain --dagger-centred)")
    args = parser.parse_args()

    from repho.cli.main import main as repho

    args.out.mkdir(parents=True, exist_ok=True)
    track = args.out / "track"
    started = time.perf_counter()
    if not (track / "controls.npz").is_file():
        if repho(["track", str(args.input), "--out", str(track), "--max-frames", str(args.max_frames), "--no-video",
                  "--preset", args.preset, "--seed", str(args.seed)]) != 0:
            raise SystemExit("repho track failed")
    track_s = time.perf_counter() - started
    pre = args.out / f"pretrain_dagger{args.dagger_rounds}{'_centred' if args.dagger_centred else ''}"
    if not (pre / "pretrain.json").is_file():
        extra = [] if args.epochs is None else ["--epochs", str(args.epochs)]
        if repho(["pretrain", str(track), "--out", str(pre), "--preset", args.preset,
                  "--dagger-rounds", str(args.dagger_rounds), *extra,
                  *(["--dagger-centred"] if args.dagger_centred else [])]) != 0:
            raise SystemExit("repho pretrain failed")
    rep = json.loads((pre / "pretrain.json").read_text())
    info = json.loads((track / "track.json").read_text())
    policies = [(f"after {r - 1} DAgger round(s)" if r > 1 else "BC", d["runs"][0]["frames_tracked_before"])
                for r, d in enumerate(rep["dagger_rounds"], start=1)]
    last = rep["closed_loop"][0]
    policies.append((f"after {args.dagger_rounds} DAgger round(s)" if args.dagger_rounds else "BC",
                     last["frames_tracked"]))
    result = {
        "machine": f"{cpu_model()}, {os.cpu_count()} cores",
        "input": args.input.name,
        "track": {"frames_tracked": info["frames_tracked"], "frames": info["frames"], "seconds": info["seconds"],
                  "stopped": info["stopped"], "wall_s_this_call": round(track_s, 1)},
        "zero_actions_frames": zero_action_frames(track, args.preset),
        "open_loop_replay_frames": rep["replays"][0]["pairs"],
        "open_loop_replay_bit_exact": rep["replays"][0]["bit_exact"],
        "policy_frames": dict(policies),
        "final_causes": last["causes"],
        "pairs": rep["pairs"],
        "pairs_after_dagger": [d["pairs_after"] for d in rep["dagger_rounds"]],
        "labels_per_round": [d["runs"][0]["pairs_labelled"] for d in rep["dagger_rounds"]],
        "dagger_seconds": [d["seconds"] for d in rep["dagger_rounds"]],
        "held_out_action_rmse_rad": [rep["held_out_action_rmse_before_rad"], rep["held_out_action_rmse_after_rad"]],
        "beyond_bounds_share": rep["beyond_bounds_share"],
        "pretrain_seconds": rep["seconds"],
    }
    if args.seeds:
        result["bc_seed_sweep"] = seed_sweep(track, args.preset, args.seeds)
    if args.label_check:
        result["label_check"] = label_check(track, args.preset, args.label_check, args.dagger_centred)
    result["dagger_centred"] = args.dagger_centred
    name = "bench_bc_centred.json" if args.dagger_centred else "bench_bc.json"
    (args.out / name).write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
