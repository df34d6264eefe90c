"""``repho inspect`` and ``repho convert``: read any supported input, report on it, write native."""

from __future__ import annotations

from pathlib import Path

import typer

from repho.cli.output import emit
from repho.data.loaders.registry import LoadOptions, load_sequence
from repho.data.sequence import save


BODY_MODELS = typer.Option(
    None, "--body-models", help="Folder with SMPLH_MALE/FEMALE .pkl/.npz (default: $REPHO_BODY_MODELS).")
UP_AXIS = typer.Option(None, "--up-axis", help="Up direction of a camera-frame input, e.g. -y or 0,-1,0.")
GROUND_HEIGHT = typer.Option(None, "--ground-height", help="Ground offset along the up axis (m, input frame).")


def camera_options(body_models: Path | None, up_axis: str | None, ground_height: float | None) -> LoadOptions:
    """LoadOptions of the camera-frame formats (docs/inputs.md)."""
    return LoadOptions(body_models=body_models, up_axis=up_axis, ground_height=ground_height)


def register(app: typer.Typer) -> None:
    """Add ``inspect`` and ``convert`` to the app."""

    @app.command("inspect")
    def inspect_cmd(
        input_path: Path = typer.Argument(..., metavar="INPUT", help="Input file or folder."),
        as_json: bool = typer.Option(False, "--json", help="Print JSON."),
        fmt: str = typer.Option(None, "--format", help="Force the input format."),
        body_models: Path = BODY_MODELS,
        up_axis: str = UP_AXIS,
        ground_height: float = GROUND_HEIGHT,
    ) -> None:
        """Describe an input sequence."""
        loaded = load_sequence(input_path, fmt, camera_options(body_models, up_axis, ground_height))
        seq = loaded.sequence
        emit({"format": loaded.format, "frames": seq.num_frames, "fps": seq.fps}, as_json)

    @app.command("convert")
    def convert_cmd(
        input_path: Path = typer.Argument(..., metavar="INPUT"),
        out: Path = typer.Argument(..., metavar="OUT.npz"),
        fmt: str = typer.Option(None, "--format", help="Force the input format."),
        body_models: Path = BODY_MODELS,
        up_axis: str = UP_AXIS,
        ground_height: float = GROUND_HEIGHT,
    ) -> None:
        """Convert an input sequence to repho's native .npz."""
        save(load_sequence(input_path, fmt, camera_options(body_models, up_axis, ground_height)).sequence, out)
