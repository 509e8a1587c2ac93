"""Subcommands of the ``timid`` CLI, one module each (see :mod:`timid.cli`)."""

import argparse

from timid.profiles import PROFILES


def add_profile_argument(parser: argparse.ArgumentParser, default: str = "default") -> None:
    """``--profile`` accepting any name, so an unknown one gets the CLI's one-line error."""
    parser.add_argument("--profile", default=default, metavar="NAME",
                        help=f"size profile ({', '.join(PROFILES)}; default: {default})")


def add_data_root_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--data-root", default=None, metavar="DIR",
                        help="data root (default: $TIMID_DATA or ./data)")
