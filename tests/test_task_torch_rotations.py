"""Torch rotation helpers against scipy."""

import numpy as np
import torch
from scipy.spatial.transform import Rotation

from repho.task.torch_rotations import heading_matrix_inv, quat_angle, quat_to_matrix


def test_quat_to_matrix_and_angle_match_scipy():
    r = Rotation.random(50, random_state=0)
    s = Rotation.random(50, random_state=1)
    q = torch.tensor(r.as_quat()[:, [3, 0, 1, 2]])
    p = torch.tensor(s.as_quat()[:, [3, 0, 1, 2]])
    np.testing.assert_allclose(quat_to_matrix(q).numpy(), r.as_matrix(), atol=1e-12)
    np.testing.assert_allclose(quat_angle(q, p).numpy(), (r.inv() * s).magnitude(), atol=1e-9)
    np.testing.assert_allclose(quat_angle(q, -q).numpy(), 0.0, atol=1e-7)


def test_heading_removes_yaw_only():
    rot = Rotation.from_euler("ZYX", [0.7, 0.2, -0.3])  # yaw, then pitch and roll
    h = heading_matrix_inv(torch.tensor(rot.as_matrix())[None])[0].numpy()
    local = h @ rot.as_matrix()
    x = local[:, 0]
    assert abs(np.arctan2(x[1], x[0])) < 1e-12  # the root's forward axis now has no yaw
    np.testing.assert_allclose(h, Rotation.from_euler("z", -0.7).as_matrix(), atol=1e-12)
