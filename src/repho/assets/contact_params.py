"""Table S.1 contact parameters (PhysX / IsaacGym) converted to MuJoCo's margin, gap and solref.

PhysX describes a contact by a contact offset (detection distance), a rest offset (the separation
at which bodies come to rest), a restitution coefficient, and optionally a spring stiffness and
damping. MuJoCo has no restitution coefficient and no rest offset as such; a contact is a soft
constraint with reference acceleration ``a_ref = -b v - k (d - margin)`` (d = distance, margin of
the pair), active while ``d < margin``, with (k, b) set by ``solref = (timeconst, dampratio)``:
``k = 1 / (dmax^2 timeconst^2 dampratio^2)``, ``b = 2 / (dmax timeconst)``, i.e. a mass-spring-damper
of natural frequency ``w = 1 / (timeconst dampratio)`` and damping ratio ``dampratio``.
"""

from __future__ import annotations

import math

MUJOCO_DEFAULT_TIMECONST = 0.02
"""MuJoCo's default solref time constant, s (used where Table S.1 gives no stiffness)."""


def damping_ratio_from_restitution(restitution: float) -> float:
    """Damping ratio of a linear spring-damper contact whose bounce has this restitution.

    A contact modelled as an underdamped spring-damper separates after half a damped period with
    velocity ratio ``e = exp(-zeta pi / sqrt(1 - zeta^2))``; solving for zeta:
    ``zeta = -ln(e) / sqrt(pi^2 + ln(e)^2)`` (e = 0.7 -> 0.1128, e = 0.1 -> 0.5912). ``e = 0`` gives
    critical damping (1). Raises ValueError outside [0, 1).
    """
    if not 0.0 <= restitution < 1.0:
        raise ValueError(f"restitution must be in [0, 1), got {restitution}")
    if restitution == 0.0:
        return 1.0
    log_e = math.log(restitution)
    return -log_e / math.sqrt(math.pi**2 + log_e**2)


def solref_timeconst(stiffness: float, mass: float, damping_ratio: float, timestep: float) -> float:
    """MuJoCo solref time constant for a contact spring of ``stiffness`` N/m acting on ``mass`` kg.

    The spring's natural frequency is ``w = sqrt(stiffness / mass)``; MuJoCo's is
    ``1 / (timeconst dampratio)``, so ``timeconst = 1 / (dampratio w)``. The result is clamped to
    :func:`min_timeconst`, below which the contact spring is integrated unstably.
    """
    if stiffness <= 0 or mass <= 0 or damping_ratio <= 0 or timestep <= 0:
        raise ValueError("stiffness, mass, damping_ratio and timestep must be positive")
    omega = math.sqrt(stiffness / mass)
    return max(1.0 / (damping_ratio * omega), min_timeconst(damping_ratio, timestep))


def min_timeconst(damping_ratio: float, timestep: float) -> float:
    """Smallest stable solref time constant: ``2 timestep / min(dampratio, 1)``.

    MuJoCo evaluates the contact spring-damper's reference acceleration explicitly, so both the
    damping ``b = 2 / timeconst`` and the frequency ``w = 1 / (timeconst dampratio)`` must stay
    within ``b h <= 1`` and ``w h <= 1/2`` (h = timestep). MuJoCo's ``refsafe`` flag enforces only
    the first (``timeconst >= 2 h``), which suffices for dampratio >= 1; a bouncy (underdamped)
    contact also needs ``timeconst >= 2 h / dampratio``: at dt = 1/60 the ground's dampratio 0.113
    with timeconst 2 h gives w h = 4.4 and the humanoid bounces off and explodes within 2 s (seen).
    """
    if damping_ratio <= 0 or timestep <= 0:
        raise ValueError("damping_ratio and timestep must be positive")
    return 2.0 * timestep / min(damping_ratio, 1.0)


def default_timeconst(damping_ratio: float, timestep: float) -> float:
    """MuJoCo's default time constant (0.02 s), raised to :func:`min_timeconst` where needed."""
    return max(MUJOCO_DEFAULT_TIMECONST, min_timeconst(damping_ratio, timestep))


def geom_margin(rest_offset: float) -> float:
    """Geom ``margin`` for a PhysX rest offset.

    Measured in MuJoCo 4.0.1 (``tests/test_assets_contact_params.py``): a pair's contact is detected
    and active while the distance d < margin1 + margin2, and the solver drives d towards that sum,
    so two geoms at rest stay ``margin1 + margin2`` apart; ``gap`` has no effect on this. PhysX
    likewise rests a pair at the sum of the two rest offsets, so margin = rest offset, per geom.
    """
    if rest_offset < 0:
        raise ValueError("rest_offset must be >= 0")
    return rest_offset
