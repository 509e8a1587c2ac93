"""`timid extract`: extract video and prompt features of a dataset.

Settings default to the profile's ``features`` section; the dataset defaults to
the one the profile generates. Videos already extracted with the same settings
are skipped. Exit status 1 when some videos could not be read (they are listed),
or when another process is writing the dataset (``--wait`` waits for it).
Ctrl-C stops with exit status 130, saying how many videos' features are kept
(each is written whole) and that the same command resumes.
"""

from __future__ import annotations

import dataclasses
import signal
import sys
from collections.abc import Iterator
from contextlib import contextmanager, nullcontext

from timid.commands import (
    add_data_root_argument,
    add_executor_arguments,
    add_profile_argument,
    add_wait_argument,
    executor_from_arguments,
    positive_int,
)
from timid.devices import ACCELERATORS, check_accelerator
from timid.features.config import PRECISIONS

HELP = "extract video and prompt features of a dataset"


def add_arguments(parser) -> None:
    parser.add_argument("--dataset", help="dataset name (default: the profile's name)")
    add_profile_argument(parser)
    parser.add_argument("--backbone", help="video backbone (default: the profile's)")
    parser.add_argument("--weights", help="backbone weights: a path, or a hub id for transformers")
    parser.add_argument("--crops", type=int, choices=(1, 5, 10), help="spatial crops per video: 1, 5 or 10")
    parser.add_argument("--precision", choices=PRECISIONS, help="inference precision")
    parser.add_argument("--devices", type=positive_int, default=1,
                        help="processes (CPU) or GPUs; >1 runs DDP, each rank a shard of videos")
    parser.add_argument("--accelerator", default="cpu", choices=ACCELERATORS,
                        help="Lightning accelerator (default: %(default)s)")
    add_executor_arguments(parser, "videos")
    add_data_root_argument(parser)
    parser.add_argument("--prompt-encoder", help="prompt encoder (default: the profile's)")
    parser.add_argument("--prompt-weights", help="prompt encoder weights (folder, hub id or .npy)")
    parser.add_argument("--overwrite", action="store_true",
                        help="replace cached features made with other settings")
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    add_wait_argument(parser, "the dataset")


@contextmanager
def noting_interrupts() -> Iterator[list[int]]:
    """Ctrl-C as KeyboardInterrupt, remembered: Lightning turns it into ``SystemExit(1)``."""
    seen: list[int] = []

    def interrupt(signum, frame):
        seen.append(signum)
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGINT, interrupt)
    try:
        yield seen
    finally:
        signal.signal(signal.SIGINT, previous)


def run(args) -> int:
    from timid.features.cache import extract_features, summary_lines, verify_features
    from timid.locks import dataset_lock, exclusive
    from timid.manifest import load_manifest
    from timid.profiles import get_profile

    check_accelerator(args.accelerator)
    profile = get_profile(args.profile)
    requested = {"backbone": args.backbone, "weights": args.weights, "crops": args.crops,
                 "precision": args.precision, "prompt_encoder": args.prompt_encoder}
    changes = {key: value for key, value in requested.items() if value is not None}
    if args.backbone not in (None, profile.features.backbone) and args.weights is None:
        changes["weights"] = None  # the profile's weights belong to its own backbone
    config = dataclasses.replace(profile.features, **changes)
    dataset = args.dataset or profile.name
    manifest = load_manifest(dataset, args.data_root)  # every name checked before the lock
    executor = executor_from_arguments(args)  # connected (or refused) before anything is written
    with executor or nullcontext(), \
            exclusive(dataset_lock(dataset, args.data_root), f"dataset {dataset}", args.wait), \
            noting_interrupts() as interrupted:
        try:
            summary = extract_features(dataset, config, root=args.data_root, devices=args.devices,
                                       progress=not args.no_progress, overwrite=args.overwrite,
                                       accelerator=args.accelerator,
                                       prompt_weights=args.prompt_weights, executor=executor)
        except (KeyboardInterrupt, SystemExit):
            if not interrupted:
                raise
            videos = sum(len(ep.views) for ep in manifest.episodes)
            bad = sum(problem.episode is not None
                      for problem in verify_features(dataset, config, args.data_root))
            print(f"timid extract: interrupted: the features of {videos - bad} of {videos} videos "
                  f"are kept (each written whole); run the same command again to extract the "
                  f"other {bad}", file=sys.stderr)
            return 130
    print("\n".join(summary_lines(summary)))
    for task, path in summary["prompts"].items():
        print(f"prompts {task}: {path}")
    return 1 if summary["failed"] else 0
