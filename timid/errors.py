"""Errors the CLI reports as one line (exit code 2) instead of a traceback."""


class TimidError(Exception):
    """Bad input or state the user can fix: the message names the file or value."""


class NotBuiltError(TimidError):
    """A subcommand whose stage has not been built yet."""
