"""What ``timid reproduce --profile P`` will do, stage by stage, and how long it should take.

:func:`stage_work` counts a profile's work without running anything: **generation** (its
multi-robot dataset from the plan of every execution, the robot-arm dataset; frames rendered
a view), **extraction** (the videos of both datasets, the backbone frames their segments
take) and **training** (every cell of the book's grids, :mod:`timid.experiments.chapters`
and :mod:`timid.experiments.multitask`, with their restarts and epochs: video-epochs and
segment-epochs). The unit costs are CPU-seconds of one core per unit, measured by
``make benchmark`` (``tests/benchmarks/test_unit_costs.py``, four sections of the results file,
kept in ``book/tables/unit_costs.json`` by :func:`write_page`): generation per frame and view
and each profile's backbone per frame (its network, as far as that backbone runs it), at
several image sizes (the paper's among them: a slice of its executions at full length,
:func:`by_pixels` in between and beyond), training per
training, per video-epoch and per segment-epoch of each model. A stage's jobs (episodes,
videos, cells) are independent, so its wall time on ``cores`` is its CPU time over
``min(cores, jobs)``: an ideal that a shared file system and a stage's longest job keep real
runs above. Beside it each stage pays, one after another, the start of each of its notebooks
(a kernel, papermill and the chapters' imports: wall seconds) and chapter 07 draws its
score-cursor players frame by frame (:func:`timid.viz.qualitative.drawn_frames`, wall seconds
a drawn frame), both measured by the same benchmarks.

Frames a view: an execution lasts the profile's ``episode_seconds`` on average (its lengths
are drawn around it), an arm episode :data:`ARM_SECONDS` (its script's pace, measured).
"""

from __future__ import annotations

import os
from collections import Counter
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from timid import paths
from timid.benchmarks import UNIT_COSTS, results_path
from timid.errors import TimidError
from timid.features.segments import SEGMENT_LENGTH
from timid.io import read_json

#: The mean length of an arm episode in seconds: 7.55 s over the 60 episodes of the default
#: profile's arm dataset (5.9-10.4 s), set by the script's pace, not by the profile.
ARM_SECONDS = 7.55
#: The mean epoch of a training's kept checkpoint (its last strict improvement of the
#: recipe's select metric): 11.3 over the 60 TIMID trainings of the default profile's first
#: restarts study (lr 1e-3, six restarts of seeds 0-4, all 50 epochs trained). A recipe with a
#: ``patience`` trains about that many epochs, its patience and one more (at most ``epochs``).
KEPT_EPOCH = 11.3
STAGES = ("generation", "extraction", "training")
#: The benchmark results' sections of the unit costs (``tests/benchmarks/test_unit_costs.py``).
VIDEO_SECTION, TRAINING_SECTION = "unit_costs_video", "unit_costs_training"
PARALLEL_SECTION, NOTEBOOK_SECTION = "unit_costs_parallel", "unit_costs_notebook"
#: The notebooks that hold each stage in ``timid reproduce`` (by stem): 01 generates both
#: datasets, 02 extracts their features, the rest train and test the grids' cells.
STAGE_NOTEBOOKS = {
    "generation": ("01_dataset",),
    "extraction": ("02_features",),
    "training": ("03_train", "04_sim2real", "05_ablations", "06_baselines", "07_qualitative",
                 "08_multitask", "09_signal", "results"),
}
QUALITATIVE = "07_qualitative"  # draws a score-cursor player of one test video a task


@dataclass(frozen=True)
class StageWork:
    """One stage's work: what it makes (``counts``, for people), its CPU-seconds of one core
    (``None`` without unit costs), its independent jobs (``jobs``) and its wall seconds that
    no core count shortens (``serial_seconds``: its notebooks' starts, chapter 07's drawing)."""

    stage: str
    counts: dict[str, int]
    cpu_seconds: float | None
    jobs: int
    parts: dict[str, float] = field(default_factory=dict)  # CPU-seconds per dataset or model
    serial_seconds: float = 0.0

    def wall_seconds(self, cores: int, effective: dict[str, float] | None = None) -> float | None:
        """The stage's wall time on ``cores``, its jobs spread evenly: as many cores' work at
        once as ``effective`` says they are worth (measured on this machine), else as many,
        and its serial seconds after."""
        if self.cpu_seconds is None:
            return None
        busy = max(1, min(cores, self.jobs))
        return self.cpu_seconds / float((effective or {}).get(str(busy), busy)) + self.serial_seconds


