"""One engine for every registered model: train, load, evaluate, predict.

The engine knows models only through :mod:`timid.models` (the registry) and the
:class:`timid.models.base.MistakeModel` interface. :func:`train` loads a dataset's
splits for a task, gives a ``one_class`` model its normal training videos only,
fits with Lightning's Trainer (``zero_shot`` models skip the fit), keeps the
checkpoint the model chooses on validation, stores in it the monitor's alarm
chosen on the validation videos, and tests it. Runs go to
``<runs>/<dataset>/<task>/<model>/<variant>/seed<k>``: ``checkpoints/`` (``best.ckpt``
and ``last.ckpt``, written by :func:`checkpoint_callbacks`, the one place that
saves them), ``logs/`` (CSV) and ``metrics.json``. :func:`load` reads which model a
checkpoint holds; :func:`evaluate` gives every metric of :mod:`timid.metrics` plus
the inference time of the whole test set; :func:`predict` scores a video file.
"""

from __future__ import annotations

import os
import shutil
import time
from contextlib import nullcontext
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import lightning as L
from lightning.pytorch.callbacks import EarlyStopping, ModelCheckpoint
from lightning.pytorch.loggers import CSVLogger

from timid import paths, tasksets
from timid.checkpointing import AtomicCheckpointIO, ExactResume, describe_load_error, replacing
from timid.data import (
    TASK_SEPARATOR,
    LoadedVideo,
    TrainingData,
    VideoDataModule,
    check_splits,
    dataset_tasks,
    load_training_data,
    test_sets,
)
from timid.devices import CPU, Hardware, torch_threads
from timid.domains import TEST_DOMAINS
from timid.errors import TimidError
from timid.io import atomic_path, atomic_write_json, read_json
from timid.locks import exclusive, run_lock
from timid.manifest import DOMAINS as MANIFEST_DOMAINS
from timid.metrics import VideoScores, evaluate_scores, segments_to_frames, video_metrics
from timid.models import get_model, get_spec
from timid.models.base import CHECKPOINT_KEY, MistakeModel
from timid.predict import DEFAULT_THRESHOLD, Prediction, mistake_intervals, video_fps, video_item
from timid.profiles import get_profile
from timid.quiet import quiet_lightning
from timid.twins import take_weights

TEST_SCORES = "test_scores.json"  # beside metrics.json: every test video's segment scores
# A features model trains and scores on one thread, whatever the machine or the caller's count:
# the sums of a matrix product split over threads round differently, and a training that
# follows the float bits (ordering's restarts land localised or misplaced) must give the same
# run from ``timid train`` as from a grid's cell (one thread a process at two jobs on 2 cores).
FEATURES_THREADS = 1


@dataclass
class TrainResult:
    out_dir: Path
    best_checkpoint: Path
    metrics: dict[str, dict[str, float]] = field(default_factory=dict)
    already_finished: bool = False  # ``resume`` found the run finished and did nothing
    train_seconds: float | None = None  # the fit's wall time (a resumed fit: since the resume)


def model_settings(cls: type[MistakeModel], profile: str, overrides: dict[str, Any]):
    """The model's settings in ``profile`` with ``overrides`` (``None`` values ignored)."""
    settings = cls.settings(get_profile(profile))
    given = {k: v for k, v in overrides.items() if v is not None}
    known = {f.name for f in fields(settings)}
    unknown = sorted(set(given) - known)
    if unknown:
        raise TimidError(f"model {cls.name!r} has no setting {unknown[0]!r} "
                         f"(settings: {', '.join(sorted(known))})")
    return replace(settings, **given)


def training_items(cls: type[MistakeModel], variant: str, data: TrainingData) -> TrainingData:
    """What the model learns from: everything (weak), the normal training videos (one_class)."""
    if cls.variant_learning_type(variant) != "one_class":
        return data
    normal = [item for item in data.train if item.label == 0]
    if not normal:
        raise TimidError(f"dataset {data.dataset!r}, task {data.task!r}: no normal training "
                         f"video for the one-class model {cls.name!r}")
    return replace(data, train=normal)


