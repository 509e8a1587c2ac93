"""`timid evaluate`: every metric of a checkpoint on a dataset's test split.

The checkpoint says which model it holds. The paper's AP, AR and F1, frame-level
PR-AUC and ROC-AUC, video-level ROC-AUC and the inference time of the whole test
set, per domain (``sim``, ``shifted``; ``sim`` and ``real`` for the release).
"""

from __future__ import annotations

import json

from timid.commands import add_data_root_argument
from timid.domains import TEST_DOMAINS

HELP = "evaluate a checkpoint on a dataset's test split"


def add_arguments(parser) -> None:
    parser.add_argument("--ckpt", required=True, help="checkpoint written by timid train")
    parser.add_argument("--dataset", required=True, help="dataset name or release:<benchmark>")
    parser.add_argument("--domain", default=None, choices=TEST_DOMAINS,
                        help="one test domain (default: all)")
    parser.add_argument("--out", default=None, metavar="FILE.json", help="write the metrics here")
    add_data_root_argument(parser)


def run(args) -> int:
    from timid.engine import evaluate
    from timid.io import check_output_file

    if args.out:
        check_output_file(args.out)  # before the work, not after
    metrics = evaluate(args.ckpt, args.dataset, args.domain, args.data_root, args.out)
    print(json.dumps(metrics, indent=2, sort_keys=True))
    return 0
