"""Metrics and noise on a real OMOMO clip from ../shared/data (skipped when it is absent)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from repho.eval.config import METRICS
from repho.eval.noise import add_noise
from repho.eval.report import evaluate_sequence

SHARED = Path(__file__).resolve().parents[2] / "shared" / "data"
CLIP = SHARED / "interact" / "OMOMO" / "sub8_largebox_000.pt"
SMALL = dataclasses.replace(METRICS, surface_samples=800, align_samples=100, failure_object_points=64)

pytestmark = [
    pytest.mark.shared_data,
    pytest.mark.skipif(not CLIP.exists(), reason="../shared/data/interact (OMOMO clips) not available"),
]


def test_real_clip_identity_and_noise_levels():
    from repho.data.loaders.registry import load_sequence

    gt = load_sequence(CLIP).sequence.slice(0, 60)
    same = evaluate_sequence(gt, gt, gt, cfg=SMALL).metrics
    assert same["sr_f"] == 100.0 and same["mpjpe_cm"] == pytest.approx(0.0, abs=1e-6)
    assert same["human_cd_cm"] == pytest.approx(0.0, abs=1e-6)
    errors = {}
    for level in ("low", "high"):
        noisy = add_noise(gt, level, 0)
        m = evaluate_sequence(noisy, noisy, gt, cfg=SMALL).metrics
        errors[level] = (m["mpjpe_cm"], m["object_pos_cm"])
    assert errors["low"][0] < errors["high"][0] and errors["low"][1] < errors["high"][1]