def checkpoint_callbacks(module: MistakeModel, out_dir: Path) -> tuple[ModelCheckpoint, ExactResume]:
    """The one place checkpoints are saved: ``best.ckpt``, chosen by the model's
    :meth:`~MistakeModel.checkpoint_monitor` (the last epoch when none; weights and
    hyper-parameters only, a third of a resumable checkpoint), and ``last.ckpt``
    every fifth epoch and after the last, with the random states
    (:class:`timid.checkpointing.ExactResume`)."""
    monitor = module.checkpoint_monitor()
    metric, mode = monitor if monitor else (None, "min")
    best = ModelCheckpoint(dirpath=out_dir / "checkpoints", filename="best", monitor=metric,
                           mode=mode, save_last=False, save_weights_only=True,
                           enable_version_counter=False)
    return best, ExactResume(out_dir / "checkpoints" / "last.ckpt")


def stopping_callbacks(module: MistakeModel) -> list[EarlyStopping]:
    """Stopping a training once the kept checkpoint's metric has not improved for the recipe's
    ``patience`` epochs (none without a patience): an improvement is what the checkpoint rule
    counts as one (strictly better), so every epoch stopping skips is one after which the kept
    checkpoint could only have changed by a later improvement. Its state rides in
    ``last.ckpt``, so a resumed training stops where the uninterrupted one would."""
    patience = getattr(module.recipe, "patience", None)
    monitor = module.checkpoint_monitor()
    if patience is None or monitor is None:
        return []
    metric, mode = monitor
    return [EarlyStopping(monitor=metric, mode=mode, patience=patience, min_delta=0.0,
                          check_finite=False, check_on_train_epoch_end=False)]


FEATURE_OPTIONS = ("backbone", "prompt_encoder")  # the options of a Run that are not settings
EXISTING = ("refuse", "resume", "replace")  # what train does with a run already in its folder


@dataclass(frozen=True)
class Run:
    """One training as a value: a model (``variant`` ``None``: its first) trained with ``seed`` on
    one task key of a dataset, read through the features of ``backbone`` and ``prompt_encoder``
    (``None``: the profile's ``features``), with the model's section of ``profile`` as its
    settings and ``settings`` replacing some of their fields (``epochs`` is one)."""

    dataset: str
    task: str
    model: str = "timid"
    variant: str | None = None
    seed: int = 0
    profile: str = "default"
    backbone: str | None = None
    prompt_encoder: str | None = None
    settings: dict[str, Any] = field(default_factory=dict, hash=False)

    @classmethod
    def from_options(cls, dataset: str, task: str, options: dict[str, Any], **fields: Any) -> Run:
        """A run from flat options, as the CLI and the experiments hold them: ``backbone`` and
        ``prompt_encoder`` name its features, every other entry is a setting."""
        features = {k: options[k] for k in FEATURE_OPTIONS if k in options}
        return cls(dataset, task, **fields, **features,
                   settings={k: v for k, v in options.items() if k not in FEATURE_OPTIONS})

    def resolved(self) -> Run:
        """The same run with its variant named, after checking the model has it."""
        spec = get_spec(self.model)
        variant = self.variant or spec.variants[0]
        if variant not in spec.variants:
            raise TimidError(f"unknown variant {variant!r} of model {self.model!r} "
                             f"(choose from: {', '.join(spec.variants)})")
        return replace(self, variant=variant)

    def folder(self, runs: str | os.PathLike | None = None) -> Path:
        """Its run folder under ``runs`` (default ``$TIMID_RUNS``): :func:`timid.paths.run_dir`."""
        run = self.resolved()
        return paths.run_dir(paths.runs_dir() if runs is None else runs, run.dataset, run.task,
                             run.model, run.variant, run.seed)


