"""`timid download`: fetch the authors' released benchmark into <data root>/release.

Without ``--source`` the Hugging Face dataset nereagallego/TIMID-data is
downloaded with huggingface_hub. ``--source DIR`` copies a local folder of the
same layout instead (for instance the annotation files of the authors' list/
folder, or a copy of the dataset made elsewhere). See timid.release for the
layout the loader reads.
"""

from __future__ import annotations

from timid.commands import add_data_root_argument

HELP = "fetch the authors' released benchmark"


def add_arguments(parser) -> None:
    parser.add_argument("--source", help="copy this local folder instead of downloading")
    add_data_root_argument(parser)


def run(args) -> int:
    from timid.release import fetch_release

    target = fetch_release(args.data_root, source=args.source)
    print(f"release data in {target}")
    return 0
