"""`timid generate`: create the simulated dataset of a profile.

Writes ``<data root>/<profile>/`` (videos, frame labels, traces, manifest).
Reruns skip finished episodes; an episode with a bad file (what ``timid
verify`` lists: missing, changed since the manifest, of the wrong frame count
or values) is generated again; data made by another config, seed or generator
code stops the run unless ``--force`` regenerates it. With
``--manifest data_manifests/NAME`` it
rebuilds a committed manifest instead and verifies every checksum. With
``--domain arm`` it creates the profile's robot-arm dataset, ``<profile>-arm``
(task ``grasp``, :mod:`timid.sim.arm`), instead of the multi-robot one. With
``--tasks response absence`` the dataset holds those tasks at the profile's scale
and is named ``<profile>-response+absence`` (the profile of that name,
:func:`timid.profiles.with_tasks`), beside the profile's own.
"""

from timid.commands import (
    add_data_root_argument,
    add_executor_arguments,
    add_profile_argument,
    add_wait_argument,
    executor_from_arguments,
    positive_int,
)
from timid.specs import TASKS

HELP = "create the simulated dataset of a profile"
DOMAINS = ("robots", "arm")


def add_arguments(parser) -> None:
    add_profile_argument(parser)
    parser.add_argument("--seed", type=int, default=0, help="generator seed (default: 0)")
    add_data_root_argument(parser)
    parser.add_argument("--workers", type=positive_int, default=None,
                        help="parallel processes of the local executor (default: profile's)")
    add_executor_arguments(parser, "episodes")
    parser.add_argument("--manifest", default=None,
                        help="rebuild this committed manifest and verify its checksums")
    parser.add_argument("--force", action="store_true",
                        help="regenerate a dataset made by another config, seed or generator code")
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    parser.add_argument("--tasks", nargs="+", default=None, choices=tuple(TASKS), metavar="TASK",
                        help=f"the tasks of the dataset ({', '.join(TASKS)}; default: the profile's); "
                             "other tasks than the profile's make <profile>-<task>+<task>")
    parser.add_argument("--domain", choices=DOMAINS, default="robots",
                        help="robots: the multi-robot dataset <profile> (default); arm: the robot-arm "
                             "dataset <profile>-arm")
    add_wait_argument(parser, "the dataset")


def reopen_bad_episodes(profile, seed: int, root) -> list[str]:
    """Mark the episodes of an existing dataset with bad files unfinished; returns the bad files.

    An episode counts as finished when its trace exists (:mod:`timid.sim.generate`),
    so removing the trace of an episode with a bad file makes the next run
    generate that episode, and only that one, again. A dataset of another
    generation key, or one whose manifest is unreadable, is left alone.
    """
    from timid.sim.generate import generation_key

    return reopen_dataset(profile.name, generation_key(profile.dataset, seed), seed, root)


def reopen_dataset(name: str, key: str, seed: int, root) -> list[str]:
    """:func:`reopen_bad_episodes` for dataset ``name`` of generation key ``key`` (any domain)."""
    from timid import paths
    from timid.checks import verify_dataset
    from timid.manifest import load_manifest

    try:
        manifest = load_manifest(name, root)
    except (FileNotFoundError, ValueError):  # none yet, or unreadable: generation rewrites it
        return []
    if manifest.seed != seed or manifest.config.get("generation_key") != key:
        return []
    problems = verify_dataset(manifest, root)
    for episode in sorted({problem.episode for problem in problems}):
        paths.trace_path(name, episode, root).unlink(missing_ok=True)
    return [str(problem) for problem in problems]


def generate_arm(args, profile, executor):
    """``--domain arm``: the profile's arm dataset, bad episodes redone first."""
    from timid.sim.arm.config import dataset_name
    from timid.sim.arm.generate import generate_arm_dataset, generation_key

    for problem in reopen_dataset(dataset_name(profile.name), generation_key(profile.arm, args.seed), args.seed,
                                  args.data_root):
        print(f"redo: {problem}")
    return generate_arm_dataset(profile, root=args.data_root, seed=args.seed, workers=args.workers,
                                progress=not args.no_progress, force=args.force, executor=executor)


def generate_robots(args, profile, executor):
    """The profile's multi-robot dataset, bad episodes redone first."""
    from timid.sim.generate import generate_dataset

    for problem in reopen_bad_episodes(profile, args.seed, args.data_root):
        print(f"redo: {problem}")
    return generate_dataset(profile, root=args.data_root, seed=args.seed, workers=args.workers,
                            progress=not args.no_progress, force=args.force, executor=executor)


def run(args) -> int:
    from contextlib import nullcontext

    from timid import paths
    from timid.errors import TimidError
    from timid.locks import dataset_lock, exclusive
    from timid.profiles import get_profile, with_tasks

    if args.tasks and (args.domain == "arm" or args.manifest):
        raise TimidError("--tasks: the tasks of a multi-robot dataset; not with --domain arm or "
                         "--manifest (a committed manifest has its own)")
    if args.manifest and args.domain == "arm":
        raise TimidError("--manifest: committed manifests are multi-robot datasets; drop --domain arm")
    if args.manifest:
        from timid.io import read_json
        from timid.manifest import Manifest
        from timid.sim.committed import committed_path, rebuild

        committed = committed_path(args.manifest)
        name = Manifest.from_json(read_json(committed), source=str(committed)).name
    else:
        from timid.sim.arm.config import dataset_name

        profile = get_profile(args.profile)
        if args.tasks:
            profile = with_tasks(profile, args.tasks)
        name = dataset_name(profile.name) if args.domain == "arm" else profile.name
    executor = executor_from_arguments(args)  # connected (or refused) before anything is written
    with executor or nullcontext(), \
            exclusive(dataset_lock(name, args.data_root), f"dataset {name}", args.wait):
        paths.check_dataset_folders(name, args.data_root)  # before any redo deletes a trace
        if args.manifest:
            manifest = rebuild(args.manifest, root=args.data_root, workers=args.workers,
                               progress=not args.no_progress, executor=executor)
            print(f"rebuilt {manifest.name}: {len(manifest.files)} files verified")
        elif args.domain == "arm":
            manifest = generate_arm(args, profile, executor)
        else:
            manifest = generate_robots(args, profile, executor)
    print(f"{paths.manifest_path(manifest.name, args.data_root)}: {len(manifest.episodes)} episodes")
    return 0
