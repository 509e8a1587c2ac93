"""Subcommands of the ``timid`` CLI, one module each (see :mod:`timid.cli`).

The names they offer (profiles, tasks, models, variants, domains, precisions)
come from the registries that define them.
"""

import argparse

from timid.profiles import PROFILES


def add_profile_argument(parser: argparse.ArgumentParser, default: str = "default") -> None:
    """``--profile`` accepting any name, so an unknown one gets the CLI's one-line error."""
    parser.add_argument("--profile", default=default, metavar="NAME",
                        help=f"size profile ({', '.join(PROFILES)}; default: {default})")


def add_data_root_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--data-root", default=None, metavar="DIR",
                        help="data root (default: $TIMID_DATA or ./data)")


def add_wait_argument(parser: argparse.ArgumentParser, what: str) -> None:
    parser.add_argument("--wait", action="store_true",
                        help=f"wait for another process writing {what} to finish (default: stop "
                             "with exit status 1, naming it)")


def add_executor_arguments(parser: argparse.ArgumentParser, jobs: str) -> None:
    """``--executor`` and ``--address``: where the command's ``jobs`` run (:mod:`timid.executors`)."""
    from timid.executors import KINDS

    parser.add_argument("--executor", choices=KINDS, default="local",
                        help=f"where the {jobs} run: local (this machine's processes, the "
                             "default) or dask (the workers of a Dask scheduler, --address)")
    parser.add_argument("--address", default=None, metavar="tcp://HOST:PORT",
                        help="the Dask scheduler of --executor dask (its workers must see the data "
                             "root at the same path)")


def executor_from_arguments(args):
    """The :class:`~timid.executors.Executor` of ``--executor``/``--address``, connected; ``None``
    for the local one, whose size the command takes from its own ``--workers`` or profile."""
    from timid.executors import executor_for

    if args.executor == "local" and not args.address:
        return None
    return executor_for(args.executor, args.address)


def positive_int(text: str) -> int:
    """An argparse type: an integer >= 1 (epochs, workers, devices)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {value}")
    return value


def positive_number(text: str) -> float:
    """An argparse type: a finite number > 0 (frame rates)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not 0.0 < value < float("inf"):  # also False for NaN
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text}")
    return value


def probability(text: str) -> float:
    """An argparse type: a number in [0, 1] (thresholds); NaN is refused."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not 0.0 <= value <= 1.0:  # also False for NaN
        raise argparse.ArgumentTypeError(f"must be a number in [0, 1], got {text}")
    return value


def add_task_argument(parser: argparse.ArgumentParser, required: bool = True) -> None:
    from timid.specs import TASKS

    parser.add_argument("--task", required=required, choices=tuple(TASKS))


def add_scored_task_argument(parser: argparse.ArgumentParser) -> None:
    """``--task`` of a command that scores with a checkpoint: the checkpoint's own by default."""
    from timid.specs import TASKS

    parser.add_argument("--task", default=None, choices=tuple(TASKS),
                        help="task to score for (default: the checkpoint's; needed only for a "
                             "model of several tasks)")


def add_model_argument(parser: argparse.ArgumentParser, variants: bool = False) -> None:
    """``--model`` from the model registry (and ``--variant``, checked per model by the engine)."""
    from timid.models import MODELS, all_variants

    parser.add_argument("--model", default="timid", choices=tuple(MODELS),
                        help="registered model (default: %(default)s)")
    if variants:
        per_model = "; ".join(f"{name}: {', '.join(spec.variants)}" for name, spec in MODELS.items())
        parser.add_argument("--variant", default=None, choices=all_variants(), metavar="VARIANT",
                            help=f"model variant, the model's first by default ({per_model})")


def add_device_arguments(parser: argparse.ArgumentParser) -> None:
    """``--accelerator``/``--devices``/``--num-nodes``/``--strategy``, passed to Lightning's Trainer."""
    from timid.devices import ACCELERATORS

    parser.add_argument("--accelerator", default="cpu", choices=ACCELERATORS,
                        help="Lightning accelerator (default: %(default)s)")
    parser.add_argument("--devices", type=int, default=1,
                        help="processes (CPU) or GPUs; >1 runs DDP (default 1)")
    parser.add_argument("--num-nodes", type=positive_int, default=1,
                        help="machines, each running this same command with MASTER_ADDR, MASTER_PORT "
                             "and NODE_RANK set (or under SLURM or torchrun); >1 runs DDP across them")
    parser.add_argument("--strategy", default="auto", help="Lightning strategy, e.g. ddp")
