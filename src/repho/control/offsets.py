"""PD-target offsets of the candidates: per joint group, piecewise linear in time over a horizon.

A candidate's PD target at step k of a window is the reference's next hinge angles plus an
offset. Offsets live on ``knots`` knots spread evenly over the horizon (window + look-ahead) and
are linear between them, so a candidate's control is smooth and has few parameters to search
(``knots x 153`` instead of ``horizon x 153``). Arrays: n candidates, K knots, H steps, 153 hinges
in actuator order (SMPL-H joint 1..51 x (x, y, z)).
"""

from __future__ import annotations

import numpy as np

from repho.assets.humanoid import joint_group
from repho.control.config import OffsetSigmas

def hinge_sigmas(sigmas: OffsetSigmas) -> np.ndarray:
    """(153,) offset standard deviation of each hinge, from its joint's group."""
    per_joint = np.array([getattr(sigmas, joint_group(j)) for j in range(1, 52)], dtype=np.float64)
    return np.repeat(per_joint, 3)


def interpolation_matrix(knots: int, horizon: int) -> np.ndarray:
    """(H, K) weights: step k's offset = sum over knots of ``W[k, i] * knot_i``.

    Knot i sits at step ``i * (H - 1) / (K - 1)`` (one knot: constant over the horizon); each
    row is a linear interpolation between the two neighbouring knots, so rows sum to 1.
    """
    if knots == 1:
        return np.ones((horizon, 1))
    if horizon == 1:
        return np.eye(1, knots)
    pos = np.linspace(0.0, knots - 1.0, horizon)
    lo = np.minimum(np.floor(pos).astype(int), knots - 2)
    frac = pos - lo
    w = np.zeros((horizon, knots))
    w[np.arange(horizon), lo] = 1.0 - frac
    w[np.arange(horizon), lo + 1] = frac
    return w


def sample_knots(rng: np.random.Generator, mean: np.ndarray, sigma: np.ndarray) -> np.ndarray:
    """(n, K, 153) knots ~ N(mean, sigma^2) per entry; ``mean`` (n, K, 153), ``sigma`` (153,) or
    broadcastable. Entries with sigma 0 equal the mean."""
    return mean + rng.standard_normal(mean.shape) * sigma


def offsets_over_horizon(knots: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """(n, K, 153) knots and (H, K) :func:`interpolation_matrix` -> (n, H, 153) per-step offsets."""
    return np.einsum("hk,nkj->nhj", weights, knots)


def shifted_mean(knots: np.ndarray, weights: np.ndarray, window: int, next_weights: np.ndarray) -> np.ndarray:
    """Warm start: the next window's knots continuing a chosen plan.

    ``knots`` (n, K, 153) with ``weights`` (H, K) is the plan of the window just committed; the
    next window starts ``window`` steps later and has ``next_weights`` (H', K). Its knot i takes
    the value the plan had at the step of knot i, ``window`` steps later (beyond the old horizon
    the plan's last value is held), so the offsets are continuous across windows.
    """
    horizon, k = weights.shape
    next_horizon = next_weights.shape[0]
    per_step = offsets_over_horizon(knots, weights)
    at = np.linspace(0.0, next_horizon - 1.0, k) if k > 1 else np.zeros(1)
    idx = np.minimum(np.round(at).astype(int) + window, horizon - 1)
    return per_step[:, idx]
