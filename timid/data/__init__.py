"""Video items, where they come from, and their loaders.

:mod:`~timid.data.items` (the one interface every video item follows, and its three kinds),
:mod:`~timid.data.sources` (a generated dataset's or the authors' release's items, split for
training) and :mod:`~timid.data.loaders` (padded batches as Lightning data). The names the
rest of the package uses are importable from here.
"""

from timid.data.items import LoadedVideo, ManifestVideo, ReleaseItem, VideoItem
from timid.data.loaders import FeatureDataset, VideoDataModule, collate_items, collate_padded, uniform_bins
from timid.data.sources import (
    RELEASE_PREFIX,
    TASK_SEPARATOR,
    TrainingData,
    check_splits,
    dataset_tasks,
    feature_statistics,
    load_training_data,
    manifest_tests,
    manifest_training_data,
    manifest_videos,
    release_training_data,
    several_tasks_training_data,
    test_set_name,
    test_sets,
)

__all__ = [
    "RELEASE_PREFIX", "TASK_SEPARATOR", "FeatureDataset", "LoadedVideo", "ManifestVideo",
    "ReleaseItem", "TrainingData", "VideoDataModule", "VideoItem", "check_splits",
    "collate_items", "collate_padded", "dataset_tasks", "feature_statistics",
    "load_training_data", "manifest_tests", "manifest_training_data", "manifest_videos",
    "release_training_data", "several_tasks_training_data", "test_set_name", "test_sets", "uniform_bins",
]
