"""Profiles: the one place that says how big each run is.

``tiny`` runs the whole pipeline in a few minutes (CI), ``default`` is what a
user runs on a 2-core CPU, ``paper`` is the paper's scale. Each profile has a
section per stage; stages read only their own section. The dataset a profile
generates is named after the profile, its robot-arm dataset ``<profile>-arm``.

A profile with other tasks is named by its tasks: ``tiny-response+absence`` is
``tiny`` whose dataset holds the tasks response and absence (:func:`with_tasks`),
so its dataset, ``tiny-response+absence``, never replaces ``tiny``'s.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace
from typing import Any

from timid.errors import TimidError
from timid.features.config import FeatureConfig
from timid.models.lstm_ae.config import LSTMAESettings
from timid.models.pel4vad.config import PEL4VADSettings
from timid.models.qwen_vl.config import QwenVLConfig
from timid.models.timid.config import TIMIDSettings
from timid.sim.config import ArmConfig, DatasetConfig


@dataclass(frozen=True)
class ExperimentConfig:
    """The book's experiment chapters (:mod:`timid.experiments`)."""

    seeds: int = 3  # training seeds of every configuration a claim rests on (data generated once)
    # seeds of the rows no claim of the results page rests on (chapter 05's release rows, its
    # no-prior and no-causal variants and its shuffled-time control, chapter 08's together and
    # unseen runs, chapter 09's perfect perception); None: ``seeds``
    side_seeds: int | None = None
    # tasks of chapter 05's side rows (the variants no claim compares, the release rows, the
    # shuffled-time control; the claimed ablations train every task); None: every task
    ablation_tasks: tuple[str, ...] | None = None
    # timid_pseudo's synthesis variants in chapter 08's normal-only comparison; None: every one
    synthesis: tuple[str, ...] | None = None
    jobs: int = 1  # training cells run at once, each in its own process (timid.experiments.grid)

    def __post_init__(self):
        if self.seeds < 1 or not (self.side_seeds is None or 1 <= self.side_seeds <= self.seeds):
            raise ValueError(f"experiments: seeds {self.seeds} and side_seeds {self.side_seeds}: "
                             "need 1 <= side_seeds <= seeds (the side rows' seeds are the "
                             "first of the claims' seeds)")


@dataclass(frozen=True)
class Profile:
    name: str
    description: str
    dataset: DatasetConfig = field(default_factory=DatasetConfig)
    arm: ArmConfig = field(default_factory=ArmConfig)
    features: FeatureConfig = field(default_factory=FeatureConfig)
    train: TIMIDSettings = field(default_factory=TIMIDSettings)
    lstm_ae: LSTMAESettings = field(default_factory=LSTMAESettings)
    pel4vad: PEL4VADSettings = field(default_factory=PEL4VADSettings)
    qwen_vl: QwenVLConfig = field(default_factory=QwenVLConfig)
    experiments: ExperimentConfig = field(default_factory=ExperimentConfig)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


