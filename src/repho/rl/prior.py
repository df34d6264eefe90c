"""Policy priors: a cloned pi_pre in a data-only file, and the one shipped with repho (``--init prior``).

The paper starts both policies from a pre-trained tracker pi_pre (Alg. 1 line 4, Alg. 2 line 7).
repho makes one by cloning the sampling tracker's demonstrations (``repho pretrain``,
docs/learning.md) and ships one, made from several shared clips by ``bench/make_prior.py``.

File format ``repho.prior/1``: one ``.npz`` read with ``allow_pickle=False`` (nothing in it can
import code), holding

| key | content |
|---|---|
| ``meta`` | JSON text: format, the policy's spaces (:func:`policy_spaces`), how it was made (clips, commands, figures) |
| ``actor/<name>`` | the actor's weights, float16 (half the size; the shipped prior's actions move by at most 7e-4 action units, ``meta["made"]["float16_action_change_max"]``) |
| ``normalizer/<name>`` | observation normaliser statistics, float64 |
| ``check/obs``, ``check/actions`` | a few observations and the actor's mean actions on them (float32 networks): a loaded prior must reproduce them |

A prior is the policy only: the critic is not stored (it would double the file, and PPO fits a
fresh one in 5-10 epochs, docs/learning.md), so a run started from a prior starts its critic
fresh. A prior only makes sense in the spaces it was trained in: :func:`check_spaces` refuses, in one
line, a run whose observation layout, action mode, control rate or networks differ.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import torch

from repho.errors import RephoError, input_error
from repho.rl.config import PPOConfig
from repho.rl.ppo import PPOAgent
from repho.task.env import action_dim
from repho.task.observations import observation_dim, observation_layout
from repho.utils.atomic import atomic_path
from repho.utils.config_json import to_dict

if TYPE_CHECKING:
    from repho.presets import RunConfig

PRIOR_FORMAT = "repho.prior/1"
"""Format string of a prior file's ``meta``."""

SHIPPED_NAME = "prior"
"""The ``--init`` value that means the prior shipped with repho for the run's preset."""

SHIPPED_FILES = {"cpu": "cpu.npz"}
"""Preset -> the shipped prior's file in ``repho/rl/priors/`` (the ``paper`` preset's larger networks
have none: its pi_pre needs the GPU budget of the paper)."""

NETWORKS = ("actor",)
"""The agent's networks stored in a prior (weights in float16)."""


@dataclass(frozen=True)
class Prior:
    """A loaded prior."""

    meta: dict[str, Any]
    """The file's ``meta`` (format, ``spaces``, ``made``: how it was made)."""
    policy_state: dict[str, Any]
    """A :meth:`repho.rl.ppo.PPOAgent.policy_state_dict` without the critic (float32 actor) to
    ``load_state_dict`` with ``policy_only=True``."""
    check_obs: np.ndarray
    """(n, obs_dim) float32 observations recorded with the prior."""
    check_actions: np.ndarray
    """(n, action_dim) float32 actor means on ``check_obs`` when the prior was written."""


def policy_spaces(cfg: RunConfig) -> dict[str, Any]:
    """What a policy's inputs and outputs mean under run config ``cfg``: observation layout and
    options, action dim and mode, control rate, network shapes (JSON values)."""
    rl = cfg.rl
    return {
        "observation_dim": observation_dim(cfg.task.observation),
        "observation_layout": [[name, int(a), int(b)] for name, a, b in observation_layout(cfg.task.observation)],
        "observation": to_dict(cfg.task.observation),
        "action_dim": action_dim(cfg.task.action),
        "action": to_dict(cfg.task.action),
        "control_dt": float(cfg.scene.timestep * cfg.sim.substeps),
        "networks": {"actor_hidden": list(rl.actor_hidden), "activation": rl.activation,
                     "normalize_observations": rl.normalize_observations,
                     "obs_clip": float(rl.obs_clip)},
    }


def space_differences(prior: dict[str, Any], run: dict[str, Any]) -> list[str]:
    """``key: prior value vs run value`` for every entry of two :func:`policy_spaces` that differs
    (nested dicts compared key by key); empty when they match."""
    out: list[str] = []
    for key in sorted(set(prior) | set(run)):
        a, b = prior.get(key), run.get(key)  # a key only one side has is a difference, shown as None
        if isinstance(a, dict) and isinstance(b, dict):
            out += [f"{key}.{d}" for d in space_differences(a, b)]
        elif _jsonable(a) != _jsonable(b):
            out.append(f"{key}: {_short(a)} (prior) vs {_short(b)} (this run)")
    return out


def check_spaces(prior: Prior, run_spaces: dict[str, Any], where: str) -> None:
    """Raise a one-line :class:`RephoError` when the run's spaces are not the prior's."""
    diff = space_differences(prior.meta["spaces"], run_spaces)
    if diff:
        more = f" (and {len(diff) - 1} more)" if len(diff) > 1 else ""
        raise RephoError(f"{where}: the prior's policy spaces differ from this run's: {diff[0]}{more}; run "
                         "without the --set values that change them, or make a prior for them (`repho pretrain`)")


