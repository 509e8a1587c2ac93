"""The unit costs of `timid reproduce --plan` (timid.experiments.costs): CPU-seconds of one core.

Measured in this process on one thread, so load from other jobs does not dilute them:
- generation per frame and view, at 96 and 160 pixels: a slice of the tiny profile's
  executions (one task, its shifted domain) simulated, rendered and encoded;
- the backbone per frame at 160 pixels: those videos read by EfficientNet-Lite0 (the network
  the default profile's propositions run on);
- both at the paper profile's size: the first pair of executions it plans, generated at full
  length (80 s at 30 fps, 224 pixels, three views) and read with its 16 frames a segment (one
  crop: its ten crops are ten such passes);
- training per cell and per video-epoch of each features model: its settings in the default
  profile (one training) on a synthetic feature tree of the propositions' size, at 2 and 20
  epochs; the line through them gives the cost of a cell whatever its length.
Two sections of the results file, read together by :func:`timid.costs.load_unit_costs`.
"""

from __future__ import annotations

import os
import time
from dataclasses import fields, replace

import pytest
import torch
from test_data import BACKBONE, ENCODER, make_feature_tree

from timid.benchmarks import record
from timid.costs import TRAINING_SECTION, VIDEO_SECTION
from timid.engine import Run, train
from timid.features.cache import extract_dataset
from timid.features.config import FeatureConfig
from timid.models import get_model
from timid.profiles import get_profile
from timid.sim.driver import drive
from timid.sim.episodes import plan_jobs
from timid.sim.generate import code_version, generate_dataset, generation_key, manifest_config, run_episode

SIZES = (96, 160)  # the tiny and default profiles' image sizes
MODELS = ("timid", "timid_pseudo", "pel4vad", "lstm_ae")
EPOCHS = (2, 20)
PER_SPLIT = {"train": 24, "val": 8, "test": 8}
PAPER_SLICE = 2  # executions of the paper profile's plan, full length and size: its first pair


def _slice(size: int):
    tiny = get_profile("tiny")
    return replace(tiny, dataset=replace(tiny.dataset, tasks=("mutex",), image_size=size))


def cpu_seconds(function, *args, **kwargs) -> tuple[float, object]:
    """This process's CPU-seconds in ``function(*args, **kwargs)``, and its result."""
    start = time.process_time()
    out = function(*args, **kwargs)
    return time.process_time() - start, out


def paper_slice(root):
    """The first :data:`PAPER_SLICE` executions the paper profile plans, generated in full."""
    paper = get_profile("paper")
    config = paper.dataset
    jobs = plan_jobs(config, 0)[:PAPER_SLICE]
    return drive("paper-slice", jobs, run_episode, config, root=str(root), key=generation_key(config, 0),
                 seed=0, workers=1, code_version=code_version(), manifest_config=manifest_config(paper, 0),
                 progress=False)


def frame_views(manifest) -> int:
    return sum(ep.n_frames * len(ep.views) for ep in manifest.episodes)


def extraction_cost(manifest, root, size: int, frames_per_segment: int) -> float:
    """CPU-seconds a backbone frame (one crop) of EfficientNet-Lite0 at ``size``."""
    config = FeatureConfig(backbone="efficientnet_lite0", input_size=size,
                           frames_per_segment=frames_per_segment)
    seconds, summary = cpu_seconds(extract_dataset, manifest.name, config, root=root,
                                   progress=False, threads=1)
    return seconds / summary["backbone_frames"]


def training_settings(model: str, epochs: int) -> dict:
    cls = get_model(model)
    names = {f.name for f in fields(cls.settings(get_profile("default")))}
    return {"epochs": epochs} | ({"restarts": 1, "max_restarts": None} if "restarts" in names else {})


@pytest.mark.benchmark
def test_unit_costs_of_generation_and_extraction(tmp_path):
    torch.set_num_threads(1)
    render, backbone = {}, {}
    default = get_profile("default").features
    for size in SIZES:
        root = tmp_path / str(size)
        seconds, manifest = cpu_seconds(generate_dataset, _slice(size), root=root, seed=0, workers=1,
                                        progress=False)
        render[str(size)] = seconds / frame_views(manifest)
        if size == default.input_size:
            backbone[str(size)] = extraction_cost(manifest, root, size, default.frames_per_segment)
    paper = get_profile("paper")
    seconds, manifest = cpu_seconds(paper_slice, tmp_path / "paper")
    render[str(paper.dataset.image_size)] = seconds / frame_views(manifest)
    backbone[str(paper.features.input_size)] = extraction_cost(
        manifest, tmp_path / "paper", paper.features.input_size, paper.features.frames_per_segment)
    figures = {"render": render, "backbone": backbone, "threads": 1, "cores": os.cpu_count(),
               "paper_slice_frames": frame_views(manifest)}
    record(VIDEO_SECTION, figures)
    print(figures)
    assert all(cost > 0 for cost in [*render.values(), *backbone.values()])


@pytest.mark.benchmark
def test_unit_costs_of_training(tmp_path):
    torch.set_num_threads(1)
    tree = tmp_path / "features"
    make_feature_tree(tree, dim=256, text_dim=384, per_split=PER_SPLIT)
    training = {}
    for model in MODELS:
        spent = {}
        for epochs in EPOCHS:
            run = Run("synth", "mutex", model=model, profile="default", backbone=BACKBONE,
                      prompt_encoder=ENCODER, settings=training_settings(model, epochs))
            spent[epochs], _ = cpu_seconds(train, run, out=tmp_path / "runs" / f"{model}{epochs}",
                                           data_root=tree, progress=False)
        (few, many) = EPOCHS
        per_epoch = (spent[many] - spent[few]) / (many - few)
        training[model] = {"video_epoch_seconds": per_epoch / PER_SPLIT["train"],
                           "cell_seconds": max(spent[few] - per_epoch * few, 0.0),
                           "seconds_by_epochs": spent}
    record(TRAINING_SECTION, {"training": training, "threads": 1, "cores": os.cpu_count()})
    print(training)
    assert all(cost["video_epoch_seconds"] > 0 for cost in training.values())
