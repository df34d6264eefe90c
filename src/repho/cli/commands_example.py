"""``repho example``: write the built-in example sequence (no downloaded or licensed file needed)."""

from __future__ import annotations

from pathlib import Path

import typer

from repho.data.example import ExampleConfig, generate_example
from repho.data.sequence import save


def register(app: typer.Typer) -> None:
    """Add the ``example`` command."""

    @app.command("example")
    def example(
        out: Path = typer.Option(..., "--out", help="Output .npz (native repho file)."),
        seed: int = typer.Option(0, help="0 = the documented default; other seeds perturb it slightly."),
    ) -> None:
        """Write the built-in HOI example: walk to a box, squat, lift, carry, put it down."""
        seq = generate_example(ExampleConfig(seed=seed))
        save(seq, out)
        print(f"wrote {out}: {seq.num_frames} frames at {seq.fps:g} fps ({seq.duration:.1f} s), object {seq.object_name}")
