"""`timid train`: train a registered model for one mistake type, or one model for several.

Keeps the checkpoint the model chooses on validation (``best.ckpt``) and the
last one (``last.ckpt``) under ``<out>/checkpoints``, CSV logs under
``<out>/logs``, and the test metrics in ``<out>/metrics.json``; ``<out>``
defaults to ``runs/<dataset>/<task>/<model>/<variant>/seed<k>``. Settings
default to the profile. ``--dataset release:<benchmark>`` trains on the authors'
released features.

``--task all`` trains one prompt-conditioned model on the videos of every task the dataset
holds together, each video read with its own task's prompts, and tests it per task and
overall (``--task mutex+ordering`` names the tasks). ``--hold-out TASK`` leaves that task out
of training and tests on it alone, given only its prompts (leave-one-task-out:
``--task all --hold-out ordering`` runs as ``runs/<dataset>/all-but-ordering/...``).
"""

from __future__ import annotations

import json

from timid.commands import (
    add_data_root_argument,
    add_device_arguments,
    add_model_argument,
    add_profile_argument,
    add_wait_argument,
    positive_int,
)
from timid.specs import TASKS

HELP = "train a model for one mistake type (or one model for several)"


def add_arguments(parser) -> None:
    parser.add_argument("--dataset", default=None,
                        help="dataset name (default: the profile's) or release:<benchmark>")
    parser.add_argument("--task", required=True, metavar="TASK",
                        help=f"what it trains on: a task ({', '.join(TASKS)}), several joined "
                             "by + or a comma, or all (every task of the dataset)")
    parser.add_argument("--hold-out", default=None, choices=tuple(TASKS), metavar="TASK",
                        help="leave this task of --task out of training and test on it alone")
    add_model_argument(parser, variants=True)
    add_profile_argument(parser)
    parser.add_argument("--out", default=None, metavar="DIR",
                        help="run folder (default: runs/<dataset>/<task>/<model>/<variant>/seed<k>)")
    add_device_arguments(parser)
    existing = parser.add_mutually_exclusive_group()
    existing.add_argument("--resume", action="store_true",
                          help="continue exactly from last.ckpt (a finished run: nothing to do)")
    existing.add_argument("--force", action="store_true",
                          help="train again; the old run stays as it is until the new one finishes")
    add_data_root_argument(parser)
    parser.add_argument("--backbone", default=None, help="feature backbone (default: profile's)")
    parser.add_argument("--prompt-encoder", default=None,
                        help="prompt encoder (default: profile's)")
    parser.add_argument("--epochs", type=positive_int, default=None)
    parser.add_argument("--weights", default=None, metavar="DIR|HUB_ID",
                        help="pretrained weights of a model that has them (qwen2_5_vl: a local "
                             "folder or a hub id in the Hugging Face cache)")
    parser.add_argument("--seed", type=int, default=0)
    add_wait_argument(parser, "the run folder")


def run(args) -> int:
    from timid import tasksets
    from timid.data import dataset_tasks
    from timid.devices import Hardware
    from timid.engine import Run, train
    from timid.io import check_writable_dir

    # a run's own key (all-but-ordering) names the same selection as --task all --hold-out ordering;
    # all: every task the dataset holds
    dataset = args.dataset or args.profile
    task = tasksets.resolve(args.task, args.hold_out, lambda: dataset_tasks(dataset, args.data_root)).key
    if args.out:
        check_writable_dir(args.out)  # before the work, not after
    run = Run(dataset, task, args.model, args.variant, args.seed, args.profile, args.backbone,
              args.prompt_encoder, settings={"epochs": args.epochs, "weights": args.weights})
    existing = "resume" if args.resume else "replace" if args.force else "refuse"
    result = train(run, out=args.out, data_root=args.data_root, existing=existing, wait=args.wait,
                   hardware=Hardware(args.accelerator, args.devices, args.strategy, args.num_nodes))
    if result.already_finished:
        print(f"{result.out_dir}: the run has already finished; nothing to do "
              "(--force trains it again)")
    if result.metrics:
        print(f"best checkpoint: {result.best_checkpoint}")
        print(json.dumps(result.metrics, indent=2, sort_keys=True))
    return 0
