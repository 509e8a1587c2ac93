"""`timid sweep`: a small grid of a model's settings over several seeds, chosen on validation.

Trains every (task, variant, grid point, seed) through the engine without
testing, scores both kept checkpoints (best on validation loss, and last) on the
validation videos with video labels only, and writes ``<out>/sweep.csv`` and
``<out>/summary.csv`` (mean and standard deviation over seeds). Finished runs
are read back, not trained again. Example:
``timid sweep --out runs/sweep --grid lr=5e-5,1e-4,3e-4 dropout=0.2,0.5 --variants full release``.
"""

from __future__ import annotations

from timid.commands import add_data_root_argument, add_model_argument, add_profile_argument, positive_int
from timid.errors import TimidError

HELP = "a grid of settings over seeds, chosen on validation"


def parse_grid(entries: list[str]) -> dict[str, list]:
    """``["lr=1e-4,3e-4", "select=best"]`` -> ``{"lr": [1e-4, 3e-4], "select": ["best"]}``."""
    grid = {}
    for entry in entries:
        name, sep, values = entry.partition("=")
        if not sep or not name or not values:
            raise TimidError(f"--grid {entry!r}: expected NAME=VALUE[,VALUE...]")
        grid[name] = [_number_or_text(v) for v in values.split(",")]
    return grid


def _number_or_text(text: str):
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def add_arguments(parser) -> None:
    from timid.specs import TASKS

    parser.add_argument("--dataset", default=None, help="dataset name (default: the profile's)")
    parser.add_argument("--tasks", nargs="+", default=None, choices=tuple(TASKS),
                        help="tasks to sweep (default: every task of the dataset)")
    add_model_argument(parser)
    parser.add_argument("--variants", nargs="+", default=None, metavar="VARIANT",
                        help="variants to sweep (default: the model's first)")
    parser.add_argument("--grid", nargs="+", required=True, metavar="NAME=V1,V2",
                        help="settings and their values, e.g. lr=5e-5,1e-4 dropout=0.2,0.5")
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument("--epochs", type=int, default=None)
    parser.add_argument("--jobs", type=positive_int, default=None,
                        help="runs trained at once, each in its own process "
                             "(default: the profile's experiments.jobs)")
    add_profile_argument(parser)
    parser.add_argument("--out", required=True, metavar="DIR", help="where runs and tables go")
    add_data_root_argument(parser)
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")


def run(args) -> int:
    from timid.data import dataset_tasks
    from timid.experiments.sweep import summary, sweep
    from timid.profiles import get_profile

    grid = parse_grid(args.grid)
    options = {} if args.epochs is None else {"epochs": args.epochs}
    dataset = args.dataset or args.profile
    tasks = args.tasks or list(dataset_tasks(dataset, args.data_root))
    table = sweep(dataset, tasks, grid, args.seeds, out=args.out,
                  model=args.model, variants=args.variants, profile=args.profile,
                  data_root=args.data_root, progress=not args.no_progress,
                  jobs=args.jobs or get_profile(args.profile).experiments.jobs, **options)
    print(summary(table, list(grid)).to_string(index=False, float_format="{:.4g}".format))
    return 0