def train(run: Run, *, out: str | os.PathLike | None = None,
          data_root: str | os.PathLike | None = None, hardware: Hardware = CPU,
          existing: str = "refuse", wait: bool = False, progress: bool = True, test: bool = True,
          trained_as: str | os.PathLike | None = None) -> TrainResult:
    """Train a registered model on one task, keep its validation checkpoint and test it.

    ``run.task`` is a task key (:mod:`timid.tasksets`): one task, ``all`` (one model for every
    task, each video with its own prompts), or a held-out task (``all-but-ordering``:
    trained on the others, tested on it only); several tasks need a model that declares
    :attr:`~timid.models.base.MistakeModel.multi_task`. The run goes to ``out`` (default
    :meth:`Run.folder`).

    ``existing`` says what to do with a run already in that folder: ``refuse`` (an error,
    never overwritten), ``resume`` (continue exactly from ``<out>/checkpoints/last.ckpt``,
    written every fifth epoch with the random states, :mod:`timid.checkpointing`; start when
    there is none; a finished run, ``metrics.json`` there, is returned with
    ``already_finished`` and nothing done) or ``replace`` (train again in a new folder that
    replaces ``<out>`` only once it has finished). Returns the kept checkpoint and its test
    metrics per domain (empty on DDP ranks other than 0, which do not evaluate, and with
    ``test=False``, which never reads the test split).

    ``trained_as``: the kept checkpoint of a finished run that learnt what this one would
    (the same model, settings, seed, training and validation videos, e.g. the one-task twin
    of a leave-one-task-out run on a dataset of two tasks, :func:`timid.twins.training_twin`): its
    weights are taken, with no training, after checking that both models are built alike.

    One process at a time trains into a run folder (:func:`timid.locks.run_lock`); another
    is :class:`timid.locks.Busy`, or with ``wait`` waits for it.
    """
    if existing not in EXISTING:
        raise TimidError(f"unknown existing={existing!r} (choose from: {', '.join(EXISTING)})")
    # an unknown task, or one the dataset does not hold: TimidError naming the choices
    selection = tasksets.resolve(run.task, None, lambda: dataset_tasks(run.dataset, data_root))
    run = run.resolved()
    hardware = hardware.checked()
    cls = get_model(run.model)
    if selection.single is None and not cls.multi_task:
        raise TimidError(f"model {run.model!r} learns one task at a time (it takes no per-video "
                         f"prompts): train it with one --task, not {run.task!r}")
    settings = model_settings(cls, run.profile, run.settings)
    features = get_profile(run.profile).features
    out_dir = (Path(out) if out else run.folder()).absolute()
    with exclusive(run_lock(out_dir), f"run folder {out_dir}", wait):
        last, finished = out_dir / "checkpoints" / "last.ckpt", out_dir / "metrics.json"
        if existing == "replace" and hardware.processes > 1:
            raise TimidError("--force trains in a new folder per process: not with --devices or "
                             "--num-nodes > 1; "
                             "remove the old run or choose another --out")
        if existing == "resume" and finished.is_file():
            found = read_json(finished)  # its checkpoint relative to the run folder (or absolute)
            return TrainResult(out_dir, out_dir / found["checkpoint"], found["test"],
                               already_finished=True, train_seconds=found.get("train_seconds"))
        if (last.exists() or finished.exists()) and existing == "refuse":
            raise TimidError(f"{out_dir}: a run is already there; pass --resume to continue it, "
                             "--force to train it again, or choose another --out")
        threads = torch_threads(FEATURES_THREADS) if cls.inputs == "features" else nullcontext()
        with replacing(out_dir) if existing == "replace" else nullcontext(out_dir) as run_dir, threads:
            data = load_training_data(run.dataset, run.task, run.backbone or features.backbone,
                                      run.prompt_encoder or features.prompt_encoder, data_root,
                                      run.seed)
            return _fit(cls, settings, run, run_dir, out_dir, data, hardware=hardware,
                        progress=progress, test=test, trained_as=trained_as)


