"""``repho scene``: export the compiled simulation scene of an input as MJCF for MuJoCo's viewer."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from repho.assets.scene import build_scene, export_mjcf
from repho.cli.commands_data import FORMAT_OPTION, HUMANOID_OPTION, OBJECT_MESH_OPTION, load_options
from repho.data.loaders.registry import load_sequence
from repho.presets import resolve


def register(app: typer.Typer) -> None:
    """Add the ``scene`` command."""

    @app.command("scene")
    def scene_cmd(
        input_path: Annotated[Path, typer.Argument(metavar="INPUT", help="Input file or folder.")],
        out: Annotated[Path, typer.Option("--out", help="MJCF file to write (meshes go beside it).")],
        preset: Annotated[str, typer.Option(help="Preset whose scene parameters to use.")] = "cpu",
        fmt: Annotated[Optional[str], FORMAT_OPTION] = None,
        object_mesh: Annotated[Optional[Path], OBJECT_MESH_OPTION] = None,
        humanoid: Annotated[Optional[Path], HUMANOID_OPTION] = None,
    ) -> None:
        """Write the humanoid + object + ground scene (Table S.1 mapped to MuJoCo) as MJCF.

        Open it with ``python -m mujoco.viewer --mjcf OUT``.
        """
        loaded = load_sequence(input_path, fmt, load_options(object_mesh, humanoid, None, None, None))
        scene = build_scene(loaded.sequence, resolve(preset).scene)
        export_mjcf(scene, out)
        typer.echo(
            f"wrote {out}: {scene.model.nbody - 1} bodies, {scene.model.nu} actuators, "
            f"human {scene.human_mass:.1f} kg, object {scene.object_mass:.2f} kg"
        )