def unit_costs_of(results: dict[str, Any]) -> dict[str, Any] | None:
    """The unit costs in a benchmark results file's content (its :data:`VIDEO_SECTION`,
    :data:`TRAINING_SECTION` and :data:`NOTEBOOK_SECTION` together, dated by the latest), or
    ``None`` without all three."""
    sections = results.get("sections", {})
    video, training, notebook = (sections.get(name) for name in
                                 (VIDEO_SECTION, TRAINING_SECTION, NOTEBOOK_SECTION))
    if not (video and training and notebook):
        return None
    parallel = sections.get(PARALLEL_SECTION, {}).get("effective_cores", {})
    return video | {"training": training["training"], "effective_cores": parallel,
                    "notebook_seconds": notebook["notebook_seconds"],
                    "drawn_frame_seconds": notebook["drawn_frame_seconds"],
                    "measured_at": max(s["measured_at"] for s in (video, training, notebook))}


def load_unit_costs(path: str | os.PathLike | None = None) -> dict[str, Any] | None:
    """The unit costs of the benchmark results file when it has them, else of the committed
    table (:data:`UNIT_COSTS`); ``None`` when neither exists."""
    results = Path(path) if path else results_path()
    measured = unit_costs_of(read_json(results)) if results.is_file() else None
    if measured:
        return measured
    return read_json(UNIT_COSTS) if UNIT_COSTS.is_file() else None


def by_pixels(measured: dict[str, float], size: int) -> float:
    """A cost measured at several image sizes (``{"160": seconds, ...}``) at ``size``: the
    least-squares line in the pixels (``a + b * size**2``) through the measurements; one
    measurement scales with the pixels."""
    sizes = np.array([int(s) for s in measured], dtype=float)
    seconds = np.array([float(c) for c in measured.values()])
    if len(sizes) == 1:
        return float(seconds[0] * (size / sizes[0]) ** 2)
    slope, intercept = np.polyfit(sizes ** 2, seconds, 1)
    return max(float(intercept + slope * size ** 2), 0.0)


def render_cost(costs: dict[str, Any], size: int) -> float:
    """CPU-seconds to simulate, render and encode one frame of one view at ``size`` pixels."""
    return by_pixels(costs["render"], size)


def backbone_cost(costs: dict[str, Any], features) -> float:
    """CPU-seconds of one frame (one crop) of the backbone of ``features`` at its input size."""
    measured = costs["backbone"].get(features.backbone)
    if measured is None:
        raise TimidError(f"the unit costs have no cost of backbone {features.backbone!r}: run "
                         "make benchmark")
    return by_pixels(measured, features.input_size)


def _datasets(profile) -> list[dict[str, Any]]:
    """The profile's generated datasets: per dataset its executions with their split, views
    and frames a view."""
    from timid.sim.arm.config import dataset_name
    from timid.sim.arm.jobs import plan_arm_jobs
    from timid.sim.episodes import plan_jobs
    from timid.sim.record import SHIFTED_VIEWS

    data, arm = profile.dataset, profile.arm
    frames = round(data.episode_seconds * data.fps)
    robots = [{"task": job.task, "split": job.split, "domain": job.domain, "frames": frames,
               "views": len(data.views if job.domain == "sim" else SHIFTED_VIEWS)}
              for job in plan_jobs(data, 0)]
    arm_frames = round(ARM_SECONDS * arm.fps)
    arms = [{"task": "grasp", "split": job.split, "domain": "sim", "frames": arm_frames,
             "views": len(arm.views)} for job in plan_arm_jobs(arm, 0)]
    return [{"name": profile.name, "size": data.image_size, "episodes": robots},
            {"name": dataset_name(profile.name), "size": arm.image_size, "episodes": arms}]


