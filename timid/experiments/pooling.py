"""Which pooling of EfficientNet-Lite0's maps keeps what the tasks are about: the feature sweep.

One pass of the network over the sampled frames of every train and val video gives several
candidate frame descriptors at once (:data:`CANDIDATES`): the head's 1280 channels averaged
or maxed over space or averaged over a 2 x 2 or 3 x 3 grid, and the maps of block 4 (stride
8, 40 channels) and block 10 (stride 16, 112 channels) maxed over space or averaged over a
5 x 5 grid; a segment is the mean of its frames' descriptors (and, for ``head_mean+motion``,
the mean absolute difference of consecutive ones: the ``efficientnet_lite0`` pooling). Each
candidate is scored by the perception probes of :mod:`timid.experiments.signal`, fitted on
the train split and scored on the **val** split only, so the choice never sees test; "both at
once" is read by its own probe and as the product of the lion and ball probes, as the ladder
reads it.
``python -m timid.experiments.pooling --profile default`` writes
``book/tables/features_<profile>.csv``.
"""

from __future__ import annotations

import argparse
import os

import numpy as np
import pandas as pd
import torch
from torch.nn.functional import adaptive_avg_pool2d

from timid import paths
from timid.experiments.signal import (
    Segments,
    better_read_outs,
    probe_targets,
    probed_propositions,
    split_videos,
    stack_truth,
)
from timid.features.backbones import get_backbone
from timid.io import atomic_write_text

CANDIDATES = ("head_mean", "head_mean+motion", "head_max", "head_grid2", "head_grid3",
              "block4_max", "block4_grid5", "block10_max", "block10_grid5")
BLOCKS = (4, 10)


def frame_descriptors(backbone, frames: torch.Tensor) -> dict[str, torch.Tensor]:
    """Every candidate's descriptor of each frame ``(N, 3, S, S)`` (``head_mean+motion`` is
    made per segment, from ``head_mean``)."""
    network = backbone.model.network
    maps: dict[int, torch.Tensor] = {}
    hooks = [network._blocks[b].register_forward_hook(
        lambda module, args, out, b=b: maps.__setitem__(b, out)) for b in BLOCKS]
    try:
        head = network.extract_features(frames)
    finally:
        for hook in hooks:
            hook.remove()
    out = {"head_mean": head.mean((2, 3)), "head_max": head.amax((2, 3)),
           "head_grid2": adaptive_avg_pool2d(head, 2).flatten(1),
           "head_grid3": adaptive_avg_pool2d(head, 3).flatten(1)}
    for b in BLOCKS:
        out[f"block{b}_max"] = maps[b].amax((2, 3))
        out[f"block{b}_grid5"] = adaptive_avg_pool2d(maps[b], 5).flatten(1)
    return out


def segment_descriptors(backbone, video: str | os.PathLike) -> dict[str, np.ndarray]:
    """``(T, d)`` per candidate of one video: its frames' descriptors averaged per segment."""
    segments = np.stack(list(backbone.segment_reader(video)))  # (T, F, S, S, 3)
    n, f = segments.shape[:2]
    with torch.inference_mode():
        frames = backbone._to_tensor(segments).flatten(0, 1)
        per_frame = {k: v.float().view(n, f, -1)
                     for k, v in frame_descriptors(backbone, frames.contiguous(
                         memory_format=torch.channels_last)).items()}
    out = {k: v.mean(1).numpy() for k, v in per_frame.items()}
    head = per_frame["head_mean"]
    out["head_mean+motion"] = np.concatenate(
        [out["head_mean"], (head[:, 1:] - head[:, :-1]).abs().mean(1).numpy()], axis=1)
    return out


def split_descriptors(dataset: str, task: str, split: str, backbone,
                      root: str | os.PathLike | None = None) -> dict[str, Segments]:
    """Per candidate, the :class:`~timid.experiments.signal.Segments` of one simulated split."""
    features: dict[str, list] = {name: [] for name in CANDIDATES}
    truths = []
    for episode, view, truth in split_videos(dataset, task, split, root):
        found = segment_descriptors(backbone, paths.video_path(dataset, episode.id, view, root))
        for name in CANDIDATES:
            features[name].append(found[name])
        truths.append(truth)
    truth = stack_truth(truths)
    return {name: Segments(np.concatenate(v).astype(np.float64), truth)
            for name, v in features.items()}


def pooling_table(dataset: str, tasks, input_size: int, frames_per_segment: int,
                  root: str | os.PathLike | None = None) -> pd.DataFrame:
    """Validation AP of each candidate's perception probes, per task and read-out (a
    conjunction also as the product of its atoms' probes, as the ladder reads it), with each
    candidate's length; rows sorted by the weakest proposition, each by its better read-out
    (:func:`timid.experiments.signal.losses`), best first."""
    backbone = get_backbone("efficientnet_lite0", input_size=input_size,
                            frames_per_segment=frames_per_segment)
    rows = []
    for task in tasks:
        fit, score = (split_descriptors(dataset, task, s, backbone, root) for s in ("train", "val"))
        for name in CANDIDATES:
            probed = probe_targets(fit[name], score[name], probed_propositions(task))
            rows += [{"candidate": name, "dim": fit[name].features.shape[1], "task": task,
                      "target": target, "val_ap": found["ap"]} for target, found in probed.items()]
    table = pd.DataFrame(rows)
    better = better_read_outs(table, "val_ap", ["candidate", "task"])
    weakest = better.groupby(level="candidate").min().rename("weakest_val_ap")
    table = table.join(weakest, on="candidate")
    return table.sort_values(["weakest_val_ap", "candidate", "task"], ascending=[False, True, True],
                             kind="stable").reset_index(drop=True)


def main(argv=None) -> None:
    from timid.paths import REPO_ROOT
    from timid.profiles import get_profile

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--profile", default="default")
    parser.add_argument("--data-root", default=None)
    args = parser.parse_args(argv)
    profile = get_profile(args.profile)
    table = pooling_table(profile.name, profile.dataset.tasks, profile.features.input_size,
                          profile.features.frames_per_segment, args.data_root)
    out = REPO_ROOT / "book" / "tables" / f"features_{profile.name}.csv"
    atomic_write_text(out, table.to_csv(index=False))
    print(table.to_string(index=False))
    print(f"written: {out}")


if __name__ == "__main__":
    main()
