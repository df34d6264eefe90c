"""``repho demo``: the recovery on a noisy version of the built-in example, cpu preset, in minutes.

The example (``repho.data.example``) is a clean walk-squat-lift-carry-put-down of a box; the noise
model (``repho.eval.noise``) turns it into the kind of input a monocular tracker gives. The run
recovers it until the time budget, on the sampling tracker (the cpu preset's, ``tracker="sampling"``)
or on the PPO policies (``tracker="ppo"``), then writes the result, the metrics against the clean
example (``metrics.json``: the clean motion is known here, so it serves as ground truth) and the plots.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

from repho.data.example import generate_example
from repho.data.sequence import save
from repho.eval.noise import add_noise
from repho.pipeline.evaluate import evaluate_path, summary
from repho.pipeline.recover import recover
from repho.pipeline.recover_search import recover_search
from repho.pipeline.recovery_problem import build_recovery_problem
from repho.pipeline.run_folder import create
from repho.presets import resolve
from repho.utils.atomic import write_text_atomic

DEMO_EPOCHS = 10_000
"""Upper bound on epochs; the time budget ends the demo first."""
DEMO_RL = {
    # 2 x 32 envs x 32 steps = 2048 env steps per epoch; with 128 envs (the cpu preset) an epoch
    # takes minutes on 2 busy cores and 12 minutes would leave too few epochs for the buffers,
    # the mode switch (epoch > 10) and the Alg. 3 updates (every 5 / 20 epochs) to show.
    "rl.num_envs": 32,
    # the preset's 2 minibatches per mini-epoch, for the smaller batch
    "rl.minibatch_size": 512,
    # the PPO update dominates an epoch on CPU; 2 passes and a smaller MLP make it ~5x cheaper
    "rl.mini_epochs": 2,
    "rl.actor_hidden": [256, 128],
    "rl.critic_hidden": [256, 128],
}
"""Changes to the cpu preset for the demo on the PPO tracker, each with its reason."""


def run_demo(out: Path, budget_s: float, noise: str, tracker: str = "sampling",
             on_progress: Callable[[Any], None] | None = None) -> dict[str, Any]:
    """Write the clean and noisy example into ``out``, recover the noisy one, evaluate; return the
    summary. ``on_progress`` gets :class:`repho.recovery.search_recovery.Phase` (sampling) or
    :class:`repho.pipeline.recover.RecoverProgress` (ppo) updates."""
    out = Path(out)
    clean = generate_example()
    noisy = add_noise(clean, noise, seed=0)
    save(clean, out / "example_clean.npz")
    save(noisy, out / "example_noisy.npz")
    if tracker == "sampling":
        cfg = resolve("cpu")
        folder = create(out / "run", cfg, out / "example_noisy.npz")
        result = recover_search(noisy, folder, cfg, budget_s=budget_s, on_phase=on_progress)
    else:
        cfg = resolve("cpu", DEMO_RL)
        cfg = dataclasses.replace(cfg, rl=dataclasses.replace(cfg.rl, max_epochs=DEMO_EPOCHS))
        folder = create(out / "run", cfg, out / "example_noisy.npz")
        result = recover(build_recovery_problem(noisy, cfg), folder, cfg, budget_s=budget_s, on_progress=on_progress)
    metrics = summary(evaluate_path(folder.root, gt=out / "example_clean.npz"))
    write_text_atomic(folder.root / "metrics.json", json.dumps(metrics, indent=2, default=str) + "\n")
    result["outputs"]["metrics"] = str(folder.root / "metrics.json")
    return result
