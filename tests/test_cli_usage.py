"""Usage mistakes (issue #17): the usage line and one error line, exit status 2, never a traceback.

Typer prints these itself (standalone mode), as a plain ``Error: ...`` line or, with rich, the same
line in a box; the helpers below read both. Choice-like values (``--preset``, ``--noise``,
``--format``) and ``--set KEY=VALUE`` are checked by repho and end in one ``repho: error:`` line.
"""

import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest
import typer

import repho
from repho.cli.main import build_app, main, run
from repho.errors import RephoError

BOX = re.compile(r"[\u2500-\u257f]")  # rich's box-drawing characters around the error
USAGE_ERRORS = [
    # (argv, usage line or None where click prints none, pattern of the one error line: click's wording
    # differs a little between versions, e.g. "No such option: --bogus" and "No such option '--bogus'.")
    (["nosuchcommand"], "Usage: repho [OPTIONS] COMMAND", "No such command 'nosuchcommand'"),
    (["inspect"], "Usage: repho inspect [OPTIONS]", "Missing argument 'INPUT'"),
    (["inspect", "--bogus", "x.npz"], "Usage: repho inspect [OPTIONS]", "No such option:? '?--bogus"),
    (["train", "x.npz", "--out", "r", "--epochs", "abc"], "Usage: repho train [OPTIONS]", "Invalid value for '--epochs'"),
    (["bench", "--steps", "0"], "Usage: repho bench [OPTIONS]", "Invalid value for '--steps'"),  # int below min=1
    (["benchmark", "--clips", "a.npz", "--out", "r", "--budget", "soon"], "Usage: repho benchmark [OPTIONS]",
     "Invalid value for '--budget'"),  # float
    (["example", "--out"], None, "Option '--out' requires an argument"),  # path
    (["inspect", "--json=yes", "x.npz"], None, "Option '--json' does not take a value"),  # flag
    (["evaluate"], "Usage: repho evaluate [OPTIONS]", "Missing argument 'PRED'"),
]
ISSUE_ROWS = USAGE_ERRORS[:4]
"""The table of issue #17 (bare ``repho`` aside), run through the console script as users type them."""
REPHO_ERRORS = [
    (["config", "--preset", "nope"], "preset: unknown 'nope'"),  # choice
    (["config", "--set", "rl.num_envs"], "'rl.num_envs' is not KEY=VALUE"),  # list of KEY=VALUE
    (["inspect", "nofile.npz"], "nofile.npz: not found"),  # path to nothing
]


def _ids(rows: list[tuple]) -> list[str]:
    """Test ids: the command line of each row."""
    return [" ".join(row[0]) for row in rows]


def _flat(text: str) -> str:
    """``text`` without rich's box and with every run of white space one space."""
    return " ".join(BOX.sub(" ", text).split())


def _assert_usage_error(status: int, out: str, usage: str | None, message: str) -> None:
    assert status == 2, out
    assert "Traceback" not in out, out
    assert re.search(message, _flat(out)), out
    assert _flat(out).count("Error") == 1, out
    if usage is not None:
        assert usage in out, out


def _repho(*args: str) -> tuple[int, str]:
    """Run the ``repho`` console script on the repho being tested; (exit status, stdout + stderr)."""
    script = shutil.which("repho")
    if script is None:
        pytest.skip("no repho console script on PATH (pip install -e . makes one)")
    source = str(Path(repho.__file__).resolve().parents[1])
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [source, os.environ.get("PYTHONPATH")]))}
    proc = subprocess.run([script, *args], capture_output=True, text=True, env=env, timeout=120)
    return proc.returncode, proc.stdout + proc.stderr


@pytest.mark.parametrize("argv,usage,message", ISSUE_ROWS, ids=_ids(ISSUE_ROWS))
def test_console_script_usage_errors(argv, usage, message):
    _assert_usage_error(*_repho(*argv), usage, message)


def test_console_script_alone_prints_the_help():
    status, out = _repho()
    assert status in (0, 2) and "Traceback" not in out, out
    assert "Usage: repho [OPTIONS] COMMAND" in out and "inspect" in out and "train" in out


def test_console_script_user_error_is_one_line():
    status, out = _repho("config", "--set", "abc")
    assert status == 2 and out.strip().splitlines() == ["repho: error: config: --set: 'abc' is not KEY=VALUE"]


@pytest.mark.parametrize("argv,usage,message", USAGE_ERRORS, ids=_ids(USAGE_ERRORS))
def test_usage_errors(argv, usage, message, capsys):
    status = main(argv)
    captured = capsys.readouterr()
    _assert_usage_error(status, captured.out + captured.err, usage, message)


def test_alone_prints_the_help(capsys):
    status = main([])
    captured = capsys.readouterr()
    out = captured.out + captured.err
    assert status in (0, 2) and "Traceback" not in out
    assert "Usage: repho [OPTIONS] COMMAND" in out and "recover" in out


@pytest.mark.parametrize("argv,message", REPHO_ERRORS, ids=_ids(REPHO_ERRORS))
def test_repho_errors_are_one_line(argv, message, capsys):
    assert main(argv) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("repho: error:") and message in lines[0], captured.err


def _app_with(command) -> typer.Typer:
    """The repho app plus one extra command ``probe``."""
    app = build_app()
    app.command("probe")(command)
    return app


def test_ctrl_c_in_a_command_exits_130(capsys):
    def probe() -> None:
        raise KeyboardInterrupt

    assert run(_app_with(probe), ["probe"]) == 130
    assert capsys.readouterr().err.strip().splitlines()[-1] == "repho: interrupted"


def test_exit_codes_of_a_command(capsys):
    def probe(code: int = typer.Option(0, "--code"), returned: bool = typer.Option(False, "--returned")) -> int:
        if returned:
            return code
        raise typer.Exit(code)

    app = _app_with(probe)
    assert run(app, ["probe", "--code", "0"]) == 0
    assert run(app, ["probe", "--code", "3"]) == 3
    assert run(app, ["probe", "--code", "5", "--returned"]) == 5
    assert run(app, ["probe", "--returned"]) == 0
    assert capsys.readouterr().err == ""


def test_repho_error_in_a_command_is_one_line(capsys):
    def probe() -> None:
        raise RephoError("x.npz: fps: must be positive\n(got -1)")

    assert run(_app_with(probe), ["probe"]) == 2
    assert capsys.readouterr().err == "repho: error: x.npz: fps: must be positive (got -1)\n"


def test_a_bug_keeps_its_traceback():
    def probe() -> None:
        raise ZeroDivisionError("a bug")

    with pytest.raises(ZeroDivisionError):
        run(_app_with(probe), ["probe"])