PROFILES: dict[str, Profile] = {
    "tiny": Profile(
        name="tiny",
        description="CI smoke scale: the whole pipeline in a few minutes",
        dataset=DatasetConfig(
            layouts=1, plans_per_layout_task=6, image_size=96, fps=8,
            episode_seconds=20.0, shifted_per_task=2,
        ),
        arm=ArmConfig(episodes=12, image_size=96, fps=8),
        features=FeatureConfig(input_size=96, frames_per_segment=2, batch_size=32),
        train=TIMIDSettings(epochs=3, batch_size=4, lr=1e-3),
        lstm_ae=LSTMAESettings(epochs=3, batch_size=4),
        pel4vad=PEL4VADSettings(epochs=3, batch_size=4),
        qwen_vl=QwenVLConfig(frames_per_segment=2, frame_size=56, segment_batch=4),
        experiments=ExperimentConfig(seeds=1, ablation_tasks=("ordering",)),
    ),
    "default": Profile(
        name="default",
        description="the embedded default: a 2-core CPU in well under an hour",
        # 24 test executions per task as the paper profile's 26 per layout and task give, rendered
        # and read at 160 px instead of 224 (half the pixels) to keep within the time budget; and
        # 24 shifted-domain test executions per task (12 a class), so that the sim-to-real test
        # rests on as many executions as the simulated one.
        dataset=DatasetConfig(image_size=160, shifted_per_task=24),
        # Perception: EfficientNet-Lite0's stride-16 map on a 5 x 5 grid, the best of the
        # poolings swept on the validation split (book/tables/features_default.csv, python -m
        # timid.experiments.pooling, each proposition by its better read-out), read by linear
        # probes of the task's propositions fitted on the train split with the simulator's scene
        # state, never the mistake labels (backbone propositions, timid.features.propositions);
        # robots at both at once as the product of the lion and ball probes, its better read-out
        # there (validation AP 97.5 against 92.6 by its own probe on mutex, 94.7 against 88.2 on
        # ordering). TIMID on the grid's 2800 dimensions overfits (book/tables/sweep_grid_default.csv:
        # validation F1 20.3 +- 20.0 mutex, 19.3 +- 12.1 ordering), on the pooled head it hardly
        # finds the mistake (36.0 +- 7.5 and 25.1 +- 15.7, book/tables/sweep_default.csv); on the
        # probes it localises it.
        features=FeatureConfig(input_size=160, backbone="propositions"),
        # Chosen on validation only, on these features. The restart rule: every restart of every
        # seed 0-4 trained and read (book/tables/restarts_default.csv, python -m
        # timid.experiments.restarts), each rule replayed on validation. Keeping the most
        # sufficient left ordering's seeds apart: that restart may flag the mistake and the
        # segments after it. So a run keeps, of the restarts sufficient for a share of the
        # validation mistake videos, the one flagging the least. Six restarts, and up to twelve
        # while none is sufficient: with six, ordering seed 0 has none sufficient and keeps a
        # misplaced one (validation F1 61.3 +- 31.0 over the seeds; up to twelve: 72.2 +- 11.0,
        # and 77.2 +- 6.1 against 69.9 +- 13.8 on perfect perception, restarts_default_trace.csv).
        # The bar: 0.6, the best mean over both backbones and tasks (validation F1 80.4 on the
        # trace, 0.3-0.5 there 72.6; 77.2 on the propositions at every bar 0.4-0.7). The
        # conjunction's own probe ties with its product here (78.2 against 77.2, inside
        # ordering's spread), so the product stays, the better perception. Each training stops
        # once its kept checkpoint's metric has not improved for 25 epochs: the fewest that leave
        # 59 of 60 trainings as they are, at 71 % of their epochs. Then lr and contrastive weight
        # swept again with this rule (book/tables/sweep_propositions_default.csv: lr 5e-5, 2e-4,
        # 1e-3 x contrastive weight 1, 0, five seeds, validation segment F1 of the kept
        # checkpoint): lr 5e-5 without the contrastive term has the best mean over both tasks
        # (mutex 80.5 +- 0.8, ordering 76.0 +- 1.0; lr 1e-3 without it, the study's recipe,
        # 82.3 +- 0.2 and 72.2 +- 11.0; with the paper's term every point 12 or more below).
        # The restarts studies above were run again with it (their tables are of this recipe).
        train=TIMIDSettings(lr=5e-5, contrastive_weight=0.0, restarts=6, max_restarts=12,
                            sufficient=0.6, patience=25),
        # The arm block (generation, extraction, 9 trainings at jobs=2, notebook 01's probe) may
        # add ~6 min to `make reproduce`. Measured at 160 px beside other jobs (load 4-9 on the 2
        # cores), wall s (CPU s): 70 episodes at 10 fps: generation 266 (456), 3.8 s an episode,
        # extraction 49 (66), the 9 trainings 193 (301; TIMID 54, PEL4VAD 44, LSTM-AE 15 each),
        # ~6.9 min even on two free cores. 8 fps cuts generation by ~19 % (extraction and
        # training cost per video, not per frame). These 60 episodes at 8 fps: generation 237
        # (318), 3.9 s an episode, extraction 69 (76), trainings 197 (252; TIMID 60, PEL4VAD 42,
        # LSTM-AE 17), probe 17 (13): 8.7 min at that load, 659 CPU-s, ~5.5-6 min on two free
        # cores. 18 test episodes (9 a class) at the robot default's test_fraction.
        arm=ArmConfig(episodes=60, fps=8, test_fraction=0.3),
        # PEL4VAD's source lists every crop file of every video as a sample: UCF-Crime's 1610
        # training videos x 10 crops = 16,100 samples, 126 batches of 128 an epoch. Here an epoch
        # is one pass over the videos (one random crop each, timid.data.loaders), as for every model; our
        # 132 training videos a task (one crop each): batches of 16 keep several steps an epoch,
        # 9 (one batch of 128 would give 1; the source's 126 would take batches of about one
        # video). The release variant has TIMID's authors' batches of 12 (11 steps).
        pel4vad=PEL4VADSettings(batch_size=16),
        # two single-threaded trainings at once: ~2x the cells per hour of one on both cores;
        # the ablations on ordering only, the task whose mistakes are about order; of the
        # normal-only TIMID only the mixed synthesis (reorder and overlap alone: tiny, paper);
        # five seeds, the fewest a paired interval over seeds and executions is read from, for
        # every row a claim rests on; three for the others, which keeps `make reproduce` within
        # its time (they are 40 % of the trainings)
        experiments=ExperimentConfig(seeds=5, side_seeds=3, jobs=2, ablation_tasks=("ordering",),
                                     synthesis=("mixed",)),
    ),
    "paper": Profile(
        name="paper",
        description="the paper's scale: the authors' release, 945 simulated videos of 2000-2800 frames",
        # The authors' release: 507 mutex and 438 ordering simulated videos (three views each),
        # 2000-2800 frames at 30 fps, 3 layouts. 56 and 49 executions per layout give 504 and 441
        # videos; 80 s +- 15 % gives 2040-2760 frames.
        dataset=DatasetConfig(
            plans_per_layout_task=(56, 49), episode_seconds=80.0, length_jitter=0.15, fps=30,
            test_fraction=0.2,
        ),
        # BridgeData V2 in the paper: its first 1000 episodes, 20 % test
        arm=ArmConfig(episodes=1000, image_size=224),
        features=FeatureConfig(crops=10, frames_per_segment=16),
    ),
}


