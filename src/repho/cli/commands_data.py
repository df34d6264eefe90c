"""``repho inspect`` and ``repho convert``: read any supported input, report on it, write native."""

from __future__ import annotations

from pathlib import Path

import typer

from repho.cli.output import emit
from repho.data.loaders.registry import LoadOptions, load_sequence
from repho.data.sequence import save


def register(app: typer.Typer) -> None:
    """Add ``inspect`` and ``convert`` to the app."""

    @app.command("inspect")
    def inspect_cmd(
        input_path: Path = typer.Argument(..., metavar="INPUT", help="Input file or folder."),
        as_json: bool = typer.Option(False, "--json", help="Print JSON."),
        fmt: str = typer.Option(None, "--format", help="Force the input format."),
    ) -> None:
        """Describe an input sequence."""
        loaded = load_sequence(input_path, fmt, LoadOptions())
        seq = loaded.sequence
        emit({"format": loaded.format, "frames": seq.num_frames, "fps": seq.fps}, as_json)

    @app.command("convert")
    def convert_cmd(
        input_path: Path = typer.Argument(..., metavar="INPUT"),
        out: Path = typer.Argument(..., metavar="OUT.npz"),
        fmt: str = typer.Option(None, "--format", help="Force the input format."),
    ) -> None:
        """Convert an input sequence to repho's native .npz."""
        save(load_sequence(input_path, fmt, LoadOptions()).sequence, out)
