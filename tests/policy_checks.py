"""Checks shared by the tests of policies handed from one run to another (``--init``)."""

from __future__ import annotations

import torch


def assert_same_policy(expected: dict, policies) -> None:
    """Every policy state in ``policies`` holds exactly ``expected``'s actor, critic and normaliser."""
    for policy in policies:
        for part in ("actor", "critic", "normalizer"):
            for key, value in expected[part].items():
                torch.testing.assert_close(policy[part][key], value, rtol=0, atol=0)
