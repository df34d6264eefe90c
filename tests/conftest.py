"""Shared pytest set-up: the test report names the typer version the CLI tests ran with."""

from importlib.metadata import version


def pytest_report_header() -> list[str]:
    """One header line: typer's version (the README's set-up resolves it from pyproject's range)."""
    return [f"typer {version('typer')}"]
