"""Errors the CLI reports as one line instead of a traceback, each with its exit code."""


class TimidError(Exception):
    """Bad input or state the user can fix: the message names the file or value."""

    exit_code = 2


class NotBuiltError(TimidError):
    """A subcommand whose stage has not been built yet."""

    exit_code = 3
