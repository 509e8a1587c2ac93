"""`timid reproduce`: run the notebooks of a profile with papermill and build the site.

The notebooks of notebooks/ run in order with the profile, data root, output
folder and seed injected; executed copies land in <out>/book/notebooks/ and
the site in <out>/_build/html. Notebooks already executed with the same source
and parameters are skipped unless --force. With ``--executor dask --address A``
the notebooks' generation, extraction and training grids send their jobs to the
Dask scheduler at A (``$TIMID_SCHEDULER``, :mod:`timid.executors`). ``--plan`` runs
nothing: it prints the work of each stage and its expected time (:mod:`timid.costs`).
"""

import os
from pathlib import Path

from timid.commands import add_data_root_argument, add_executor_arguments, add_profile_argument, executor_from_arguments

HELP = "run the notebooks of a profile with papermill and build the site"


def add_arguments(parser) -> None:
    add_profile_argument(parser)
    add_data_root_argument(parser)
    parser.add_argument("--out", type=Path, default=None, metavar="DIR",
                        help="where executed notebooks, outputs and _build/html go (default: the repository)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--only", nargs="+", metavar="NAME",
                        help="run only these notebooks (stem like 03_train, or run name like 03_train_mutex)")
    parser.add_argument("--force", action="store_true", help="rerun notebooks even if already executed")
    parser.add_argument("--no-book", dest="book", action="store_false", help="do not build the site")
    parser.add_argument("--book-only", action="store_true", help="only build the site from executed notebooks")
    add_executor_arguments(parser, "episodes, videos and training cells")
    parser.add_argument("--plan", action="store_true",
                        help="run nothing: print each stage's work and its expected time here, on 16 "
                             "and on 64 cores (from the unit costs make benchmark measures)")


def run(args) -> int:
    from timid.book import build_site, reproduce
    from timid.executors import SCHEDULER_VARIABLE
    from timid.paths import REPO_ROOT
    from timid.profiles import get_profile

    get_profile(args.profile)
    if args.plan:
        from timid.costs import plan_lines

        print("\n".join(plan_lines(args.profile)))
        return 0
    executor = executor_from_arguments(args)  # an address nothing answers on stops here
    if executor is not None:
        executor.close()
        os.environ[SCHEDULER_VARIABLE] = args.address  # read by the notebooks' kernels
    if args.book_only:
        html = build_site(Path(args.out or REPO_ROOT).resolve())
        print(f"site: {html / 'index.html'}")
        return 0
    reproduce(args.profile, out=args.out, data_root=args.data_root, seed=args.seed,
              only=args.only, force=args.force, book=args.book)
    return 0
