"""The shipped prior on clips it never saw: frames tracked from frame 0, policy alone (issue #15).

For each clip, from its frame-0 reference state with ``repho train``'s own evaluation
(:func:`repho.rl.evaluate.track_from`: the policy mean, closed loop, until an S.6 failure or the end):

- ``zero``: zero actions (the cpu preset's relative actions: the next reference angles as PD
  targets, i.e. PD replay);
- ``fresh``: an untrained policy (what ``repho train`` from scratch starts from, seed 0);
- ``prior``: the policy ``--init`` loads (default ``prior``, the shipped one).

    python bench/prior_eval.py --data ../shared/data --out runs/prior/eval.json
    python bench/prior_eval.py --data ../shared/data --out e.json --init runs/prior/pretrain/prior.npz --clips sub8_largebox_001

Training from it against scratch at equal budget is ``repho train CLIP --budget-minutes M
[--init prior]`` (its result.json: ``fraction_tracked_from_frame_0``).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import torch

from repho.pipeline.init_policy import init_policy_state
from repho.pipeline.tracking_problem import build_problem
from repho.presets import resolve
from repho.rl.evaluate import track_from
from repho.rl.ppo import PPOAgent

sys.path.insert(0, str(Path(__file__).parent))
from make_prior import CLIP_FOLDER, HELD_OUT_CLIPS  # noqa: E402


def agents(init: str, cfg, obs_dim: int, action_dim: int) -> dict[str, PPOAgent]:
    """The three policies of the table, float32 networks."""
    torch.manual_seed(cfg.rl.seed)
    fresh = PPOAgent(obs_dim, action_dim, cfg.rl)
    zero = PPOAgent(obs_dim, action_dim, cfg.rl)
    last = zero.actor.mean_net[-1]
    with torch.no_grad():
        last.weight.zero_()
        last.bias.zero_()
    prior = PPOAgent(obs_dim, action_dim, cfg.rl)
    prior.load_state_dict(init_policy_state(Path(init), cfg), policy_only=True)
    return {"zero": zero, "fresh": fresh, "prior": prior}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, required=True)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--init", default="prior", help="the policy to evaluate (default: the shipped prior)")
    ap.add_argument("--clips", default=",".join(HELD_OUT_CLIPS))
    ap.add_argument("--preset", default="cpu")
    args = ap.parse_args()
    cfg = resolve(args.preset, {"rl.precision": "float32"})
    rows = []
    for clip in [c for c in args.clips.split(",") if c]:
        problem = build_problem(args.data / CLIP_FOLDER / f"{clip}.pt", None, cfg)
        env = problem.make_eval_env()
        start = problem.reference_states(1)[0]
        row = {"clip": clip, "frames_available": problem.num_frames - 1}
        for name, agent in agents(args.init, cfg, env.obs_dim, env.action_dim).items():
            res = track_from(env, agent, start, problem.num_frames)
            row[name] = {"frames": res.frames_tracked, "causes": list(res.causes)}
        rows.append(row)
        print(json.dumps(row), flush=True)
    args.out.write_text(json.dumps({"init": args.init, "preset": args.preset, "rows": rows}, indent=2) + "\n")


if __name__ == "__main__":
    main()