def _fit(cls, settings, run: Run, run_dir: Path, out_dir: Path, data: TrainingData, *,
         hardware: Hardware, progress: bool, test: bool,
         trained_as: str | os.PathLike | None = None) -> TrainResult:
    """Fit in ``run_dir`` (``out_dir`` itself, or its replacement being built) and test."""
    check_splits(data, features=cls.inputs == "features", test=test)
    learn = training_items(cls, run.variant, data)
    # the variant's own recipe says how many trainings (a release variant trains once)
    recipe = cls.training_recipe(settings, run.variant, learn.task)
    restarts = getattr(recipe, "most_restarts", 1)
    if restarts > 1 and trained_as is None and cls.variant_learning_type(run.variant) != "zero_shot":
        if hardware.processes > 1:
            raise TimidError("restarts > 1 trains its restarts one after another in one "
                             "process: not with --devices or --num-nodes > 1")
        best, seconds = _fit_restarts(cls, settings, recipe, run, run_dir, learn, data,
                                      hardware=hardware, progress=progress)
        global_zero = True
    else:
        best, seconds, global_zero = _fit_once(cls, settings, run, run.seed, run_dir, learn,
                                               hardware=hardware, progress=progress,
                                               trained_as=trained_as)
    final = out_dir / best.relative_to(run_dir)  # where it stays once a replacement is in place
    if global_zero:
        store_validation_alarm(best, data.val)
    if not global_zero or not test:
        return TrainResult(out_dir, final, train_seconds=seconds)
    metrics, scored = evaluate_tests(load(best), data.tests)
    save_test_scores(run_dir / TEST_SCORES, scored)
    atomic_write_json(run_dir / "metrics.json", {  # the checkpoint relative to the run folder
        "checkpoint": str(best.relative_to(run_dir)), "model": run.model, "variant": run.variant,
        "task": run.task, "dataset": run.dataset, "seed": run.seed, "test": metrics, "train_seconds": seconds})
    return TrainResult(out_dir, final, metrics, train_seconds=seconds)


def _fit_once(cls, settings, run: Run, seed: int, run_dir: Path, learn: TrainingData, *,
              hardware: Hardware, progress: bool,
              trained_as: str | os.PathLike | None = None) -> tuple[Path, float, bool]:
    """One fit with ``seed`` in ``run_dir``: its kept checkpoint, the fit's seconds and whether
    this process is the global rank zero."""
    last = run_dir / "checkpoints" / "last.ckpt"
    L.seed_everything(seed, workers=True, verbose=False)
    module = cls.from_data(learn, settings, run.variant)
    checkpoints, exact = checkpoint_callbacks(module, run_dir)
    loader = module.loader_arguments()
    datamodule = VideoDataModule(learn, loader["batch_size"],
                                 loader.get("max_seqlen"), inputs=cls.inputs)
    with quiet_lightning(not progress):
        trainer = L.Trainer(**(hardware.trainer_arguments() | {
            "deterministic": True, "logger": CSVLogger(run_dir, name="logs"),
            "callbacks": [checkpoints, exact, *stopping_callbacks(module)], "plugins": [AtomicCheckpointIO()],
            "enable_progress_bar": progress,
            "enable_model_summary": False, "log_every_n_steps": 1, "num_sanity_val_steps": 0,
        } | module.trainer_arguments()))
        seconds = 0.0
        if trained_as is not None:
            take_weights(module, load(trained_as, model=module.name), Path(trained_as))
        if trained_as is not None or cls.variant_learning_type(run.variant) == "zero_shot":
            trainer.strategy.connect(module)
            trainer.save_checkpoint(last, weights_only=False)
        else:
            start = time.perf_counter()
            trainer.fit(module, datamodule=datamodule, ckpt_path=last if last.exists() else None)
            seconds = round(time.perf_counter() - start, 2)
    return Path(checkpoints.best_model_path or last), seconds, trainer.is_global_zero


RESTARTS = "restarts.json"  # beside metrics.json: every restart's validation reading


