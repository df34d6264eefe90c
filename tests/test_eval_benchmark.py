"""Benchmark / batch plumbing: inputs, resumable jobs, the report, and one run on a local Ray."""

from __future__ import annotations

import dataclasses
import json

import pytest
from eval_synth import box_sequence

from repho.cli.commands_eval import _paths
from repho.data.sequence import load, save
from repho.errors import RephoError
from repho.eval.config import METRICS
from repho.pipeline.batch import batch
from repho.pipeline.benchmark import BenchmarkPlan, benchmark, clip_names, plan_jobs, prepare_inputs
from repho.pipeline.jobs import METRICS_JSON, Job, Resources, run_job, run_jobs
from repho.pipeline.methods import check_methods
from repho.pipeline.run_result import RESULT_NPZ

SMALL = dataclasses.replace(METRICS, surface_samples=400, align_samples=100, failure_object_points=64)


def _plan(tmp_path, clips, methods=("kinematic",)):
    return BenchmarkPlan(clips=tuple(clips), noise="low", seed=0, budget_minutes=0.05, methods=methods,
                         out=tmp_path / "bench", init=None, preset="cpu")


def test_names_paths_and_method_checks(tmp_path):
    assert clip_names((tmp_path / "a.npz", tmp_path / "x" / "a.npz", tmp_path / "b.pt")) == ["a", "a_2", "b"]
    assert [p.name for p in _paths([tmp_path / "a.npz"], ["b.npz,c.npz"])] == ["a.npz", "b.npz", "c.npz"]
    with pytest.raises(RephoError, match="unknown method"):
        check_methods(["kinematic", "magic"])


def test_inputs_and_jobs_are_resumable(tmp_path):
    save(box_sequence(num_frames=20), tmp_path / "clip.npz")
    plan = _plan(tmp_path, [tmp_path / "clip.npz"])
    inputs = prepare_inputs(plan)
    (name, gt, noisy), = inputs
    assert name == "clip" and load(gt).num_frames == 20 and not (load(noisy).root_pos == load(gt).root_pos).all()
    before = noisy.stat().st_mtime_ns
    assert prepare_inputs(plan) == inputs and noisy.stat().st_mtime_ns == before
    job, = plan_jobs(plan, inputs)
    first = run_job(job, 3.0, None, "cpu", SMALL)
    stamps = [(job.run_dir / f).stat().st_mtime_ns for f in (RESULT_NPZ, METRICS_JSON)]
    assert run_job(job, 3.0, None, "cpu", SMALL) == first
    assert [(job.run_dir / f).stat().st_mtime_ns for f in (RESULT_NPZ, METRICS_JSON)] == stamps
    assert first["sr_f"] == 100.0 and first["mpjpe_world_cm"] > 0


def test_benchmark_and_batch_on_one_local_ray(tmp_path):
    import ray

    save(box_sequence(num_frames=20), tmp_path / "clip.npz")
    plan = _plan(tmp_path, [tmp_path / "clip.npz"])
    resources = Resources(cpus_per_job=1, gpus_per_job=0, address=None, local_cpus=1)
    ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False)
    try:
        table = benchmark(plan, resources, SMALL)
        summary = batch((tmp_path / "clip.npz",), tmp_path / "batch", ("kinematic",), 0.05, None, "cpu",
                        resources, SMALL)
        bad = Job("bad", "kinematic", tmp_path / "missing.npz", None, tmp_path / "bad_run")
        with pytest.raises(RephoError, match="kinematic/bad: .*missing.npz"):
            run_jobs([bad], 1.0, None, "cpu", resources, SMALL)
    finally:
        ray.shutdown()
    out = plan.out
    assert table["methods"]["kinematic"]["sr_b"] == 100.0
    assert json.loads((out / "table.json").read_text())["methods"]["kinematic"]["sequences"] == 1
    assert "| kinematic | 100.0 | 100.0 |" in (out / "table.md").read_text()
    assert "| clip | kinematic | 0 | 19 |" in (out / "segments.md").read_text()
    for png in ("methods.png", "clip_errors.png", "clip_contacts.png"):
        assert (out / "plots" / png).stat().st_size > 1000
    row = summary["methods"]["kinematic"]
    assert row["sr_f"] == 100.0 and row["human_cd_cm"] is None  # no ground truth in a batch
    assert (tmp_path / "batch" / "runs" / "kinematic" / "clip" / "metrics.json").is_file()


@pytest.mark.slow
def test_benchmark_all_methods_with_tiny_budgets(tmp_path):
    from repho.data.example import generate_example

    save(generate_example().slice(60, 90), tmp_path / "ex.npz")
    plan = _plan(tmp_path, [tmp_path / "ex.npz"], methods=("kinematic", "baseline", "recover"))
    plan = dataclasses.replace(plan, budget_minutes=0.2)
    table = benchmark(plan, Resources(cpus_per_job=1, gpus_per_job=0, address=None, local_cpus=2), SMALL)
    assert set(table["methods"]) == {"kinematic", "baseline", "recover"}
    for row in table["methods"].values():
        assert 0.0 <= row["sr_f"] <= 100.0
