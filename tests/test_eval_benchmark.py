"""Benchmark / batch plumbing: inputs, resumable jobs, the report, and one run on a local Ray."""

from __future__ import annotations

import dataclasses
import json
import os

import numpy as np
import pytest
from eval_synth import box_sequence

from repho.cli.commands_eval import _paths
from repho.data.sequence import load, save
from repho.errors import RephoError
from repho.eval.config import METRICS
from repho.eval.noise import add_noise
from repho.pipeline.batch import batch
from repho.pipeline.benchmark import (BenchmarkPlan, _evaluation, benchmark, clip_names, draw_plans,
                                     intersection_block, plan_jobs, prepare_inputs, write_draws_report, write_report)
from repho.pipeline.jobs import METRICS_JSON, Job, Resources, run_job, run_jobs
from repho.pipeline.methods import check_methods
from repho.pipeline.run_result import RESULT_NPZ, write_run_result
from repho.presets import resolve

CPU = resolve("cpu")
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
    first = run_job(job, 3.0, None, CPU, SMALL)
    stamps = [(job.run_dir / f).stat().st_mtime_ns for f in (RESULT_NPZ, METRICS_JSON)]
    assert run_job(job, 3.0, None, CPU, SMALL) == first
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
            run_jobs([bad], 1.0, None, CPU, resources, SMALL)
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


def test_benchmark_overrides_reach_every_method_and_a_bad_key_stops_before_any_work(tmp_path, monkeypatch):
    from repho.pipeline.benchmark import config_label

    save(box_sequence(num_frames=20), tmp_path / "clip.npz")
    seen = []

    def run_jobs_stub(jobs, budget_s, init, run_cfg, *args, **kwargs):
        seen.append((sorted({job.method for job in jobs}), run_cfg))
        raise RephoError("stopped before running")

    monkeypatch.setattr("repho.pipeline.benchmark.run_jobs", run_jobs_stub)
    resources = Resources(cpus_per_job=1, gpus_per_job=0, address=None, local_cpus=1)
    plan = dataclasses.replace(_plan(tmp_path, [tmp_path / "clip.npz"], methods=("kinematic", "track")),
                               overrides={"control.reach_surface": True})
    with pytest.raises(RephoError, match="stopped before running"):
        benchmark(plan, resources, SMALL)
    assert seen[0][0] == ["kinematic", "track"] and seen[0][1].control.reach_surface is True
    assert CPU.control.reach_surface is False
    bad = dataclasses.replace(plan, out=tmp_path / "bad", overrides={"control.no_such_key": 1})
    with pytest.raises(RephoError, match="no_such_key"):
        benchmark(bad, resources, SMALL)
    assert not (tmp_path / "bad").exists() and len(seen) == 1
    assert config_label("cpu", {"control.reach_surface": True}) == "preset cpu, --set control.reach_surface=true"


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


def _synthetic_runs(tmp_path, masks=None):
    """A clip and three finished run folders: kinematic (all frames), baseline (simulated 0-11, then
    fallback), recover (pieces 0-4 and 6-24, fallback at 5 and from 25); ``masks``: other simulated
    frames of baseline and recover."""
    gt = box_sequence(num_frames=30)
    tmp_path.mkdir(parents=True, exist_ok=True)
    gt_path, noisy_path = save(gt, tmp_path / "gt.npz"), save(add_noise(gt, "low", 0), tmp_path / "noisy.npz")
    noisy = load(noisy_path)
    masks = masks or {"baseline": np.arange(30) < 12, "recover": (np.arange(30) < 25) & (np.arange(30) != 5)}
    jobs = []
    for k, method in enumerate(("kinematic", "baseline", "recover")):
        run_dir = tmp_path / "runs" / method / "clip"
        if method == "kinematic":
            write_run_result(run_dir, noisy, noisy, None, None)
        else:
            write_run_result(run_dir, add_noise(gt, "low", 10 + k), noisy, masks[method], np.asarray(noisy.contact))
        jobs.append(Job("clip", method, noisy_path, gt_path, run_dir))
    payloads = [run_job(job, 1.0, None, CPU, SMALL) for job in jobs]
    return jobs, payloads


