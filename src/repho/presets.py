"""Named run presets composing every stage's config: ``paper`` (the tables exactly) and ``cpu``
(the same method scaled to 2 cores; each stage's ``cpu()`` gives the reason for every change).

``resolve(name, overrides)`` gives a :class:`RunConfig`; ``overrides`` are dotted keys such as
``{"rl.num_envs": 64, "task.termination.max_episode_length": 200}`` (CLI ``--set KEY=VALUE``, the
value read as JSON when it parses, else as a string). A run folder stores :func:`to_json`.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from repho.assets.config import SceneConfig
from repho.control.config import TrackerConfig
from repho.data.config import InputConfig
from repho.errors import RephoError
from repho.recovery.config import RecoveryConfig, SearchRecoveryConfig
from repho.rl.config import PPOConfig
from repho.sim.config import SimConfig
from repho.task.config import TaskConfig
from repho.utils.config_json import coerce, from_dict, to_dict

PRESETS = ("paper", "cpu")
"""Preset names."""

SCHEMA = "repho.run_config/1"
"""Schema string of :func:`to_json` output."""


@dataclass(frozen=True)
class RunConfig:
    """Every stage's configuration for one run."""

    preset: str
    """Preset the config was resolved from (overrides come on top)."""
    input: InputConfig
    """How the input is prepared for simulation (low-pass, levelling on the feet; off in ``paper``)."""
    scene: SceneConfig
    """Humanoid + object + ground MJCF, Table S.1 physics parameters."""
    sim: SimConfig
    """Batched simulator stepping (substeps, threads, explosion guard)."""
    task: TaskConfig
    """Tracking env: rewards (Table S.2), terminations (S.6), observations, actions."""
    rl: PPOConfig
    """PPO and the runner (Table S.3)."""
    recovery: RecoveryConfig
    """Adaptive sampling, buffers, dual propagation (S.3, Alg. 2/3)."""
    control: TrackerConfig
    """The sampling tracker (``repho track``): elites, samples, offsets, cost weights."""
    search_recovery: SearchRecoveryConfig
    """The recovery on the sampling tracker (``repho recover --tracker sampling``): epochs, budget."""

    def __post_init__(self) -> None:
        if self.rl.max_episode_length != self.task.termination.max_episode_length:
            raise RephoError(
                "config: rl.max_episode_length and task.termination.max_episode_length differ "
                f"({self.rl.max_episode_length} vs {self.task.termination.max_episode_length}); set both"
            )


STAGES: dict[str, type] = {
    "input": InputConfig, "scene": SceneConfig, "sim": SimConfig, "task": TaskConfig, "rl": PPOConfig, "recovery": RecoveryConfig,
    "control": TrackerConfig, "search_recovery": SearchRecoveryConfig,
}
"""RunConfig field -> stage config class. A class with ``paper()`` / ``cpu()`` gives each preset
from them (every stage has both); a class without them would be the same in every preset."""


def preset(name: str) -> RunConfig:
    """The named preset without overrides."""
    if name not in PRESETS:
        raise RephoError(f"config: preset: unknown {name!r}; choose one of {list(PRESETS)}")
    return RunConfig(preset=name, **{field: _stage_preset(cls, name) for field, cls in STAGES.items()})


def _stage_preset(cls: type, name: str) -> Any:
    if hasattr(cls, "paper") and hasattr(cls, "cpu"):
        return getattr(cls, name)()
    return cls()


def resolve(name: str, overrides: Mapping[str, Any] | None = None) -> RunConfig:
    """The preset ``name`` with dotted-key ``overrides`` applied (each type-checked)."""
    data = to_dict(preset(name))
    for key, value in (overrides or {}).items():
        _set_dotted(data, key, value)
    return from_dict(RunConfig, data, "config")


def overrides_differing(cfg: RunConfig, overrides: Mapping[str, Any]) -> list[str]:
    """The dotted keys of ``overrides`` whose value differs from ``cfg``'s (a ``--set`` given again
    on ``--resume`` with the stored value is not a change); an unknown key raises ``RephoError``."""
    stored = to_dict(cfg)
    changed = to_dict(from_dict(RunConfig, _with_overrides(stored, overrides), "config"))
    out = []
    for key in overrides:
        a, b = stored, changed
        for part in key.split("."):
            a, b = a[part], b[part]
        if a != b:
            out.append(key)
    return out


def _with_overrides(data: dict[str, Any], overrides: Mapping[str, Any]) -> dict[str, Any]:
    copy = json.loads(json.dumps(data))
    for key, value in overrides.items():
        _set_dotted(copy, key, value)
    return copy


def parse_overrides(items: list[str]) -> dict[str, Any]:
    """``["rl.num_envs=64", "task.action.mode=relative"]`` -> dict; values parsed as JSON when possible."""
    out: dict[str, Any] = {}
    for item in items:
        key, sep, text = item.partition("=")
        if not sep or not key:
            raise RephoError(f"config: --set: {item!r} is not KEY=VALUE")
        try:
            out[key] = json.loads(text)
        except json.JSONDecodeError:
            out[key] = text
    return out


def _set_dotted(data: dict[str, Any], key: str, value: Any) -> None:
    node = data
    parts = key.split(".")
    for i, part in enumerate(parts):
        if not isinstance(node, dict) or part not in node:
            known = sorted(node) if isinstance(node, dict) else []
            raise RephoError(f"config: {'.'.join(parts[:i + 1])}: no such key; known here: {known}")
        if i == len(parts) - 1:
            node[part] = value
        else:
            node = node[part]


def to_json(cfg: RunConfig) -> str:
    """The config as indented JSON with a schema string."""
    return json.dumps({"schema": SCHEMA, **to_dict(cfg)}, indent=2) + "\n"


def config_sections(text: str, source: str = "config") -> dict[str, Any]:
    """The stage sections of :func:`to_json` output, by name (JSON and schema checked, the
    sections themselves not parsed yet)."""
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise RephoError(f"{source}: not JSON ({exc})") from exc
    if not isinstance(data, dict) or data.pop("schema", None) != SCHEMA:
        raise RephoError(f"{source}: schema: expected {SCHEMA!r}")
    return data


def from_json(text: str, source: str = "config") -> RunConfig:
    """Parse :func:`to_json` output (strict: unknown or missing keys are errors)."""
    return from_dict(RunConfig, config_sections(text, source), source)


def replace_stage(cfg: RunConfig, **stages: Any) -> RunConfig:
    """A copy with whole stage configs swapped (validated again)."""
    for field, value in stages.items():
        coerce(to_dict(value), STAGES[field], f"config.{field}")
    return dataclasses.replace(cfg, **stages)
