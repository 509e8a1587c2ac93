"""`timid extract`: extract video and prompt features of a dataset."""

from timid.errors import NotBuiltError

HELP = "extract video and prompt features of a dataset"


def add_arguments(parser) -> None:
    parser.add_argument("rest", nargs="*", help="arguments of the stage, once it is built")


def run(args) -> int:
    raise NotBuiltError("not built yet: this stage is the subject of issue #4")