def test_report_scores_table1_and_table2_protocols(tmp_path):
    jobs, payloads = _synthetic_runs(tmp_path)
    out = tmp_path / "report"
    table = write_report(out, ("kinematic", "baseline", "recover"), jobs, payloads, {"clip": 30.0}, "t", SMALL)
    rows, block = table["methods"], table["intersection"]
    assert rows["recover"]["sr_f"] == pytest.approx(100 * 19 / 30)  # the 6-24 piece
    assert rows["recover"]["coverage"] == pytest.approx(80.0)
    assert rows["baseline"]["sr_f"] == pytest.approx(40.0) and rows["recover"]["accuracy_frames"] == 19
    assert set(block) == {"kinematic", "recover"}
    assert block["recover"]["segments"] == {"clip": [6, 11]} and block["kinematic"]["segments"] == {"clip": [0, 11]}
    pair = block["recover"]
    assert pair["method"]["accuracy_frames"] == pair["baseline"]["accuracy_frames"] == 6
    assert pair["method"]["mpjpe_world_cm"] != pytest.approx(rows["recover"]["mpjpe_world_cm"])  # other frames
    # kinematic covers every frame, so the baseline on kinematic ∩ baseline is the baseline on its own segment
    for key in ("mpjpe_cm", "human_cd_cm", "object_rot_deg"):
        assert block["kinematic"]["baseline"][key] == pytest.approx(rows["baseline"][key], rel=1e-9), key
    md = (out / "table.md").read_text()
    assert "(Table 1 protocol)" in md and "(Table 2 / S.6 protocol)" in md
    assert "| recover on recover ∩ baseline | 6 |" in md and "| baseline on recover ∩ baseline | 6 |" in md
    assert json.loads((out / "table.json").read_text())["intersection"]["recover"]["segments"]["clip"] == [6, 11]
    seg = (out / "segments.md").read_text()
    assert "| clip | recover | 6 | 24 | 0-4, 6-24 |" in seg and "| clip | recover ∩ baseline | 6 | 11 |" in seg


def test_table2_pairs_are_reused_until_a_run_changes(tmp_path, monkeypatch):
    jobs, payloads = _synthetic_runs(tmp_path)
    out, methods = tmp_path / "report", ("kinematic", "baseline", "recover")
    first = write_report(out, methods, jobs, payloads, {"clip": 30.0}, "t", SMALL)
    from repho.pipeline import benchmark as bench
    calls = []
    real = bench.accuracy_on_run

    def counting(run_dir, *args):
        calls.append(run_dir.parent.name)
        return real(run_dir, *args)

    monkeypatch.setattr(bench, "accuracy_on_run", counting)
    again = write_report(out, methods, jobs, payloads, {"clip": 30.0}, "t", SMALL)
    assert calls == [] and again == first  # both pairs from the cache, the same table
    result = jobs[2].run_dir / RESULT_NPZ  # the recover run is redone: only its pair is scored again
    os.utime(result, ns=(result.stat().st_atime_ns, result.stat().st_mtime_ns + 10**9))
    assert write_report(out, methods, jobs, payloads, {"clip": 30.0}, "t", SMALL) == first
    assert calls == ["recover", "baseline"]
    calls.clear()  # other metric settings: every pair scored again
    write_report(out, methods, jobs, payloads, {"clip": 30.0}, "t", dataclasses.replace(SMALL, align_samples=50))
    assert sorted(calls) == ["baseline", "baseline", "kinematic", "recover"]
    calls.clear()
    (out / "intersection_cache.json").write_text("{not json")  # a damaged cache is not trusted
    assert write_report(out, methods, jobs, payloads, {"clip": 30.0}, "t", SMALL) == first and len(calls) == 4


def test_report_without_a_baseline_omits_the_intersection_with_a_note(tmp_path):
    jobs, payloads = _synthetic_runs(tmp_path)
    keep = [i for i, job in enumerate(jobs) if job.method != "baseline"]
    table = write_report(tmp_path / "report", ("kinematic", "recover"), [jobs[i] for i in keep],
                         [payloads[i] for i in keep], {"clip": 30.0}, "t", SMALL)
    assert table["intersection"] is None
    md = (tmp_path / "report" / "table.md").read_text()
    assert "No `baseline` run in this benchmark" in md and "∩" not in md
    assert "∩" not in (tmp_path / "report" / "segments.md").read_text()


def test_cached_evaluations_of_an_older_version_are_redone(tmp_path):
    jobs, payloads = _synthetic_runs(tmp_path)
    path = jobs[2].run_dir / METRICS_JSON
    old = {k: v for k, v in payloads[2].items() if k not in ("evaluation_version", "coverage")}
    path.write_text(json.dumps(old))
    again = run_job(jobs[2], 1.0, None, CPU, SMALL)
    assert again == payloads[2] and json.loads(path.read_text())["coverage"] == pytest.approx(80.0)


