"""`timid reproduce`: run the notebooks with papermill and build the site."""

from timid.errors import NotBuiltError

HELP = "run the notebooks of a profile with papermill and build the site"


def add_arguments(parser) -> None:
    parser.add_argument("rest", nargs="*")


def run(args) -> int:
    raise NotBuiltError("being built")
