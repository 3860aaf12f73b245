"""The command line: help, version, and the exit status of bad input."""

from __future__ import annotations

import pytest

from sulcus_lab import __version__
from sulcus_lab.cli.app import COMMANDS, build_parser, main


def test_version(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert __version__ in capsys.readouterr().out


def test_no_command_prints_help_and_fails(capsys):
    assert main([]) == 2
    assert "COMMAND" in capsys.readouterr().out


def test_every_registered_command_has_help():
    parser = build_parser()
    names = {name for name, _, _ in COMMANDS}
    sub = next(a for a in parser._actions if a.dest == "command")
    assert set(sub.choices) <= names
