"""Policy priors (rl/prior.py): the spaces check, data-only loading, and the prior shipped with repho."""

from __future__ import annotations

import json

import numpy as np
import pytest

from repho.errors import RephoError
from repho.presets import resolve
from repho.rl.prior import (
    PRIOR_FORMAT,
    actor_means,
    check_spaces,
    load_prior,
    policy_spaces,
    shipped_prior_path,
    space_differences,
)


def test_space_differences_names_each_differing_key():
    a = {"action_dim": 153, "observation": {"future_offsets": (1, 16), "contact_force_scale": 1.0}}
    assert space_differences(a, json.loads(json.dumps(a))) == []  # a tuple equals the list JSON gives back
    b = {"action_dim": 63, "observation": {"future_offsets": [1], "contact_force_scale": 1.0}}
    diff = space_differences(a, b)
    assert diff == ["action_dim: 153 (prior) vs 63 (this run)",
                    "observation.future_offsets: [1, 16] (prior) vs [1] (this run)"]
    assert space_differences({"x": 1}, {}) == ["x: 1 (prior) vs null (this run)"]


def test_policy_spaces_are_the_envs(tmp_path):
    from repho.data.example import generate_example
    from repho.data.sequence import save
    from repho.pipeline.tracking_problem import build_problem

    seq = tmp_path / "ex.npz"
    save(generate_example().slice(0, 4), seq)
    for values in ({}, {"task.action.fingers": "reference"}):
        cfg = resolve("cpu", values)
        env = build_problem(seq, None, cfg).make_env(1)
        try:
            spaces = policy_spaces(cfg)
            assert (spaces["observation_dim"], spaces["action_dim"]) == (env.obs_dim, env.action_dim)
            assert spaces["observation_layout"][-1][2] == env.obs_dim
        finally:
            env.backend.close()


def _write(path, **arrays):
    with open(path, "wb") as fh:
        np.savez(fh, **arrays)
    return path


def test_a_broken_or_code_carrying_file_is_refused(tmp_path):
    with pytest.raises(RephoError, match="not a readable prior"):
        load_prior(_write(tmp_path / "obj.npz", meta=np.array([{"format": PRIOR_FORMAT}], dtype=object)))
    with pytest.raises(RephoError, match="meta.*missing"):
        load_prior(_write(tmp_path / "nometa.npz", x=np.zeros(2)))
    with pytest.raises(RephoError, match="format"):
        load_prior(_write(tmp_path / "fmt.npz", meta=np.array(json.dumps({"format": "other/1"}))))
    (tmp_path / "text.npz").write_text("not a zip")
    with pytest.raises(RephoError, match="not a readable prior"):
        load_prior(tmp_path / "text.npz")


def test_the_shipped_prior_loads_and_reproduces_its_actions():
    cfg = resolve("cpu")
    path = shipped_prior_path("cpu")
    assert path.stat().st_size < 4e6  # "a few MB at most"
    prior = load_prior(path)
    check_spaces(prior, policy_spaces(cfg), "test")  # the cpu preset's spaces: no error
    # recorded on another CPU: float32 sums in another order differ in the last bits (1e-6 on an
    # AMD EPYC against the Intel Xeon that made it); a wrong weight or observation is far off
    np.testing.assert_allclose(actor_means(prior.policy_state, prior.check_obs, cfg.rl), prior.check_actions,
                               rtol=1e-5, atol=1e-5)
    made = prior.meta["made"]
    assert made["preset"] == "cpu" and made["clips"] and made["commands"]
    trained_on = {c.split(".")[0] for c in made["clips"]}
    assert not trained_on & set(made["held_out_clips"])
    assert "/work" not in json.dumps(prior.meta) and "/root" not in json.dumps(prior.meta)


def test_the_shipped_prior_refuses_other_spaces_and_presets():
    prior = load_prior(shipped_prior_path("cpu"))
    with pytest.raises(RephoError, match=r"action\.mode: \"relative\" \(prior\) vs \"absolute\""):
        check_spaces(prior, policy_spaces(resolve("cpu", {"task.action.mode": "absolute"})), "--init prior")
    with pytest.raises(RephoError, match="cpu preset only"):
        shipped_prior_path("paper")


def test_train_and_recover_start_from_the_shipped_prior(tmp_path, capsys):
    from policy_checks import PRIOR_PARTS, assert_same_policy

    from repho.cli.main import main
    from repho.data.example import generate_example
    from repho.data.sequence import save
    from repho.pipeline.init_policy import init_policy_state
    from repho.rl.checkpoint import load_checkpoint

    seq = tmp_path / "ex.npz"
    save(generate_example().slice(0, 6), seq)
    small = ["--set", "rl.num_envs=2", "--set", "rl.horizon=4", "--set", "rl.minibatch_size=8"]
    assert main(["train", str(seq), "--out", str(tmp_path / "t"), "--init", "prior", "--epochs", "0", *small]) == 0
    assert main(["recover", str(seq), "--out", str(tmp_path / "r"), "--tracker", "ppo", "--init", "prior",
                 "--epochs", "0", "--no-video", *small]) == 0
    expected = init_policy_state("prior", resolve("cpu"))
    trained = load_checkpoint(tmp_path / "t" / "checkpoints" / "last.pt", restore_rng=False)["agents"]
    started = load_checkpoint(tmp_path / "r" / "checkpoints" / "last.pt", restore_rng=False)["agents"]
    assert "critic" not in expected  # a prior is the policy: the runs start their critics fresh
    assert_same_policy(expected, (trained["policy"], started["forward"], started["backward"]), PRIOR_PARTS)
    capsys.readouterr()
    assert main(["train", str(seq), "--out", str(tmp_path / "u"), "--init", "prior", "--set",
                 "task.action.fingers=reference"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("repho: error: --init prior: the prior's policy spaces differ") and "\n" not in err
    assert not (tmp_path / "u").exists()
