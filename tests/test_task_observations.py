"""Observation layout and invariance to a rotation about z plus a horizontal translation."""

import math

import numpy as np
import torch
from scipy.spatial.transform import Rotation

from repho.task.config import ObservationConfig
from repho.task.observations import (
    PhysState,
    RefFrames,
    observation_dim,
    observation_layout,
    observe,
)


def random_rot(rng, shape):
    r = Rotation.random(int(np.prod(shape)), random_state=rng)
    m = torch.tensor(r.as_matrix(), dtype=torch.float64).reshape(shape + (3, 3))
    q = torch.tensor(r.as_quat()[:, [3, 0, 1, 2]], dtype=torch.float64).reshape(shape + (4,))
    return m, q


def make(rng, e=3):
    t = lambda *s: torch.tensor(rng.normal(size=s))  # noqa: E731
    br, bq = random_rot(rng, (e, 52))
    orr, oq = random_rot(rng, (e,))
    state = PhysState(t(e, 52, 3), bq, br, t(e, 52, 3), t(e, 52, 3), t(e, 51, 3), t(e, 51, 3), t(e, 3), oq, orr,
                      t(e, 3), t(e, 3), t(e, 2).abs(), t(e, 52).abs())
    refs = []
    for _ in range(2):
        br, bq = random_rot(rng, (e, 52))
        orr, oq = random_rot(rng, (e,))
        refs.append(RefFrames(t(e, 52, 3), bq, br, t(e, 51, 3), t(e, 3), oq, orr, t(e, 3), t(e, 52).abs(),
                              torch.tensor(rng.random((e, 2)) > 0.5)))
    return state, refs


def transform(state, refs, yaw, shift):
    q = torch.tensor(Rotation.from_euler("z", yaw).as_matrix())
    qq = torch.tensor([math.cos(yaw / 2), 0, 0, math.sin(yaw / 2)], dtype=torch.float64)
    shift = torch.tensor(shift, dtype=torch.float64)

    def qmul(a, b):
        aw, ax, ay, az = a.unbind(-1)
        bw, bx, by, bz = b.unbind(-1)
        return torch.stack([aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
                            aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw], -1)

    rv = lambda v: v @ q.T  # noqa: E731
    rm = lambda m: q @ m  # noqa: E731
    s = PhysState(rv(state.body_pos) + shift, qmul(qq.expand_as(state.body_quat), state.body_quat),
                  rm(state.body_rot), rv(state.body_linvel), rv(state.body_angvel), state.hinge_pos,
                  state.hinge_vel, rv(state.object_pos) + shift, qmul(qq.expand_as(state.object_quat), state.object_quat),
                  rm(state.object_rot), rv(state.object_linvel), rv(state.object_angvel), state.hand_force,
                  state.joint_object_distance)
    rs = [RefFrames(rv(r.body_pos) + shift, qmul(qq.expand_as(r.body_quat), r.body_quat), rm(r.body_rot), r.hinge,
                    rv(r.object_pos) + shift, qmul(qq.expand_as(r.object_quat), r.object_quat), rm(r.object_rot),
                    rv(r.object_linvel), r.distance, r.contact) for r in refs]
    return s, rs


def test_dimensions_match_layout():
    cfg = ObservationConfig()
    state, refs = make(np.random.default_rng(0))
    obs = observe(state, refs, cfg)
    assert obs.shape == (3, observation_dim(cfg)) == (3, 2527)
    layout = observation_layout(cfg)
    assert layout[-1][2] == observation_dim(cfg)
    assert [n for n, _, _ in layout][-1] == "k16/contact_label"


def test_invariant_to_yaw_and_horizontal_shift():
    cfg = ObservationConfig()
    state, refs = make(np.random.default_rng(1))
    base = observe(state, refs, cfg)
    s2, r2 = transform(state, refs, yaw=1.1, shift=[3.0, -2.0, 0.0])
    moved = observe(s2, r2, cfg)
    torch.testing.assert_close(moved, base, atol=1e-9, rtol=1e-9)
    s3, r3 = transform(state, refs, yaw=0.0, shift=[0.0, 0.0, 0.5])
    heights = dict((n, (a, b)) for n, a, b in observation_layout(cfg))["root_height"]
    assert not torch.allclose(observe(s3, r3, cfg)[:, heights[0]:heights[1]], base[:, heights[0]:heights[1]])


def test_docs_table_lists_every_feature_with_its_dimension():
    from pathlib import Path

    from repho.task.observations import CURRENT_FEATURES, FUTURE_FEATURES

    doc = (Path(__file__).resolve().parents[1] / "docs" / "observations.md").read_text()
    rows = {}
    for line in doc.splitlines():
        cells = [c.strip() for c in line.strip("|").split("|")]
        if len(cells) == 4 and cells[0] in ("current", "future k"):
            rows[(cells[0], cells[1])] = int(cells[2].split("=")[-1])
    for block, features in (("current", CURRENT_FEATURES), ("future k", FUTURE_FEATURES)):
        for name, dim in features:
            assert rows[(block, name)] == dim, name
    assert len(rows) == len(CURRENT_FEATURES) + len(FUTURE_FEATURES)
