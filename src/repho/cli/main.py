"""The ``repho`` command: one sub-command per module under :mod:`repho.cli`.

User errors (:class:`repho.errors.RephoError`) are printed as one line ``repho: error: ...`` with
exit status 2; Ctrl-C exits with 130. SIGTERM (what SLURM and other schedulers send before they
stop a job) is handled as Ctrl-C, so ``repho train`` / ``repho recover`` save a checkpoint that
``--resume`` continues. Each ``commands_*`` module exposes ``register(app)``.
"""

from __future__ import annotations

import importlib
import os
import signal
import sys

import typer

from repho.errors import RephoError

COMMAND_MODULES = (
    "repho.cli.commands_data",
    "repho.cli.commands_example",
    "repho.cli.commands_scene",
    "repho.cli.commands_train",
    "repho.cli.commands_eval",
    "repho.cli.commands_sim",
    "repho.cli.commands_recover",
    "repho.cli.commands_track",
)
"""Modules that add sub-commands; each has ``register(app: typer.Typer) -> None``."""


def build_app() -> typer.Typer:
    """The typer application with every registered sub-command."""
    app = typer.Typer(
        name="repho",
        help="Recover physically plausible human-object interactions (RePHO) with MuJoCo.",
        no_args_is_help=True,
        add_completion=False,
        pretty_exceptions_enable=False,
    )
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(app)
    return app


RUNTIME_ENV_DEFAULTS = {
    # Headless rendering (replay/recover videos): MuJoCo reads this when it is first imported.
    # EGL works on a GPU and through Mesa on CPU machines; set MUJOCO_GL=osmesa to use OSMesa.
    "MUJOCO_GL": "egl",
    # PyTorch's OpenMP threads otherwise spin after each policy forward pass and steal the cores
    # the MuJoCo workers need (measured in the env-step benchmark).
    "OMP_WAIT_POLICY": "PASSIVE",
}
"""Environment defaults the CLI sets before it imports MuJoCo or PyTorch (a user's value wins)."""


def main(argv: list[str] | None = None) -> int:
    """Entry point of the console script; returns the exit status."""
    for key, value in RUNTIME_ENV_DEFAULTS.items():
        os.environ.setdefault(key, value)
    app = build_app()
    previous_term = _sigterm_as_ctrl_c()
    try:
        status = app(args=argv, standalone_mode=False)
        # typer >= 0.16 turns Ctrl-C into Exit(130) and, outside standalone mode, returns the code
        if status == 130:
            print("repho: interrupted", file=sys.stderr)
        if isinstance(status, int) and status != 0:
            return status
    except RephoError as exc:
        print(f"repho: error: {exc}".replace("\n", " "), file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("repho: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # click usage errors arrive here in non-standalone mode
        import click

        if isinstance(exc, click.ClickException):
            exc.show()
            return exc.exit_code
        if isinstance(exc, click.exceptions.Exit):
            return exc.exit_code
        if isinstance(exc, click.exceptions.Abort):
            return 130
        raise
    finally:
        if previous_term is not None:
            signal.signal(signal.SIGTERM, previous_term)
    return 0


def _sigterm_as_ctrl_c():
    """Make SIGTERM raise KeyboardInterrupt (as Ctrl-C does); returns the previous handler, or
    None when signals cannot be set here (not the main thread)."""
    try:
        return signal.signal(signal.SIGTERM, signal.default_int_handler)
    except ValueError:
        return None


if __name__ == "__main__":
    sys.exit(main())