def _segments(episode: dict[str, Any]) -> int:
    """The segments of an execution in :func:`_datasets`, over its views."""
    return episode["frames"] // SEGMENT_LENGTH * episode["views"]


def _generation(datasets, costs) -> StageWork:
    counts, parts = Counter(), {}
    for dataset in datasets:
        frame_views = sum(ep["frames"] * ep["views"] for ep in dataset["episodes"])
        counts["episodes"] += len(dataset["episodes"])
        counts["frames rendered (a view)"] += frame_views
        if costs:
            parts[dataset["name"]] = frame_views * render_cost(costs, dataset["size"])
    return StageWork("generation", dict(counts), sum(parts.values()) if costs else None,
                     counts["episodes"], parts)


def _extraction(datasets, features, costs) -> StageWork:
    counts, parts = Counter(), {}
    per_frame = backbone_cost(costs, features) if costs else None
    for dataset in datasets:
        segments = sum(map(_segments, dataset["episodes"]))
        frames = segments * features.frames_per_segment * features.crops
        counts["videos"] += sum(ep["views"] for ep in dataset["episodes"])
        counts["segments"] += segments
        counts["backbone frames"] += frames
        if costs:
            parts[dataset["name"]] = frames * per_frame
    return StageWork("extraction", dict(counts), sum(parts.values()) if costs else None,
                     counts["videos"], parts)


def grid_cells(profile: str) -> list:
    """Every distinct training cell of the book's chapters at ``profile`` (and the signal
    ladder's perfect-perception cells, on the trace)."""
    from timid.experiments import chapters, multitask

    cells = (chapters.comparison(profile)[0] + chapters.ablation(profile)
             + chapters.releases(profile) + chapters.shuffled(profile) + chapters.arm(profile)[0]
             + multitask.prompt_cells(profile) + multitask.normal_only_cells(profile))
    return list(dict.fromkeys(cells)) + chapters.perfect_perception(profile)


def _train_videos(datasets, dataset: str, task: str) -> tuple[int, int]:
    """The training videos and segments of a cell: those of its dataset's training executions
    of the tasks its key trains on, in every view (a shuffled-time dataset is its source's,
    reordered)."""
    from timid.experiments.shuffle import SUFFIX
    from timid.tasksets import parse

    source = dataset.removesuffix(SUFFIX)
    episodes = next(d["episodes"] for d in datasets if d["name"] == source)
    tasks = parse(task, sorted({ep["task"] for ep in episodes})).train
    chosen = [ep for ep in episodes
              if ep["split"] == "train" and ep["domain"] == "sim" and ep["task"] in tasks]
    return sum(ep["views"] for ep in chosen), sum(_segments(ep) for ep in chosen)


def trained_epochs(recipe) -> float:
    """The epochs a training of ``recipe`` takes: all of them, or with a ``patience`` about
    :data:`KEPT_EPOCH` and the patience and one more (none without a recipe: zero-shot)."""
    if recipe is None:
        return 0
    patience = getattr(recipe, "patience", None)
    return recipe.epochs if patience is None else min(recipe.epochs, KEPT_EPOCH + patience + 1)


def _training(profile, datasets, costs) -> StageWork:
    from timid.models import get_model

    counts, parts = Counter(), Counter()
    cells = grid_cells(profile.name)
    for cell in cells:
        cls = get_model(cell.model)
        recipe = cls.training_recipe(cls.settings(profile), cell.variant, cell.task)
        trainings = getattr(recipe, "restarts", 1) if recipe is not None else 1
        epochs = trainings * trained_epochs(recipe)
        videos, segments = _train_videos(datasets, cell.dataset, cell.task)
        counts["cells"] += 1
        counts["trainings"] += trainings
        counts["video-epochs"] += epochs * videos
        counts["segment-epochs"] += epochs * segments
        if costs:
            unit = costs["training"].get(cell.model)
            if unit is None:
                raise TimidError(f"the unit costs have no training cost of model {cell.model!r}: "
                                 "run make benchmark")
            parts[cell.model] += (trainings * unit["cell_seconds"]
                                  + epochs * videos * unit["video_epoch_seconds"]
                                  + epochs * segments * unit["segment_epoch_seconds"])
    return StageWork("training", dict(counts), sum(parts.values()) if costs else None, len(cells),
                     dict(parts))


