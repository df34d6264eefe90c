"""The ``repho`` command: one sub-command per module under :mod:`repho.cli`.

User errors (:class:`repho.errors.RephoError`) are printed as one line ``repho: error: ...`` with
exit status 2; Ctrl-C exits with 130. SIGTERM (what SLURM and other schedulers send before they
stop a job) is handled as Ctrl-C, so ``repho train`` / ``repho recover`` save a checkpoint that
``--resume`` continues. Each ``commands_*`` module exposes ``register(app)``.

The app runs in typer's standalone mode: typer itself prints usage mistakes (unknown command or
option, missing argument, unparsable value) as the usage line and the error, and exits with 2.
Nothing here names typer's or click's exception classes: typer 0.26 moved click inside typer
(``typer._click``), and a handler written for ``click.ClickException`` let those errors through.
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
    "repho.cli.commands_pretrain",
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
        result_callback=_exit_with_returned_status,
    )
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(app)
    return app


def _exit_with_returned_status(value: object) -> None:
    """A command that returns a non-zero int exits with it (standalone mode ignores return values)."""
    if isinstance(value, int) and not isinstance(value, bool) and value != 0:
        raise typer.Exit(value)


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
    return run(build_app(), argv)


INTERRUPTED = 130
"""Exit status after Ctrl-C or SIGTERM (128 + SIGINT, as shells report it)."""


def run(app: typer.Typer, argv: list[str] | None) -> int:
    """Run ``app`` on ``argv`` (default ``sys.argv[1:]``) in standalone mode; returns the exit status."""
    previous_term = _sigterm_as_ctrl_c()
    try:
        app(args=argv, prog_name="repho", standalone_mode=True)
    except SystemExit as exc:
        status = _status_of(exc)
    except RephoError as exc:
        print(f"repho: error: {exc}".replace("\n", " "), file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # before typer took over (while it builds the command line)
        status = INTERRUPTED
    else:
        status = 0
    finally:
        if previous_term is not None:
            signal.signal(signal.SIGTERM, previous_term)
    # typer (>= 0.15) turns Ctrl-C inside a command into exit status 130 without a message
    if status == INTERRUPTED:
        print("repho: interrupted", file=sys.stderr)
    return status


def _status_of(exc: SystemExit) -> int:
    """The exit status ``sys.exit(code)`` gives the shell: None is 0, a message is printed and 1."""
    if exc.code is None or isinstance(exc.code, int):
        return exc.code or 0
    print(exc.code, file=sys.stderr)
    return 1


def _sigterm_as_ctrl_c():
    """Make SIGTERM raise KeyboardInterrupt (as Ctrl-C does); returns the previous handler, or
    None when signals cannot be set here (not the main thread)."""
    try:
        return signal.signal(signal.SIGTERM, signal.default_int_handler)
    except ValueError:
        return None


if __name__ == "__main__":
    sys.exit(main())
