"""The ``nimc`` dispatcher: lazy sub-commands, -V, no command, and docs/cli.md in step."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from nimc_toolbox import __version__
from nimc_toolbox.cli import _COMMANDS, build_parser, main

ROOT = Path(__file__).resolve().parents[1]


def _choices(parser) -> dict[str, str]:
    sub = next(a for a in parser._actions if a.dest == "command")
    return {c.dest: c.help for c in sub._choices_actions}


def test_the_dispatch_table_is_what_the_command_modules_define():
    # the help line of each lazy stub is the one the command's own add_parser gives
    assert _choices(build_parser()) == {name: line for name, (_, line) in _COMMANDS.items()}


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run(
        [sys.executable, "-m", "nimc_toolbox.cli", *args],
        capture_output=True,
        text=True,
        env=env,
        check=False,
    )


def test_help_and_version_import_no_command():
    probe = (
        "import sys; from nimc_toolbox.cli import main\n"
        "try:\n    main(['--help'])\nexcept SystemExit:\n    pass\n"
        "print(sorted(m for m in sys.modules if m.startswith(('nimc_toolbox.', 'casadi', "
        "'control', 'matplotlib'))), file=sys.stderr)"
    )
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    out = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, env=env, check=True
    )
    assert "usage: nimc" in out.stdout
    loaded = eval(out.stderr.strip().splitlines()[-1])  # a list literal we printed
    assert loaded == [
        "nimc_toolbox._solver_log",
        "nimc_toolbox._version",
        "nimc_toolbox.cli",
        "nimc_toolbox.cli._interrupt",  # the standard library's signal only
        "nimc_toolbox.exceptions",
    ]
    for flag in ("-V", "--version"):
        done = _run(flag)
        assert done.returncode == 0 and done.stdout.strip() == f"nimc_toolbox {__version__}"


def test_no_command_prints_help_on_stderr_and_exits_2():
    done = _run()
    assert done.returncode == 2
    assert done.stdout == "" and "usage: nimc" in done.stderr
    assert all(name in done.stderr for name in _COMMANDS)


def test_a_command_builds_only_its_own_parser(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["filter", "--help"])
    assert exc.value.code == 0
    assert "--overshoot" in capsys.readouterr().out


def test_an_unknown_command_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["nosuch"])
    assert exc.value.code == 2
    assert "invalid choice: 'nosuch'" in capsys.readouterr().err


def test_docs_cli_page_has_every_command_and_no_other():
    page = (ROOT / "docs" / "cli.md").read_text()
    headed = set(re.findall(r"^## `nimc (\w+)`", page, flags=re.MULTILINE))
    helped = set(re.findall(r"^```\{nimc-help\} (\w+)", page, flags=re.MULTILINE))
    assert headed == helped == set(_COMMANDS), (headed, helped)
