"""Learning curves of run folders: summary numbers, reading tb/ (train and recover), repho curves."""

import json
import math

import numpy as np
import pytest
from torch.utils.tensorboard import SummaryWriter

from repho.cli.main import main
from repho.errors import RephoError
from repho.eval.curves import read_run_curves, run_summary, summarise


def test_summarise_hand_values():
    v = np.array([10.0, 12.0, np.nan, 14.0, 20.0, 30.0, 40.0])
    s = summarise(v, head=2, tail=3)
    assert s["start"] == 11.0 and s["end"] == 30.0 and s["max"] == 40.0
    assert s["growth"] == pytest.approx(30.0 / 11.0)
    assert math.isnan(summarise(np.array([np.nan, np.nan]))["growth"])
    assert math.isnan(summarise(np.array([0.0, 1.0]), head=1, tail=1)["growth"])  # start 0


def _write_run(folder, prefixes, lengths):
    writer = SummaryWriter(str(folder / "tb"))
    for epoch, length in enumerate(lengths, start=1):
        for p in prefixes:
            writer.add_scalar(f"{p}episode/length", length, epoch)
            writer.add_scalar(f"{p}reward/mean", 0.1 * epoch, epoch)
    writer.close()


def test_read_train_and_recover_folders(tmp_path):
    train, recover = tmp_path / "train", tmp_path / "recover"
    _write_run(train, [""], [10.0] * 5 + [40.0] * 10)
    (train / "result.json").write_text(json.dumps({"fraction_tracked_from_frame_0": 0.25}))
    _write_run(recover, ["forward/", "backward/"], [5.0, 6.0, 7.0])
    curves = read_run_curves(train)
    assert set(curves) == {"episode/length", "reward/mean"}
    np.testing.assert_array_equal(curves["episode/length"].epochs, np.arange(1, 16))
    assert curves["episode/length"].minutes[0] == 0.0 and np.all(np.diff(curves["episode/length"].minutes) >= 0)
    s = run_summary(train)
    assert s["episode/length"]["growth"] == 4.0 and s["episode/length"]["epochs"] == 15
    assert s["fraction_tracked_from_frame_0"] == 0.25
    assert set(read_run_curves(recover)) == {"forward/episode/length", "forward/reward/mean",
                                             "backward/episode/length", "backward/reward/mean"}
    with pytest.raises(RephoError, match="no tb/"):
        read_run_curves(tmp_path / "missing")


def test_repho_curves_writes_a_plot(tmp_path, capsys):
    _write_run(tmp_path / "a", [""], [10.0] * 5 + [30.0] * 10)
    assert main(["curves", str(tmp_path / "a"), "--out", str(tmp_path / "c.png"), "--json"]) == 0
    payload = json.loads(capsys.readouterr().out)
    assert payload["runs"][0]["episode/length"]["growth"] == 3.0
    assert (tmp_path / "c.png").stat().st_size > 1000
