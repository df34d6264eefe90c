"""``repho inspect`` and ``repho convert``: read any supported input, report on it, write native.

The input options shared by every command that reads a sequence are declared once
(``*_OPTION`` below) and turned into a
:class:`~repho.data.loaders.registry.LoadOptions` by :func:`load_options` alone, so a new input
option is one new parameter there.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, Optional

import typer

from repho.cli.output import emit
from repho.data.loaders.registry import Loaded, LoadOptions, load_sequence
from repho.data.sequence import save

FORMAT_OPTION = typer.Option("--format", help="Input format (default: detected).")
OBJECT_MESH_OPTION = typer.Option("--object-mesh", help="Mesh file for the object (overrides the input's).")
HUMANOID_OPTION = typer.Option("--humanoid", help="Humanoid MJCF giving the skeleton of InterAct/PhysHOI files.")
BODY_MODELS_OPTION = typer.Option("--body-models", help="Folder with SMPL-H model files (default $REPHO_BODY_MODELS).")
UP_AXIS_OPTION = typer.Option("--up-axis", help="Up axis of a camera-frame input, e.g. -y (default: estimated).")
GROUND_HEIGHT_OPTION = typer.Option("--ground-height", help="Ground height along the up axis, input frame, metres (default: estimated).")


def load_options(
    object_mesh: Path | None,
    humanoid: Path | None,
    body_models: Path | None,
    up_axis: str | None,
    ground_height: float | None,
) -> LoadOptions:
    """The one place that turns command-line input options into :class:`LoadOptions`."""
    return LoadOptions(
        object_mesh=object_mesh, humanoid_xml=humanoid, body_models=body_models, up_axis=up_axis,
        ground_height=ground_height,
    )


def summary(loaded: Loaded) -> dict[str, Any]:
    """What ``inspect`` reports about a loaded sequence."""
    seq = loaded.sequence
    contact = seq.contact
    return {
        "format": loaded.format,
        "frames": seq.num_frames,
        "fps": seq.fps,
        "duration_s": round(seq.duration, 4),
        "object": seq.object_name,
        "mesh_vertices": int(seq.object_vertices.shape[0]),
        "mesh_faces": int(seq.object_faces.shape[0]),
        "mesh_source": None if loaded.object_mesh_source is None else str(loaded.object_mesh_source),
        "contact_frames_left": None if contact is None else int(contact[:, 0].sum()),
        "contact_frames_right": None if contact is None else int(contact[:, 1].sum()),
        "warnings": list(loaded.warnings),
    }


def _text(info: dict[str, Any]) -> list[str]:
    contact = (
        "none stored" if info["contact_frames_left"] is None
        else f"left {info['contact_frames_left']}, right {info['contact_frames_right']} of {info['frames']} frames"
    )
    lines = [
        f"format:   {info['format']}",
        f"frames:   {info['frames']} at {info['fps']:g} fps ({info['duration_s']:.2f} s)",
        f"object:   {info['object']} (mesh {info['mesh_vertices']} vertices, {info['mesh_faces']} faces)",
        f"contact:  {contact}",
    ]
    lines += [f"warning:  {w}" for w in info["warnings"]]
    return lines


def register(app: typer.Typer) -> None:
    """Add ``inspect`` and ``convert`` to the app."""

    @app.command("inspect")
    def inspect_cmd(
        input_path: Annotated[Path, typer.Argument(metavar="INPUT", help="Input file or folder.")],
        as_json: Annotated[bool, typer.Option("--json", help="Print JSON.")] = False,
        fmt: Annotated[Optional[str], FORMAT_OPTION] = None,
        object_mesh: Annotated[Optional[Path], OBJECT_MESH_OPTION] = None,
        humanoid: Annotated[Optional[Path], HUMANOID_OPTION] = None,
        body_models: Annotated[Optional[Path], BODY_MODELS_OPTION] = None,
        up_axis: Annotated[Optional[str], UP_AXIS_OPTION] = None,
        ground_height: Annotated[Optional[float], GROUND_HEIGHT_OPTION] = None,
    ) -> None:
        """Describe an input sequence: format, frames, fps, object mesh, hand contact, warnings."""
        info = summary(load_sequence(input_path, fmt, load_options(object_mesh, humanoid, body_models, up_axis, ground_height)))
        emit(info, as_json, _text(info))

    @app.command("convert")
    def convert_cmd(
        input_path: Annotated[Path, typer.Argument(metavar="INPUT", help="Input file or folder.")],
        out: Annotated[Path, typer.Argument(metavar="OUT.npz", help="Native file to write.")],
        fmt: Annotated[Optional[str], FORMAT_OPTION] = None,
        object_mesh: Annotated[Optional[Path], OBJECT_MESH_OPTION] = None,
        humanoid: Annotated[Optional[Path], HUMANOID_OPTION] = None,
        body_models: Annotated[Optional[Path], BODY_MODELS_OPTION] = None,
        up_axis: Annotated[Optional[str], UP_AXIS_OPTION] = None,
        ground_height: Annotated[Optional[float], GROUND_HEIGHT_OPTION] = None,
    ) -> None:
        """Convert an input sequence to repho's native .npz (written atomically)."""
        loaded = load_sequence(input_path, fmt, load_options(object_mesh, humanoid, body_models, up_axis, ground_height))
        save(loaded.sequence, out)
        for w in loaded.warnings:
            typer.echo(f"repho: warning: {w}", err=True)
        typer.echo(f"wrote {out} ({loaded.format}, {loaded.sequence.num_frames} frames)")
