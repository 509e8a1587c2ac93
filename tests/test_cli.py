"""The `timid` command: help for every subcommand, one-line errors with exit code 2."""

import subprocess
import sys
from pathlib import Path

import pytest

from timid.cli import COMMANDS, main

TIMID = str(Path(sys.executable).with_name("timid"))


def test_console_script_help_lists_every_subcommand():
    result = subprocess.run([TIMID, "--help"], capture_output=True, text=True)
    assert result.returncode == 0
    for name in COMMANDS:
        assert name in result.stdout


@pytest.mark.parametrize("name", COMMANDS)
def test_each_subcommand_has_help(name, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main([name, "--help"])
    assert exit_info.value.code == 0
    assert "usage: timid " + name in capsys.readouterr().out


def test_unknown_profile_is_a_one_line_error_with_exit_code_2():
    result = subprocess.run([TIMID, "reproduce", "--profile", "huge"], capture_output=True, text=True)
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "unknown profile 'huge'" in lines[0]


def test_unknown_notebook_is_a_one_line_error_with_exit_code_2():
    result = subprocess.run([TIMID, "reproduce", "--profile", "tiny", "--only", "99_nothing"],
                            capture_output=True, text=True)
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "unknown notebook '99_nothing'" in lines[0]
