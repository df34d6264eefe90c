"""The built-in example: a plausible walk-lift-carry-put-down made by code."""

import numpy as np
import pytest

from repho.cli.main import main
from repho.data.example import ExampleConfig, _wrist_on_face, generate_example
from repho.data.sequence import load
from repho.data.skeleton import JOINT_NAMES

J = {n: i for i, n in enumerate(JOINT_NAMES)}


@pytest.fixture(scope="module")
def seq():
    return generate_example()


def test_duration_and_labels(seq):
    assert 4.0 <= seq.duration <= 6.0
    assert seq.fps == 30.0
    held = seq.contact[:, 0]
    assert np.array_equal(seq.contact[:, 0], seq.contact[:, 1])
    # One contiguous holding interval, neither at the start nor at the end.
    edges = np.flatnonzero(np.diff(held.astype(int)))
    assert len(edges) == 2 and not held[0] and not held[-1]


def test_box_rests_on_ground_when_not_held(seq):
    half_height = 0.5 * (seq.object_vertices[:, 2].max() - seq.object_vertices[:, 2].min())
    free = ~seq.contact[:, 0]
    assert np.allclose(seq.object_pos[free, 2], half_height, atol=1e-9)
    assert seq.object_pos[seq.contact[:, 0], 2].max() > 0.8  # lifted to carrying height


def test_feet_never_below_ground_and_planted_most_of_the_time(seq):
    pos = seq.joint_positions()
    assert pos[:, [J["L_Toe"], J["R_Toe"], J["L_Ankle"], J["R_Ankle"]], 2].min() > -2e-3
    for ankle in (J["L_Ankle"], J["R_Ankle"]):
        speed = np.linalg.norm(np.diff(pos[:, ankle], axis=0), axis=1)
        assert np.mean(speed < 1e-3) > 0.6  # planted (no sliding) on most frames


def test_palms_on_box_faces_while_holding(seq):
    pos = seq.joint_positions()
    cfg = ExampleConfig()
    for side, wrist in ((0, J["L_Wrist"]), (1, J["R_Wrist"])):
        offset, _ = _wrist_on_face(side, cfg)
        held = seq.contact[:, side]
        err = np.linalg.norm(pos[held, wrist] - (seq.object_pos[held] + offset), axis=1)
        assert err.max() < 5e-3
        # The wrist sits outside the box side face by the palm thickness, never inside it.
        lateral = (pos[held, wrist, 1] - seq.object_pos[held, 1]) * (1 if side == 0 else -1)
        assert lateral.min() > 0.5 * cfg.box_size[1]


def test_seed_changes_the_sequence_and_zero_is_default():
    a = generate_example(ExampleConfig(seed=0))
    b = generate_example(ExampleConfig(seed=3))
    assert a.num_frames != b.num_frames or not np.allclose(a.object_pos, b.object_pos)
    assert np.array_equal(a.root_pos, generate_example().root_pos)


def test_cli_writes_native_file(tmp_path, capsys):
    out = tmp_path / "example.npz"
    assert main(["example", "--out", str(out)]) == 0
    seq = load(out)
    assert seq.object_name == "box" and seq.contact is not None


def test_no_hand_joint_inside_the_box_while_holding(seq):
    pos = seq.joint_positions()
    half_width = 0.5 * (seq.object_vertices[:, 1].max() - seq.object_vertices[:, 1].min())
    held = seq.contact[:, 0]
    local = np.einsum("tji,tkj->tki", seq.object_rot[held], pos[held] - seq.object_pos[held, None])
    left = [J["L_Wrist"]] + list(range(22, 37))
    right = [J["R_Wrist"]] + list(range(37, 52))
    assert local[:, left, 1].min() >= half_width + 0.005
    assert local[:, right, 1].max() <= -(half_width + 0.005)
    # ... and the nearest one touches (within the 1 cm contact distance of S.2 plus a finger radius).
    assert local[:, left, 1].min() <= half_width + 0.02
