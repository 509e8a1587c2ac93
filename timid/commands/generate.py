"""`timid generate`: create the simulated dataset of a profile."""

from timid.errors import NotBuiltError

HELP = "create the simulated dataset of a profile"


def add_arguments(parser) -> None:
    parser.add_argument("rest", nargs="*", help="arguments of the stage, once it is built")


def run(args) -> int:
    raise NotBuiltError("not built yet: this stage is the subject of issue #3")
