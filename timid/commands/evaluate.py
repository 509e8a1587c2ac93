"""`timid evaluate`: evaluate a checkpoint on a dataset's test split."""

from timid.errors import NotBuiltError

HELP = "evaluate a checkpoint on a dataset's test split"


def add_arguments(parser) -> None:
    parser.add_argument("rest", nargs="*", help="arguments of the stage, once it is built")


def run(args) -> int:
    raise NotBuiltError("not built yet: this stage is the subject of issue #5")