def kept_restart(readings: list[dict], bar: float) -> dict:
    """Of restarts' validation readings, the one a run keeps: of those sufficient for the share
    ``bar`` of the validation mistake videos, the one flagging the smallest share of each (then
    the earlier); none sufficient, the most sufficient (then the one flagging less, the earlier)."""
    sufficient = [r for r in readings if r["val_sufficiency"] >= bar]
    if sufficient:
        return min(sufficient, key=lambda r: (r["val_flagged"], r["restart"]))
    return most_sufficient(readings)


def most_sufficient(readings: list[dict], bar: float | None = None) -> dict:
    """Of restarts' validation readings the most sufficient (then the one flagging less, the
    earlier): :func:`kept_restart` when none is sufficient for its bar, and the rule it is
    compared with (``bar`` unused: every bar keeps the same one)."""
    return max(readings, key=lambda r: (r["val_sufficiency"], -r["val_flagged"], -r["restart"]))


def enough_restarts(readings: list[dict], recipe) -> bool:
    """Whether a run of ``recipe`` stops training restarts after ``readings``: ``restarts`` of
    them, and one sufficient for ``recipe.sufficient`` or ``most_restarts`` in all."""
    if len(readings) >= recipe.most_restarts:
        return True
    return len(readings) >= recipe.restarts and \
        any(r["val_sufficiency"] >= recipe.sufficient for r in readings)


def _fit_restarts(cls, settings, recipe, run: Run, run_dir: Path, learn: TrainingData,
                  data: TrainingData, *, hardware: Hardware, progress: bool) -> tuple[Path, float]:
    """``recipe.restarts`` fits, and more up to ``recipe.most_restarts`` while none is
    sufficient for the share ``recipe.sufficient`` of the validation mistake videos; restart
    ``k`` trains with seed ``run.seed * most_restarts + k`` in ``<run_dir>/restarts/<k>``
    (:func:`enough_restarts`). The kept one is, of those sufficient for ``recipe.sufficient`` on
    validation (:func:`timid.evidence.evidence_sufficiency`, video labels only), the one that
    flags the smallest share of each validation mistake video
    (:func:`timid.evidence.flagged_share`; :func:`kept_restart`). Its checkpoints and logs are
    copied to ``<run_dir>/checkpoints`` and ``<run_dir>/logs``, as one training leaves them;
    ``restarts.json`` records every restart's reading. A finished restart (its ``kept.json``
    there) is read again, not trained; an unfinished one resumes."""
    videos = [LoadedVideo.of(item) for item in data.val]

    readings, seconds = [], 0.0
    while not enough_restarts(readings, recipe):
        k = len(readings)
        folder = run_dir / "restarts" / str(k)
        kept = folder / "kept.json"
        if kept.is_file():
            fitted = read_json(kept)
        else:
            seed = run.seed * recipe.most_restarts + k
            best, took, _ = _fit_once(cls, settings, run, seed, folder, learn,
                                      hardware=hardware, progress=progress)
            fitted = {"restart": k, "seed": seed, "checkpoint": str(best.relative_to(run_dir)),
                      "train_seconds": took}
            atomic_write_json(kept, fitted)
            seconds += took
        readings.append(fitted | _evidence_reading(load(run_dir / fitted["checkpoint"]), videos))
    chosen = kept_restart(readings, recipe.sufficient)
    source = run_dir / chosen["checkpoint"]
    checkpoints = run_dir / "checkpoints"
    for name in (source.name, "last.ckpt"):
        with atomic_path(checkpoints / name) as part:
            shutil.copyfile(source.parent / name, part)
    logs = source.parents[1] / "logs"  # <run_dir>/restarts/<k>/logs: the kept training's curves
    shutil.rmtree(run_dir / "logs", ignore_errors=True)
    shutil.copytree(logs, run_dir / "logs")
    atomic_write_json(run_dir / RESTARTS, {"chosen": chosen["restart"], "restarts": readings})
    return checkpoints / source.name, round(seconds, 2)