def stage_work(profile_name: str, costs: dict[str, Any] | None = None) -> list[StageWork]:
    """The work of each stage of ``timid reproduce --profile profile_name`` (CPU-seconds from
    ``costs``, :func:`load_unit_costs`'s, when given)."""
    from timid.profiles import get_profile

    profile = get_profile(profile_name)
    datasets = _datasets(profile)
    return [_with_serial(stage, profile, costs) for stage in (
        _generation(datasets, costs), _extraction(datasets, profile.features, costs),
        _training(profile, datasets, costs))]


def _with_serial(stage: StageWork, profile, costs) -> StageWork:
    """``stage`` with its notebooks' starts and, in chapter 07's stage, its drawn frames."""
    from timid.book import every_run
    from timid.viz.qualitative import drawn_frames

    stems = STAGE_NOTEBOOKS[stage.stage]
    counts = stage.counts | {"notebooks": sum(run.stem in stems for run in every_run())}
    if QUALITATIVE in stems:
        data = profile.dataset
        counts["frames drawn"] = len(data.tasks) * drawn_frames(round(data.episode_seconds * data.fps),
                                                                data.fps)
    if costs is None:
        return replace(stage, counts=counts)
    return replace(stage, counts=counts, serial_seconds=counts["notebooks"] * costs["notebook_seconds"]
                   + counts.get("frames drawn", 0) * costs["drawn_frame_seconds"])


def plan_table(stages: list[StageWork], cores: tuple[int, ...],
               effective: dict[str, float] | None = None) -> pd.DataFrame:
    """One row a stage: its work in words, its CPU time on one core and its wall time on each
    of ``cores`` (minutes; ``effective``: :meth:`StageWork.wall_seconds`), and a total row."""
    rows = []
    for stage in stages:
        row = {"stage": stage.stage, "work": ", ".join(f"{round(v):,} {k}" for k, v in stage.counts.items()),
               "CPU min (one core)": None if stage.cpu_seconds is None else stage.cpu_seconds / 60}
        for n in cores:
            wall = stage.wall_seconds(n, effective)
            row[f"wall min, {n} cores"] = None if wall is None else wall / 60
        rows.append(row)
    table = pd.DataFrame(rows)
    if all(stage.cpu_seconds is not None for stage in stages):
        total = {"stage": "all", "work": ""} | table.drop(columns=["stage", "work"]).sum().to_dict()
        table = pd.concat([table, pd.DataFrame([total])], ignore_index=True)
    return table


def plan_lines(profile_name: str, cores: tuple[int, ...] | None = None) -> list[str]:
    """What ``timid reproduce --plan`` prints: the table of :func:`plan_table` for this
    machine's cores (and 16 and 64), or the work alone when no unit costs were measured."""
    costs = load_unit_costs()
    cores = cores or tuple(sorted({os.cpu_count() or 1, 16, 64}))
    table = plan_table(stage_work(profile_name, costs), cores, (costs or {}).get("effective_cores"))
    lines = [f"timid reproduce --profile {profile_name}: the work of each stage"]
    if costs is None:
        lines.append("(no unit costs: make benchmark measures them; times not estimated)")
        table = table[["stage", "work"]]
    else:
        worth = ", ".join(f"{n} worth {v:.2f}" for n, v in costs.get("effective_cores", {}).items())
        lines.append(f"(unit costs measured {costs.get('measured_at', '?')} on "
                     f"{costs.get('cores', '?')} cores{f' ({worth})' if worth else ''}; wall times "
                     "assume the stage's jobs spread evenly over the cores, then add its notebooks' "
                     "starts and chapter 07's drawing; the site not counted)")
    lines.append(table.to_string(index=False, float_format=lambda v: f"{v:,.1f}", na_rep=""))
    return lines


# -- against measured runs ------------------------------------------------------------------------
MEASURED = paths.REPO_ROOT / "book" / "tables" / "measured_stages.csv"
PAGE = paths.REPO_ROOT / "book" / "cost_model.md"
PROJECTED_CORES = (2, 16, 64)


