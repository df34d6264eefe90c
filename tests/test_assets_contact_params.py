"""Table S.1 contact conversions, on hand-computed numbers, and the MuJoCo margin semantics they rely on."""

from __future__ import annotations

import math

import mujoco
import pytest

from repho.assets.contact_params import (
    damping_ratio_from_restitution,
    default_timeconst,
    geom_margin,
    min_timeconst,
    solref_timeconst,
)


def test_damping_ratio_from_restitution():
    # zeta = -ln e / sqrt(pi^2 + ln^2 e): e=0.7 -> 0.35667/3.16179 = 0.11281; e=0.1 -> 2.30259/3.89508
    assert damping_ratio_from_restitution(0.7) == pytest.approx(0.112808, abs=1e-5)
    assert damping_ratio_from_restitution(0.1) == pytest.approx(0.591155, abs=1e-5)
    assert damping_ratio_from_restitution(0.0) == 1.0
    zeta = damping_ratio_from_restitution(0.4)
    assert math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2)) == pytest.approx(0.4)
    with pytest.raises(ValueError):
        damping_ratio_from_restitution(1.0)


def test_timeconsts():
    h = 1 / 60
    assert min_timeconst(1.0, h) == pytest.approx(2 * h)
    assert min_timeconst(0.5, 0.01) == pytest.approx(0.04)
    assert min_timeconst(2.0, 0.01) == pytest.approx(0.02)  # overdamped: refsafe's 2 h
    # k = 30000, m = 300 -> w = 10 rad/s; zeta = 0.5 -> 1 / (0.5 * 10) = 0.2 s (above 2h/0.5 = 0.0667)
    assert solref_timeconst(30000.0, 300.0, 0.5, h) == pytest.approx(0.2)
    # m = 3 -> w = 100 -> 0.02 s, below the stable bound 2h/0.5 = 0.0667: clamped
    assert solref_timeconst(30000.0, 3.0, 0.5, h) == pytest.approx(2 * h / 0.5)
    assert default_timeconst(1.0, 0.005) == 0.02
    assert default_timeconst(1.0, h) == pytest.approx(2 * h)
    assert geom_margin(0.015) == 0.015


def _rest_distance(margin_plane: float, gap_plane: float, margin_ball: float, gap_ball: float) -> float:
    xml = f"""<mujoco><worldbody><geom type="plane" size="1 1 .1" margin="{margin_plane}" gap="{gap_plane}"/>
      <body pos="0 0 0.2"><freejoint/><geom type="sphere" size=".1" margin="{margin_ball}" gap="{gap_ball}"/>
      </body></worldbody></mujoco>"""
    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    for _ in range(500):
        mujoco.mj_step(m, d)
    return float(d.qpos[2] - 0.1)


def test_mujoco_pair_rests_at_sum_of_margins_and_ignores_gap():
    """The fact geom_margin relies on (MuJoCo 4.0.1): rest distance = margin1 + margin2, gap unused."""
    assert _rest_distance(0.0, 0.0, 0.015, 0.0) == pytest.approx(0.015, abs=1e-3)
    assert _rest_distance(0.01, 0.0, 0.015, 0.0) == pytest.approx(0.025, abs=1e-3)
    assert _rest_distance(0.0, 0.0, 0.015, 0.015) == pytest.approx(0.015, abs=1e-3)