def test_draws_pool_every_run_and_list_each_draw(tmp_path):
    methods = ("kinematic", "baseline", "recover")
    first = _synthetic_runs(tmp_path / "d0")  # baseline 0-11, recover counted 6-24
    second = _synthetic_runs(tmp_path / "d1", {"baseline": np.ones(30, bool), "recover": np.arange(30) < 25})
    tables = [write_report(tmp_path / f"d{d}" / "report", methods, jobs, payloads, {"clip": 30.0}, "t", SMALL)
              for d, (jobs, payloads) in enumerate((first, second))]
    jobs = [dataclasses.replace(job, name=f"draw{d}/clip") for d, (js, _) in enumerate((first, second)) for job in js]
    plan = BenchmarkPlan(clips=(tmp_path / "d0" / "gt.npz",), noise="low", seed=3, budget_minutes=1.0,
                         methods=methods, out=tmp_path / "pooled", init=None, preset="cpu", draws=2)
    table = write_draws_report(plan, jobs, first[1] + second[1], tables)
    rows = table["methods"]
    assert rows["baseline"]["sequences"] == 2 and rows["baseline"]["sr_b"] == pytest.approx(50.0)
    assert rows["baseline"]["sr_f"] == pytest.approx(100 * (12 + 30) / 60)
    assert rows["recover"]["sr_b"] == 0.0 and rows["recover"]["sr_f"] == pytest.approx(100 * (19 + 25) / 60)
    assert rows["recover"]["accuracy_frames"] == 19 + 25
    assert [d["seed"] for d in table["per_draw"]["baseline"]] == [3, 4]
    assert [d["sr_f"] for d in table["per_draw"]["recover"]] == pytest.approx([100 * 19 / 30, 100 * 25 / 30])
    assert table["intersection"]["recover"]["segments"] == {"draw0/clip": [6, 11], "draw1/clip": [0, 24]}
    # the draws' own blocks pooled, not scored again: what scoring the pooled runs gives
    rescored = intersection_block(jobs, [_evaluation(j, p) for j, p in zip(jobs, first[1] + second[1])], SMALL)
    assert table["intersection"] == rescored
    md = (tmp_path / "pooled" / "table.md").read_text()
    assert "2 noise draws (seeds 3-4)" in md and "| draw 0 (seed 3) | draw 1 (seed 4) |" in md
    assert "| baseline | 0.0 / 40.0 | 100.0 / 100.0 | 40.0-100.0 |" in md
    assert "| draw1/clip | recover | 0 | 24 | 0-24 |" in (tmp_path / "pooled" / "segments.md").read_text()
    assert (tmp_path / "pooled" / "plots" / "methods.png").stat().st_size > 1000


def test_benchmark_draws_are_one_draw_benchmarks_in_their_folders(tmp_path):
    import ray

    save(box_sequence(num_frames=20), tmp_path / "clip.npz")
    plan = dataclasses.replace(_plan(tmp_path, [tmp_path / "clip.npz"]), seed=5, draws=2)
    assert [(p.seed, p.out.name, p.draws) for p in draw_plans(plan)] == [(5, "draw0", 1), (6, "draw1", 1)]
    resources = Resources(cpus_per_job=1, gpus_per_job=0, address=None, local_cpus=1)
    done = []
    ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False)
    try:
        table = benchmark(plan, resources, SMALL, on_done=lambda job, payload: done.append(job.name))
    finally:
        ray.shutdown()
    out = plan.out
    assert sorted(done) == ["draw0/clip", "draw1/clip"] and table["methods"]["kinematic"]["sequences"] == 2
    gt = load(tmp_path / "clip.npz")
    for d in range(2):
        noisy = load(out / f"draw{d}" / "inputs" / "clip" / "noisy.npz")
        np.testing.assert_array_equal(noisy.root_pos, add_noise(gt, "low", 5 + d).root_pos)
        one = json.loads((out / f"draw{d}" / "table.json").read_text())
        assert one["methods"]["kinematic"]["sequences"] == 1 and "draws" not in one["title"]
    assert not (out / "runs").exists() and "| kinematic | 100.0 / 100.0 | 100.0 / 100.0 |" in (out / "table.md").read_text()


def test_bad_draws_stop_before_any_work(tmp_path):
    save(box_sequence(num_frames=20), tmp_path / "clip.npz")
    resources = Resources(cpus_per_job=1, gpus_per_job=0, address=None, local_cpus=1)
    for draws, noise, match in ((0, "low", "at least 1"), (2, "none", "one draw")):
        plan = dataclasses.replace(_plan(tmp_path, [tmp_path / "clip.npz"]), draws=draws, noise=noise)
        with pytest.raises(RephoError, match=f"--draws: .*{match}"):
            benchmark(plan, resources, SMALL)
        assert not plan.out.exists()