class UnknownProfileError(KeyError):
    """A profile name that is not defined."""

    def __str__(self) -> str:
        return f"unknown profile {self.args[0]!r} (choose from: {', '.join(PROFILES)})"


TASKS_SEPARATOR = "-"  # between a profile's name and the tasks of a profile with other tasks


def with_tasks(profile: Profile, tasks) -> Profile:
    """``profile`` with a dataset of ``tasks`` (library order), named ``<profile>-<t1>+<t2>``
    unless they are its own. A task the profile gives no execution count of gets its largest;
    the ablations keep the tasks they share (none: every task)."""
    from timid.specs import TASKS, get_task

    for task in tasks:
        get_task(task)  # unknown: the choices named
    tasks = tuple(t for t in TASKS if t in set(tasks))
    config = profile.dataset
    if tasks == config.tasks:
        return profile
    counts = config.plans_per_layout_task
    if isinstance(counts, (tuple, list)):
        own = dict(zip(config.tasks, counts))
        counts = tuple(own.get(t, max(counts)) for t in tasks)
    ablation = tuple(t for t in profile.experiments.ablation_tasks or () if t in tasks) or None
    return replace(profile, name=f"{profile.name}{TASKS_SEPARATOR}{'+'.join(tasks)}",
                   dataset=replace(config, tasks=tasks, plans_per_layout_task=counts),
                   experiments=replace(profile.experiments, ablation_tasks=ablation))


def get_profile(name: str, **overrides: Any) -> Profile:
    """Return the named profile (or one with other tasks, :func:`with_tasks`); ``overrides``
    replace whole sections."""
    base, separator, tasks = name.partition(TASKS_SEPARATOR)
    try:
        profile = PROFILES[name] if name in PROFILES or not separator else \
            with_tasks(PROFILES[base], tasks.split("+"))
    except KeyError:
        raise UnknownProfileError(name) from None
    if profile.name != name:
        raise TimidError(f"profile {name!r}: call it {profile.name!r} (its tasks in library order, "
                         "none when they are the profile's own)")
    return replace(profile, **overrides) if overrides else profile
