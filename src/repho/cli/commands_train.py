"""``repho config``: print a resolved preset."""

from __future__ import annotations

import sys

import typer

from repho.cli.output import emit
from repho.presets import PRESETS, parse_overrides, resolve, to_json
from repho.utils.config_json import to_dict

SET_HELP = "Override one config value, KEY=VALUE with a dotted key (e.g. rl.num_envs=32); repeatable."


def register(app: typer.Typer) -> None:
    """Add ``config`` to the app."""

    @app.command("config")
    def config_cmd(
        preset: str = typer.Option("cpu", "--preset", help=f"One of {', '.join(PRESETS)}."),
        overrides: list[str] = typer.Option([], "--set", help=SET_HELP),
        as_json: bool = typer.Option(False, "--json", help="Print JSON (the run folder's config.json)."),
    ) -> None:
        """Print the resolved configuration of a preset."""
        cfg = resolve(preset, parse_overrides(overrides))
        if as_json:
            sys.stdout.write(to_json(cfg))
            return
        emit({}, False, [f"{k}: {v}" for k, v in _flatten(to_dict(cfg)).items()])


def _flatten(data: dict, prefix: str = "") -> dict:
    out = {}
    for key, value in data.items():
        if isinstance(value, dict):
            out.update(_flatten(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out