def measured_stages(out: str | os.PathLike) -> dict[str, float]:
    """Wall seconds of each stage in the run of ``timid reproduce --out out``: the times its
    executed notebooks record (:func:`timid.book.executed_stamps`)."""
    from timid.book import executed_stamps

    seconds = dict.fromkeys(STAGES, 0.0)
    for run, stamp in executed_stamps(Path(out)):
        stage = next((s for s, stems in STAGE_NOTEBOOKS.items() if run.stem in stems), None)
        if stage is not None:
            seconds[stage] += float(stamp.get("seconds", 0.0))
    return seconds


def record_measured(profile: str, out: str | os.PathLike, note: str = "",
                    table: Path = MEASURED) -> pd.DataFrame:
    """Put the stage times of the run in ``out`` into the committed table of measured runs,
    replacing that profile's rows."""
    import time

    from timid.io import atomic_write_text

    rows = [{"profile": profile, "stage": stage, "seconds": round(seconds, 1),
             "cores": os.cpu_count(), "measured_at": time.strftime("%Y-%m-%d"), "note": note}
            for stage, seconds in measured_stages(out).items()]
    old = pd.read_csv(table) if table.is_file() else pd.DataFrame(columns=list(rows[0]))
    merged = pd.concat([old[old["profile"] != profile], pd.DataFrame(rows)], ignore_index=True)
    atomic_write_text(table, merged.to_csv(index=False))
    return merged


def comparison_table(measured: pd.DataFrame, costs: dict[str, Any]) -> pd.DataFrame:
    """Per measured profile and stage: the predicted wall minutes on the measured machine's
    cores, the measured ones and their ratio."""
    rows = []
    for profile, runs in measured.groupby("profile", sort=False):
        stages = {s.stage: s for s in stage_work(profile, costs)}
        for run in runs.itertuples():
            predicted = stages[run.stage].wall_seconds(int(run.cores), costs.get("effective_cores"))
            rows.append({"profile": profile, "stage": run.stage,
                         "predicted min": predicted / 60, "measured min": run.seconds / 60,
                         "measured / predicted": run.seconds / predicted if predicted else None,
                         "note": run.note if isinstance(run.note, str) else ""})
    return pd.DataFrame(rows)


def _markdown(table: pd.DataFrame) -> list[str]:
    def cell(value) -> str:
        if not isinstance(value, float):
            return str(value)
        return f"{value:.3g}" if abs(value) < 1 else f"{value:,.2f}"

    return ["| " + " | ".join(table.columns) + " |", "| " + " | ".join("---" for _ in table.columns) + " |",
            *("| " + " | ".join(cell(v) for v in row) + " |" for row in table.itertuples(index=False))]


def _paper_slice_lines(costs: dict[str, Any]) -> list[str]:
    """The paper profile's slice against the line in the pixels that prices every other size."""
    from timid.profiles import get_profile

    paper = get_profile("paper")
    frames, size = costs.get("paper_slice_frames"), paper.dataset.image_size
    measured = costs["render"].get(str(size))
    if not frames or measured is None:
        return []
    line = by_pixels(costs["render"], size)
    return ["## The paper's slice", "",
            f"The benchmark generates the first executions the `paper` profile plans in full "
            f"({frames:,} frames of a view at {size} px) and reads them with its "
            f"{paper.features.frames_per_segment} frames a segment: that is where the {size}-px "
            "unit costs come from. Generation took "
            f"{measured * frames / 60:.1f} CPU min there ({measured:.4f} s a frame-view); the "
            f"line in the pixels through every measured size, which prices the sizes in between "
            f"and beyond, gives {line * frames / 60:.1f} min ({line / measured:.2f} of it). Each "
            "backbone is measured at one or two sizes, so its line passes through them.", ""]


