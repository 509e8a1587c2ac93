"""`timid predict`: frame-by-frame mistake probabilities for a video file.

The checkpoint says which model it holds; a features model extracts the video's
features with the checkpoint's backbone. Writes ``<video>.probabilities.csv``
and a plot ``<video>.probabilities.png`` to ``--out``, and prints whether the
mistake happens and when (seconds).
"""

from __future__ import annotations

from timid.commands import add_scored_task_argument, positive_number, probability

HELP = "frame-by-frame mistake probabilities for a video file"


def add_arguments(parser) -> None:
    parser.add_argument("video", help="video file (e.g. .mp4)")
    add_scored_task_argument(parser)
    parser.add_argument("--ckpt", required=True, help="checkpoint written by timid train")
    parser.add_argument("--out", default=".", metavar="DIR", help="output folder (default: .)")
    parser.add_argument("--threshold", type=probability, default=None,
                        help="probability at which a frame counts as a mistake (default 0.5)")
    parser.add_argument("--fps", type=positive_number, default=None,
                        help="frame rate of the video (default: the one it reports)")


def run(args) -> int:
    import sys
    from pathlib import Path

    import matplotlib

    matplotlib.use("Agg")
    from timid.checks import video_size
    from timid.engine import predict
    from timid.io import check_writable_dir
    from timid.predict import write_prediction_csv
    from timid.viz.scores import plot_prediction, save_figure

    check_writable_dir(args.out)  # before the work, not after
    width, height = video_size(args.video)
    if width != height:
        print(f"note: {args.video}: {width}x{height} frames are resized to a square for the "
              "backbone (the aspect ratio is not kept)", file=sys.stderr)
    given = {} if args.threshold is None else {"threshold": args.threshold}
    prediction = predict(args.video, args.ckpt, task=args.task, fps=args.fps, **given)
    csv_path = write_prediction_csv(prediction, args.out)
    png_path = save_figure(plot_prediction(prediction),
                           Path(args.out) / f"{prediction.video.stem}.probabilities.png")
    print(prediction.summary())
    print(f"wrote {csv_path} and {png_path}")
    return 0