def _evidence_reading(module: MistakeModel, videos: list) -> dict[str, float]:
    """What the restarts choose by, on the validation videos (video labels only)."""
    from timid.evidence import evidence_sufficiency, flagged_share

    scores, _ = score_items(module, videos)
    probabilities = [v.probabilities for v in scores]
    return {"val_sufficiency": evidence_sufficiency(module, videos, probabilities),
            "val_flagged": flagged_share(videos, probabilities),
            "val_video_auc": video_metrics(scores)["video_roc_auc"]}


def store_validation_alarm(best: Path, validation: list) -> None:
    """The monitor's alarm chosen on the validation videos, stored in the kept checkpoint
    (features models whose validation split has both classes; :mod:`timid.monitor.validation`)."""
    from timid.monitor.validation import choose_alarm, store_alarm

    module = load(best)
    if module.inputs != "features":
        return
    settings = choose_alarm(module, [LoadedVideo.of(item) for item in validation])
    if settings is not None:
        store_alarm(best, settings)


def load(ckpt: str | os.PathLike, model: str | None = None,
         task: str | None = None) -> MistakeModel:
    """The model a checkpoint holds, on CPU in eval mode.

    ``model``/``task`` given: a checkpoint of another model or task is a one-line
    error naming both. A file that is no model checkpoint is a one-line error too.
    """
    path = Path(ckpt)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: checkpoint not found")
    checkpoint = AtomicCheckpointIO().load_checkpoint(path)  # weights-only, errors named
    name = checkpoint.get(CHECKPOINT_KEY) if isinstance(checkpoint, dict) else None
    if name is None:
        raise TimidError(f"{path}: not a timid checkpoint (no {CHECKPOINT_KEY!r} entry)")
    if model is not None and name != model:
        raise TimidError(f"{path}: a checkpoint of model {name!r}, not {model!r}")
    cls = get_model(name)
    try:
        module = cls.load_from_checkpoint(path, map_location="cpu", weights_only=True)
    except Exception as err:
        raise TimidError(f"{path}: not a readable {name} checkpoint "
                         f"({describe_load_error(err)})") from None
    if task is not None and module.task != task and task not in prompt_tasks(module):
        raise TimidError(f"{path}: checkpoint trained for task {module.task!r}, not {task!r}")
    return module.eval()


def prompt_tasks(module: MistakeModel) -> tuple[str, ...]:
    """The tasks a checkpoint has prompts for: those its task key ``all`` stands for
    (empty for a one-task model)."""
    return tuple(getattr(module, "prompt_tasks", ()))


def scoring_task(module: MistakeModel, ckpt: str | os.PathLike, task: str | None = None) -> str:
    """The task a video is scored for: ``task`` when given, else the one the checkpoint was
    trained on; a checkpoint of several tasks needs ``task`` (a one-line error naming them)."""
    if task is not None:
        return task
    tasks = prompt_tasks(module)
    if len(tasks) > 1:
        raise TimidError(f"{ckpt}: a model of several tasks ({', '.join(tasks)}); "
                         "say which with --task")
    return tasks[0] if tasks else module.task


def save_test_scores(path: Path, scored: dict[str, list[VideoScores]]) -> None:
    """Each test video's segment probabilities and segment truth, per test set: what a paired
    comparison of two runs on the same videos reads (:mod:`timid.experiments.bootstrap`)."""
    atomic_write_json(path, {name: [{"key": video.key,
                                     "probabilities": [float(p) for p in video.probabilities],
                                     "truth": video.segment_ground_truth().tolist()}
                                    for video in videos]
                             for name, videos in scored.items()})


def score_items(module: MistakeModel, items: list) -> tuple[list[VideoScores], float]:
    """Score every video; returns the scores and the seconds spent in the model.

    A features model gets its features preloaded (the time is the model's alone);
    a frames model reads its frames inside the timed part. One warm-up call first.
    """
    if module.inputs == "features":
        items = [LoadedVideo.of(item) for item in items]
    if items:
        module.score_video(items[0])  # warm-up
    start = time.perf_counter()
    probabilities = [module.score_video(item) for item in items]
    seconds = time.perf_counter() - start
    scores = [VideoScores(item.key, item.label, probs, item.load_frame_labels(),
                          item.segment_length) for item, probs in zip(items, probabilities)]
    return scores, seconds