def render_page(costs: dict[str, Any], measured: pd.DataFrame) -> str:
    """The site's cost-model page: the unit costs, the model against measured runs, and every
    profile's projected wall time."""
    units = pd.DataFrame(
        [{"unit": f"generation, a frame of a view at {size} px", "seconds": float(c)}
         for size, c in sorted(costs["render"].items(), key=lambda kv: int(kv[0]))]
        + [{"unit": f"backbone {name}, a frame at {size} px", "seconds": float(c)}
           for name, measured in sorted(costs["backbone"].items())
           for size, c in sorted(measured.items(), key=lambda kv: int(kv[0]))]
        + [{"unit": f"training {model}, a training / a video-epoch / a segment-epoch",
            "seconds": f"{u['cell_seconds']:.2f} / {u['video_epoch_seconds'] * 1e3:.2f} ms / "
                     f"{u['segment_epoch_seconds'] * 1e3:.3f} ms"}
           for model, u in costs["training"].items()]
        + [{"unit": "a notebook's start: kernel, papermill, the chapters' imports (wall s)",
            "seconds": float(costs["notebook_seconds"])},
           {"unit": "a frame of chapter 07's score-cursor players, drawn and encoded (wall s)",
            "seconds": float(costs["drawn_frame_seconds"])}])
    lines = ["# Cost model", "",
             "`timid reproduce --profile P --plan` counts the work of each stage and prices it with "
             "the unit costs below, CPU-seconds of one core measured by `make benchmark` "
             f"(`tests/benchmarks/test_unit_costs.py`, {costs.get('measured_at', '?')}). A stage's "
             "wall time is its CPU time over the cores it can use (its jobs: episodes, videos, "
             "training cells), plus what no core count shortens: the start of each of its "
             "notebooks and chapter 07's score-cursor players, drawn frame by frame (wall "
             "seconds). The spread over the cores is an ideal: a stage's longest job and the "
             "notebooks' other work (figures, tests of every cell) keep a real run above it.", "",
             "## Unit costs", "", *_markdown(units), ""]
    if len(measured):
        lines += ["## Predicted against measured", "",
                  "Measured: the wall time of the notebooks that hold each stage in a run of "
                  "`timid reproduce` (generation: 01, extraction: 02, training: 03-09 and the "
                  "results page), from `book/tables/measured_stages.csv`.", "",
                  *_markdown(comparison_table(measured, costs)), ""]
    lines += _paper_slice_lines(costs)
    worth = costs.get("effective_cores", {})
    lines += ["## Projected wall time", "",
              "Hours, every stage's jobs spread evenly over the cores (a cluster of that many "
              "worker cores, each as fast as one here, `--executor dask`)"
              + "".join(f"; {n} cores here do the work of {v:.2f} at once" for n, v in worth.items())
              + ".", ""]
    rows = []
    for profile in ("tiny", "default", "paper"):
        for stage in stage_work(profile, costs):
            rows.append({"profile": profile, "stage": stage.stage,
                         **{f"{n} cores": stage.wall_seconds(n, costs.get("effective_cores")) / 3600
                            for n in PROJECTED_CORES}})
    lines += [*_markdown(pd.DataFrame(rows)), ""]
    return "\n".join(lines)


def write_page(page: Path = PAGE) -> Path:
    """:func:`render_page` from the unit costs and the table of measured runs."""
    from timid.io import atomic_write_json, atomic_write_text

    costs = load_unit_costs()
    if costs is None:
        raise TimidError("no unit costs measured yet: run make benchmark first")
    if costs != (read_json(UNIT_COSTS) if UNIT_COSTS.is_file() else None):
        atomic_write_json(UNIT_COSTS, costs)  # the committed copy --plan falls back on
    measured = pd.read_csv(MEASURED) if MEASURED.is_file() else pd.DataFrame()
    atomic_write_text(page, render_page(costs, measured))
    return page


def main(argv=None) -> None:
    import argparse

    parser = argparse.ArgumentParser(description="the cost model's page, and measured runs for it")
    parser.add_argument("--record", metavar="OUT", help="record the stage times of the run in OUT first")
    parser.add_argument("--profile", default="default", help="the profile of --record's run")
    parser.add_argument("--note", default="", help="what --record's table row says of the run")
    args = parser.parse_args(argv)
    if args.record:
        record_measured(args.profile, args.record, args.note)
    print(f"wrote {write_page()}")


if __name__ == "__main__":
    main()
