"""The noise model: reproducible, level-ordered magnitudes, valid sequences, named errors."""

from __future__ import annotations

import numpy as np
import pytest
from eval_synth import box_sequence

from repho.errors import RephoError
from repho.eval.noise import NOISE_LEVELS, add_noise, smooth_noise


def test_same_seed_same_noise_and_other_seed_differs():
    seq = box_sequence()
    a, b, c = add_noise(seq, "medium", 3), add_noise(seq, "medium", 3), add_noise(seq, "medium", 4)
    assert np.array_equal(a.root_pos, b.root_pos) and np.array_equal(a.object_rot, b.object_rot)
    assert not np.allclose(a.root_pos, c.root_pos)


def test_noise_keeps_shapes_labels_and_mesh():
    seq = box_sequence()
    noisy = add_noise(seq, "high", 0)
    assert noisy.joint_rot.shape == seq.joint_rot.shape
    assert np.array_equal(noisy.contact, seq.contact)
    assert np.array_equal(noisy.object_vertices, seq.object_vertices)
    assert "noise high" in noisy.source


def test_levels_are_ordered_in_joint_error():
    seq = box_sequence(num_frames=120)
    clean = seq.joint_positions()
    err = {}
    for level in NOISE_LEVELS:
        errs = [np.linalg.norm(add_noise(seq, level, s).joint_positions() - clean, axis=-1).mean() for s in range(3)]
        err[level] = float(np.mean(errs))
    assert 0.005 < err["low"] < err["medium"] < err["high"] < 0.5


def test_smooth_noise_has_unit_std_and_is_smooth():
    rng = np.random.default_rng(0)
    x = smooth_noise(rng, (20000,), 30.0)
    assert abs(x.std() - 1.0) < 0.15
    assert np.abs(np.diff(x)).mean() < 0.1


def test_unknown_level_is_a_user_error():
    with pytest.raises(RephoError, match="unknown level"):
        add_noise(box_sequence(), "extreme", 0)
