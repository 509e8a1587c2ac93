"""`timid predict`: frame-by-frame mistake probabilities for a video file."""

from timid.errors import NotBuiltError

HELP = "frame-by-frame mistake probabilities for a video file"


def add_arguments(parser) -> None:
    parser.add_argument("rest", nargs="*", help="arguments of the stage, once it is built")


def run(args) -> int:
    raise NotBuiltError("not built yet: this stage is the subject of issue #5")
