"""``repho evaluate`` (and, when their pipelines exist, ``repho benchmark`` / ``repho batch``)."""

from __future__ import annotations

from pathlib import Path

import typer

from repho.cli.output import emit


def _fmt(value: object) -> str:
    return f"{value:.3f}" if isinstance(value, float) else str(value)


def register(app: typer.Typer) -> None:
    """Add ``evaluate`` to the app."""

    @app.command("evaluate")
    def evaluate_cmd(
        pred: Path = typer.Argument(..., metavar="PRED", help="A finished run folder or a sequence file."),
        gt: Path = typer.Option(None, "--gt", help="Ground-truth sequence for the 3D metrics."),
        ref: Path = typer.Option(None, "--ref", help="Kinematic reference for the S.6 failure rules "
                                 "(default: the run's input; for a plain file --gt, else the file itself)."),
        as_json: bool = typer.Option(False, "--json", help="Print JSON."),
    ) -> None:
        """Success (SR-F, segments), 3D accuracy vs --gt and physical plausibility of one result."""
        from repho.pipeline.evaluate import evaluate_path, summary

        payload = summary(evaluate_path(pred, gt, ref))
        lines = [f"{k}: {_fmt(v)}" for k, v in payload.items() if k != "failures"]
        emit(payload, as_json, lines)
