"""The bard-lab dispatcher: every subcommand exists and has --help."""

from __future__ import annotations

import subprocess
import sys

import pytest

from bard_lab.cli import COMMANDS, build_parser, main


def test_every_command_is_available():
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    for name in COMMANDS:
        p = sub.choices[name]
        problem = p.get_default("_unavailable")
        assert problem is None, f"bard-lab {name}: {problem}"


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_command_help(name, capsys):
    with pytest.raises(SystemExit) as exc:
        main([name, "--help"])
    assert exc.value.code == 0
    assert f"bard-lab {name}" in capsys.readouterr().out


def test_no_command_prints_help_and_fails(capsys):
    assert main([]) == 2
    assert "COMMAND" in capsys.readouterr().out


def test_unknown_command_is_a_usage_error():
    proc = subprocess.run(
        [sys.executable, "-m", "bard_lab.cli", "fly"], capture_output=True, text=True
    )
    assert proc.returncode == 2
    assert "invalid choice" in proc.stderr
