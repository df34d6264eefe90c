"""The policy ``--init`` starts from (pi_pre): a checkpoint's, a prior file's, or the shipped prior's.

``--init`` takes a ``repho train`` / ``repho recover`` / ``repho pretrain`` checkpoint (``.pt``), a
prior file (``.npz``, :mod:`repho.rl.prior`, e.g. ``repho pretrain``'s ``prior.npz``), or the
bare word ``prior``: the prior shipped with repho for the run's preset. A prior is checked against
the run's policy spaces first (one line when they differ).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from repho.errors import input_error
from repho.presets import RunConfig
from repho.rl.checkpoint import load_checkpoint
from repho.rl.prior import SHIPPED_NAME, check_spaces, is_shipped, load_prior, policy_spaces, shipped_prior_path

INIT_POLICIES = ("policy", "forward")
"""Policies a checkpoint's ``agents`` may hold for ``--init``, in order: a ``repho train`` or
``repho pretrain`` run's, else a recovery's forward one."""

def init_policy_state(init: Path, cfg: RunConfig) -> dict[str, Any]:
    """The policy state ``--init`` names, for ``PPOAgent.load_state_dict(..., policy_only=True)``;
    a missing, broken or refused file, or a prior of other spaces, is a one-line RephoError."""
    if is_shipped(init):
        return _checked_prior(shipped_prior_path(cfg.preset), cfg, f"--init {SHIPPED_NAME}")
    if Path(init).suffix == ".npz":
        return _checked_prior(Path(init), cfg, f"--init {init}")
    agents = load_checkpoint(init, restore_rng=False)["agents"]
    for name in INIT_POLICIES:
        if name in agents:
            return agents[name]
    raise input_error(init, "agents", f"no {' or '.join(INIT_POLICIES)} policy (has {sorted(agents)})")


def _checked_prior(path: Path, cfg: RunConfig, where: str) -> dict[str, Any]:
    prior = load_prior(path)
    check_spaces(prior, policy_spaces(cfg), where)
    return prior.policy_state
