"""`timid monitor`: watch a live video and raise the alarm while the mistake happens.

SOURCE is a video file, a camera index (OpenCV ``VideoCapture``) or ``-`` for
raw frames on stdin (``--size WxH``, ``rgb24`` by default, e.g. from
``ffmpeg -i in.mp4 -f rawvideo -pix_fmt rgb24 -``). Each 16-frame segment is
scored the moment it completes, from the past and present only, and printed
as one line (time, probability, state); ``ALARM raised`` / ``alarm cleared``
lines mark the alarm's changes. ``--jsonl`` writes the same events as JSON
lines. Ctrl-C, the end of the source or a broken source end with a summary;
a broken source (a stream ending inside a frame, a file that stops decoding)
exits with status 2 (1 for an error of the machine).
"""

from __future__ import annotations

from timid.commands import add_scored_task_argument, positive_int, positive_number, probability
from timid.monitor.scoring import SCORERS

HELP = "score a live video segment by segment and raise an alarm on a mistake"


def add_arguments(parser) -> None:
    parser.add_argument("source", help="video file, camera index, or - for raw frames on stdin")
    add_scored_task_argument(parser)
    parser.add_argument("--ckpt", required=True, help="checkpoint written by timid train")
    parser.add_argument("--jsonl", default=None, metavar="FILE", help="also write events here")
    parser.add_argument("--threshold", type=probability, default=None,
                        help="alarm threshold (default: the checkpoint's, chosen on validation)")
    parser.add_argument("--hysteresis", type=probability, default=None,
                        help="the alarm clears below threshold - hysteresis (default: the "
                             "checkpoint's, else 0.1)")
    parser.add_argument("--fall", type=positive_int, default=None, metavar="N",
                        help="segments below that level before the alarm clears (default: the "
                             "checkpoint's, else 2)")
    parser.add_argument("--mode", default="causal", choices=tuple(SCORERS),
                        help="causal: the model's causal mode, the past's keys and values cached "
                             "(default); prefix: the whole model re-run on every prefix")
    parser.add_argument("--fps", type=positive_number, default=None,
                        help="frame rate of the source (default: the one it reports)")
    parser.add_argument("--size", default=None, metavar="WxH", help="frame size of raw stdin frames")
    parser.add_argument("--pixel-format", default="rgb24", choices=("rgb24", "bgr24"),
                        help="byte order of raw stdin frames (default rgb24)")
    parser.add_argument("--threads", type=positive_int, default=1, metavar="N",
                        help="CPU threads for the backbone and model (default 1: one frame and "
                             "one segment at a time gain little from more, and a live monitor "
                             "leaves the other cores to the machine's work)")
    parser.add_argument("--quiet", action="store_true",
                        help="print only alarm changes and the summary")


def run(args) -> int:
    from timid.devices import torch_threads
    from timid.monitor.session import open_session

    with torch_threads(args.threads):
        session = open_session(args.ckpt, args.task, args.source, mode=args.mode,
                               threshold=args.threshold, hysteresis=args.hysteresis,
                               fall=args.fall, fps=args.fps, size=args.size,
                               pixel_format=args.pixel_format)
        summary = session.run(jsonl=args.jsonl, quiet=args.quiet)
    print(summary.line())
    return summary.exit_code