def save_prior(path: str | Path, policy_state: dict[str, Any], spaces: dict[str, Any], made: dict[str, Any],
               check_obs: np.ndarray, check_actions: np.ndarray) -> None:
    """Write a prior file: the actor of ``policy_state`` in float16 and its normaliser (not its critic)."""

    arrays: dict[str, np.ndarray] = {}
    for net in NETWORKS:
        for name, tensor in policy_state[net].items():
            arrays[f"{net}/{name}"] = tensor.detach().cpu().numpy().astype(np.float16)
    for name, tensor in policy_state["normalizer"].items():
        arrays[f"normalizer/{name}"] = tensor.detach().cpu().numpy().astype(np.float64)
    meta = {"format": PRIOR_FORMAT, "spaces": spaces, "made": made}
    arrays["meta"] = np.array(json.dumps(meta))
    arrays["check/obs"] = np.asarray(check_obs, np.float32)
    arrays["check/actions"] = np.asarray(check_actions, np.float32)
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, **arrays)


def load_prior(path: str | Path) -> Prior:
    """Read a prior file (data only); a broken one is a one-line :class:`RephoError`."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except (OSError, ValueError) as exc:
        raise input_error(path, None, f"not a readable prior file ({exc})") from None
    if "meta" not in arrays:
        raise input_error(path, "meta", "missing: not a repho prior")
    try:
        meta = json.loads(str(arrays.pop("meta")))
    except json.JSONDecodeError as exc:
        raise input_error(path, "meta", f"not JSON ({exc})") from None
    if not isinstance(meta, dict) or meta.get("format") != PRIOR_FORMAT:
        raise input_error(path, "meta", f"format {meta.get('format') if isinstance(meta, dict) else meta!r}, "
                                        f"expected {PRIOR_FORMAT!r}")
    for key in ("spaces", "made"):
        if key not in meta:
            raise input_error(path, f"meta.{key}", "missing")
    spaces = meta["spaces"]
    parts: dict[str, dict[str, torch.Tensor]] = {net: {} for net in (*NETWORKS, "normalizer")}
    for key, value in arrays.items():
        group, _, name = key.partition("/")
        if group in parts:
            parts[group][name] = torch.from_numpy(value.astype(np.float64 if group == "normalizer" else np.float32))
    for group, tensors in parts.items():
        if not tensors:
            raise input_error(path, group, "no tensors")
    for key in ("check/obs", "check/actions"):
        if key not in arrays:
            raise input_error(path, key, "missing")
    state = {**parts, "obs_dim": int(spaces["observation_dim"]), "action_dim": int(spaces["action_dim"])}
    return Prior(meta, state, arrays["check/obs"], arrays["check/actions"])


def actor_means(policy_state: dict[str, Any], obs: np.ndarray, rl: PPOConfig, half: bool = True) -> np.ndarray:
    """(n, action_dim) float32 actor means of ``policy_state`` on raw observations ``obs``, with
    float32 networks (the same on every CPU); ``half``: its actor rounded to float16 first, as a
    prior stores it."""
    state = {key: policy_state[key] for key in ("normalizer", "obs_dim", "action_dim")}
    dtype = torch.float16 if half else torch.float32
    for net in NETWORKS:
        state[net] = {k: v.detach().cpu().to(dtype).to(torch.float32) for k, v in policy_state[net].items()}
    agent = PPOAgent(int(state["obs_dim"]), int(state["action_dim"]),
                     dataclasses.replace(rl, precision="float32", device="cpu"))
    agent.load_state_dict(state, policy_only=True)
    with torch.no_grad():
        x = torch.as_tensor(np.asarray(obs, np.float32))
        _, _, mean = agent.act(agent.normalize(x, update=False), deterministic=True)
    return mean.numpy().astype(np.float32)


def shipped_prior_path(preset: str) -> Path:
    """The file of the prior shipped for ``preset``; a preset without one is a one-line error."""
    if preset not in SHIPPED_FILES:
        raise RephoError(f"--init {SHIPPED_NAME}: repho ships a prior for the {', '.join(SHIPPED_FILES)} preset "
                         f"only, not {preset!r}; give a checkpoint (`repho pretrain`) instead")
    path = Path(str(resources.files("repho.rl") / "priors" / SHIPPED_FILES[preset]))
    if not path.is_file():
        raise RephoError(f"--init {SHIPPED_NAME}: {path.name} is missing from this installation of repho")
    return path


def is_shipped(init: str | Path) -> bool:
    """Whether an ``--init`` value names the shipped prior (the bare word ``prior``)."""
    return str(init) == SHIPPED_NAME


def _jsonable(value: Any) -> Any:
    """Tuples as lists, so a config's tuple equals the same values read back from JSON."""
    return json.loads(json.dumps(value))


def _short(value: Any) -> str:
    text = json.dumps(value)
    return text if len(text) <= 60 else text[:57] + "..."
