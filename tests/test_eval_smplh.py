"""The SMPL-H mesh human surface (fake body model written by the test; no licensed file needed)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from _realworld_fakes import write_fake_models
from eval_synth import box_sequence

from repho.data.body_model import load_body_model
from repho.eval.config import METRICS
from repho.eval.report import evaluate_sequence
from repho.eval.smplh_surface import repho_to_smplh

SMALL = dataclasses.replace(METRICS, surface_samples=400, align_samples=100, failure_object_points=64)


def test_posed_mesh_follows_repho_forward_kinematics(tmp_path):
    model = load_body_model("male", write_fake_models(tmp_path / "models"))
    seq = box_sequence(num_frames=5)
    seq = seq.replace(skeleton_offsets=model.skeleton_offsets(np.zeros(10)))
    poses, betas, trans = repho_to_smplh(seq, model)
    verts = model.vertices(poses, betas, trans)
    owner = np.argmax(model.weights, axis=1)
    joints = seq.joint_positions()
    # fake model: each vertex is rigidly attached to one joint with zero-mean jitter, so per-joint means
    # of the posed vertices are the joint positions
    for j in (0, 7, 15, 20, 21):
        assert np.allclose(verts[:, owner == j].mean(axis=1), joints[:, j], atol=2e-3), j


def test_evaluate_with_a_body_model_reports_the_mesh(tmp_path):
    model = load_body_model("male", write_fake_models(tmp_path / "models"))
    seq = box_sequence(num_frames=10)
    ev = evaluate_sequence(seq, seq, seq, cfg=SMALL, body_model=model)
    assert ev.metrics["human_surface"] == "smplh-mesh"
    assert ev.metrics["human_cd_cm"] == pytest.approx(0.0, abs=1e-6)
