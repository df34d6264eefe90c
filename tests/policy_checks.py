"""Checks shared by the tests of policies handed from one run to another (``--init``)."""

from __future__ import annotations

import torch

CHECKPOINT_PARTS = ("actor", "critic", "normalizer")
"""What a checkpoint's policy holds."""
PRIOR_PARTS = ("actor", "normalizer")
"""What a prior holds (rl/prior.py: no critic)."""


def assert_same_policy(expected: dict, policies, parts: tuple[str, ...] = CHECKPOINT_PARTS) -> None:
    """Every policy state in ``policies`` holds exactly ``expected``'s ``parts``."""
    for policy in policies:
        for part in parts:
            for key, value in expected[part].items():
                torch.testing.assert_close(policy[part][key], value, rtol=0, atol=0)
