"""`timid generate`: create the simulated dataset of a profile.

Writes ``<data root>/<profile>/`` (videos, frame labels, traces, manifest).
Reruns skip finished episodes. With ``--manifest data_manifests/NAME`` it
rebuilds a committed recipe instead and verifies every checksum.
"""

from timid.commands import add_data_root_argument, add_profile_argument

HELP = "create the simulated dataset of a profile"


def add_arguments(parser) -> None:
    add_profile_argument(parser)
    parser.add_argument("--seed", type=int, default=0, help="generator seed (default: 0)")
    add_data_root_argument(parser)
    parser.add_argument("--workers", type=int, default=None, help="parallel processes (default: profile's)")
    parser.add_argument("--manifest", default=None,
                        help="rebuild this committed recipe and verify its checksums")
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")


def run(args) -> int:
    from timid import paths
    from timid.profiles import get_profile

    if args.manifest:
        from timid.sim.recipes import rebuild

        manifest = rebuild(args.manifest, root=args.data_root, workers=args.workers,
                           progress=not args.no_progress)
        print(f"rebuilt {manifest.name}: {len(manifest.files)} files verified")
    else:
        from timid.sim.generate import generate_dataset

        profile = get_profile(args.profile)
        manifest = generate_dataset(profile, root=args.data_root, seed=args.seed, workers=args.workers,
                                    progress=not args.no_progress)
    print(f"{paths.manifest_path(manifest.name, args.data_root)}: {len(manifest.episodes)} episodes")
    return 0