def evaluate_tests(module: MistakeModel, tests: dict[str, list]
                   ) -> tuple[dict[str, dict[str, float]], dict[str, list[VideoScores]]]:
    """Metrics (with ``inference_seconds``) and scored videos of each test set.

    Test sets of several tasks (``<domain>/<task>``) also give the metrics of each domain
    over all its tasks' videos together, named by the domain (overall), when it has
    more than one task.
    """
    metrics, scored = {}, {}
    pooled: dict[str, list[str]] = {}
    for name, items in tests.items():
        scores, seconds = score_items(module, items)
        metrics[name] = evaluate_scores(scores) | {"inference_seconds": seconds}
        scored[name] = scores
        domain, separator, _ = name.partition(TASK_SEPARATOR)
        if separator:
            pooled.setdefault(domain, []).append(name)
    for domain, names in pooled.items():
        if len(names) > 1:
            videos = [video for name in names for video in scored[name]]
            seconds = sum(metrics[name]["inference_seconds"] for name in names)
            metrics[domain] = evaluate_scores(videos) | {"inference_seconds": seconds}
    return metrics, scored


def domain_test_sets(module: MistakeModel, dataset: str, domain: str | None = None,
                     data_root: str | os.PathLike | None = None) -> dict[str, list]:
    """The test items of ``dataset`` for the checkpoint's task(s), per domain (and task)."""
    task, meta = module.task, module.feature_meta
    if domain is not None and domain not in TEST_DOMAINS:
        raise TimidError(f"unknown domain {domain!r} (choose from: {', '.join(TEST_DOMAINS)})")
    selection = tasksets.parse(task, prompt_tasks(module) or None)
    tests = test_sets(dataset, selection.test, meta.get("backbone"), selection.single is None,
                      data_root, (domain,) if domain else MANIFEST_DOMAINS)
    if domain:
        tests = {name: items for name, items in tests.items()
                 if name.partition(TASK_SEPARATOR)[0] == domain}
    if not tests:
        raise TimidError(f"dataset {dataset!r}: the test split of task {task!r}"
                         f"{f' in domain {domain!r}' if domain else ''} is empty")
    return tests


def evaluate(ckpt: str | os.PathLike, dataset: str, domain: str | None = None,
             data_root: str | os.PathLike | None = None,
             out: str | os.PathLike | None = None) -> dict[str, dict[str, float]]:
    """Every metric of a checkpoint on a dataset's test split, per domain; optionally saved."""
    module = load(ckpt)
    metrics = evaluate_tests(module, domain_test_sets(module, dataset, domain, data_root))[0]
    if out:
        atomic_write_json(out, {"checkpoint": str(ckpt), "model": module.name,
                                "dataset": dataset, "task": module.task, "test": metrics})
    return metrics


def predict(video: str | os.PathLike, ckpt: str | os.PathLike, task: str | None = None,
            threshold: float = DEFAULT_THRESHOLD, fps: float | None = None) -> Prediction:
    """Frame mistake probabilities of a video file, from a checkpoint alone; its intervals in
    seconds at ``fps``, else the video's own (checked) rate, else the checkpoint's. ``task``:
    the checkpoint's own by default (:func:`scoring_task`).

    The video becomes an item as the model reads it (:func:`timid.predict.video_item`);
    every frame takes its segment's probability.
    """
    video = Path(video)
    module = load(ckpt, task=task)
    task = scoring_task(module, ckpt, task)
    meta = module.feature_meta
    fps = video_fps(video, meta.get("fps", 16), fps)  # an implausible rate stops before the work
    item, n_frames = video_item(module, video, task, ckpt)
    length = item.segment_length
    probabilities = module.score_video(item)
    frames = segments_to_frames(probabilities, n_frames, length)
    return Prediction(video, task, fps, frames, threshold,
                      mistake_intervals(frames, fps, threshold))
