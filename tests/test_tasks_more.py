"""The tasks beyond the paper: the bounded operator, per-robot propositions, hand-computed labels,
the generic generator on them, `all` as the dataset's tasks, and profiles named by their tasks."""

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from test_data import BACKBONE, ENCODER, make_feature_tree
from test_specs import FORMULAS, TRACES, holds

from timid import tasksets
from timid.data import dataset_tasks, load_training_data
from timid.errors import TimidError
from timid.ltl import Bound, Bounded, FormulaSyntaxError, Unary, evaluate, parse, satisfaction
from timid.profiles import get_profile, with_tasks
from timid.sim import propositions as vocabulary
from timid.sim.layouts import LAYOUTS, PROXIMITY_RADIUS
from timid.sim.motion import propositions
from timid.sim.plans import (
    MAX_OVERSTAY,
    Content,
    Plan,
    Visit,
    can_show,
    goto,
    hold,
    keeps_its_stays,
    shows_every_visit,
    watched_per_robot,
)
from timid.sim.probe import order_free_statistics, probe_auc, simulated_table
from timid.specs import DEADLINE, TASKS, get_task

NEW = ("response", "deadline", "absence", "exclusive")


def frames(n: int, **at) -> list[set[str]]:
    """A trace of ``n`` frames holding each proposition in its [start, end) stretches."""
    trace = [set() for _ in range(n)]
    for name, stretches in at.items():
        for start, end in stretches if isinstance(stretches[0], tuple) else [stretches]:
            for i in range(start, end):
                trace[i].add(name)
    return trace


def ones(labels) -> list[int]:
    return np.flatnonzero(labels).tolist()


# -- the bounded operator ----------------------------------------------------------------------
@pytest.mark.parametrize("text,trace,fps,want", [
    # hand-evaluated on a, -, -, a, - (frames)
    ("F[1,2] a", ["a", "", "", "a", ""], None, [0, 1, 1, 0, 0]),
    ("F[0,0] a", ["a", "", "", "a", ""], None, [1, 0, 0, 1, 0]),
    ("G[1,2] a", ["a", "", "", "a", ""], None, [0, 0, 0, 0, 1]),  # the last: an empty window holds
    ("G[0,1] !a", ["a", "", "", "a", ""], None, [0, 1, 0, 0, 1]),
    # seconds at 2 fps: [0,1s] is frames [0,2]; [0.3s,1s] is [1,2] (the lower bound rounds up)
    ("F[0,1s] a", ["", "", "", "a", ""], 2, [0, 1, 1, 1, 0]),
    ("F[0.3s,1s] a", ["", "", "", "a", ""], 2, [0, 1, 1, 0, 0]),
    ("F[0,1.4s] a", ["", "", "", "a", ""], 2, [0, 1, 1, 1, 0]),  # 2.8 frames: 2
    ("F[1,1s] a", ["", "", "", "a", ""], 2, [0, 1, 1, 0, 0]),  # units may mix
    # windows in seconds inside other operators, at 2 fps: G[0,0.5s] a is 0, 0, 1, 0, 0 here
    ("F[0,1s] G[0,0.5s] a", ["", "", "a", "a", ""], 2, [1, 1, 1, 0, 0]),
    ("F[0,0.5s] a & b", ["", "", "b", "ab", ""], 2, [0, 0, 1, 1, 0]),  # (F[0,1] a) & b
    ("b & F[0,0.5s] a", ["", "", "b", "ab", ""], 2, [0, 0, 1, 1, 0]),
])
def test_bounded_operators_on_hand_evaluated_traces(text, trace, fps, want):
    got = satisfaction(text, [set(frame) for frame in trace], fps)
    assert got.astype(int).tolist() == want


def test_a_long_trace_resolves_seconds_with_its_fps():
    trace = frames(100, a=(70, 72))
    at10 = satisfaction("F[0,5s] a", trace, fps=10)  # 50 frames
    assert ones(at10) == list(range(20, 72))
    at4 = satisfaction("F[2s,5s] a", trace, fps=4)  # frames 8 to 20 ahead
    assert ones(at4) == list(range(50, 64))
    assert evaluate("G(a -> F[0,1] a)", trace) and not evaluate("F[0,69] a", trace)


BOUNDS = st.one_of(st.integers(0, 4).map(Bound),
                   st.sampled_from([0.0, 0.5, 1.0, 1.25, 2.0]).map(lambda v: Bound(v, seconds=True)))
WINDOWS = st.tuples(BOUNDS, BOUNDS).filter(lambda w: w[0].seconds != w[1].seconds or w[0].value <= w[1].value)


def _bounded(f):
    """A bounded F or G (in frames, seconds or both) around ``f``."""
    return st.builds(lambda op, window: Bounded(op, *window, f), st.sampled_from(("F", "G")), WINDOWS)


def holds_bounded(f, trace, i, fps):
    """Textbook semantics of the bounded operators over the oracle of test_specs."""
    if isinstance(f, Bounded):
        low, high = f.low.frames(fps, upper=False), f.high.frames(fps, upper=True)
        window = [j for j in range(i + low, i + high + 1) if j < len(trace)]
        test = [holds_bounded(f.arg, trace, j, fps) for j in window]
        return any(test) if f.op == "F" else all(test)
    if isinstance(f, Unary) and f.op == "!":
        return not holds_bounded(f.arg, trace, i, fps)
    return holds(f, trace, i)


@given(FORMULAS.flatmap(_bounded).flatmap(lambda f: st.one_of(st.just(f), st.just(Unary("!", f)))),
       TRACES, st.sampled_from([1, 2, 4]))
def test_bounded_operators_match_brute_force_semantics(formula, trace, fps):
    got = satisfaction(formula, trace, fps).tolist()
    assert got == [holds_bounded(formula, trace, i, fps) for i in range(len(trace))], str(formula)


@given(FORMULAS.flatmap(_bounded))
def test_bounded_formulas_print_and_parse_back(formula):
    assert parse(str(formula)) == formula, str(formula)


def test_bounded_formulas_parse_and_print():
    assert parse("G(lion -> F[0,8s] ball)") == Unary("G", parse("lion -> F[0,8s] ball"))
    assert parse("F [ 0 , 2.5s ] a") == Bounded("F", Bound(0), Bound(2.5, True), parse("a"))
    assert str(parse("F[0,2.50s] !(a & b)")) == "F[0,2.5s] !(a & b)"
    assert str(parse("G[3,10] a U b")) == "G[3,10] a U b"  # unary binds tighter than U


@pytest.mark.parametrize("text,message", [
    ("F[0,2.5] a", "whole number of frames .* at position 1"),
    ("F[5,2] a", r"empty window \[5,2\]: the lower bound is above the upper one"),
    ("F[0;2] a", r"expected a window such as \[0,8\] .* at position 1"),
    ("F[0,2 a", "unexpected character '\\[' at position 1"),
    ("X[0,1] a", "expected a proposition, '\\(' or a unary operator at position 1, found '\\[0,1\\]'"),
    ("a [0,1]", "expected an operator or end of text at position 2"),
])
def test_bad_windows_are_syntax_errors(text, message):
    with pytest.raises(FormulaSyntaxError, match=message):
        parse(text)


def test_a_window_in_seconds_needs_the_fps():
    with pytest.raises(TimidError, match=r"a bound in seconds \(8s\) needs the trace's fps"):
        get_task("deadline").frame_labels([{"lion"}])


def test_a_bounded_operator_other_than_f_or_g_is_named():
    with pytest.raises(ValueError, match="unknown bounded operator 'X'"):
        satisfaction(Bounded("X", Bound(0), Bound(1), parse("a")), [{"a"}])


# -- hand-computed labels of the new tasks -----------------------------------------------------
def test_response_labels_the_lion_visits_no_ball_follows():
    task = get_task("response")
    assert ones(task.frame_labels(frames(6, lion=(1, 3), ball=(4, 5)))) == []
    assert ones(task.frame_labels(frames(6, ball=(0, 2), lion=(3, 5)))) == [3, 4]
    assert ones(task.frame_labels(frames(4, lion=(1, 3), ball=(2, 3)))) == []  # answered in the same frame
    assert ones(task.frame_labels(frames(5, lion=(1, 3), ball=(1, 2)))) == [2]  # the ball left first
    long = frames(80, lion=((5, 20), (50, 60)), ball=(30, 40))
    assert ones(task.frame_labels(long)) == list(range(50, 60))  # the second visit is unanswered
    assert not task.satisfied(long) and task.satisfied(long[:45]) and task.satisfied(frames(70))


def test_deadline_labels_the_lion_frames_the_ball_does_not_follow_in_time():
    task = get_task("deadline")
    assert DEADLINE == 8.0
    # 2 fps: 8 s is 16 frames. Lion 10-15, ball from 30: frame i needs a ball frame in [i, i + 16]
    trace = frames(80, lion=(10, 16), ball=(30, 34))
    assert ones(task.frame_labels(trace, fps=2)) == [10, 11, 12, 13]  # 14 + 16 reaches 30: in time
    assert not task.satisfied(trace, fps=2)
    assert ones(task.frame_labels(trace, fps=1)) == list(range(10, 16))  # 8 frames: none in time
    assert task.satisfied(trace, fps=4) and not task.frame_labels(trace, fps=4).any()  # 32 frames
    assert ones(task.frame_labels(frames(80, lion=(70, 80)), fps=2)) == list(range(70, 80))  # the end
    answered = frames(80, lion=((5, 9), (40, 44)), ball=((20, 22), (44, 46)))
    assert ones(task.frame_labels(answered, fps=2)) == []  # 5 + 16 >= 20, and one in the next frame


def test_absence_labels_the_lion_once_the_ball_was_visited():
    task = get_task("absence")
    assert ones(task.frame_labels(frames(6, lion=(0, 2), ball=(3, 5)))) == []
    assert ones(task.frame_labels(frames(6, ball=(0, 1), lion=(2, 4)))) == [2, 3]
    assert ones(task.frame_labels(frames(4, lion=(1, 3), ball=(2, 3)))) == [2]  # the same frame counts
    long = frames(90, lion=((0, 10), (60, 70)), ball=(30, 40))
    assert ones(task.frame_labels(long)) == list(range(60, 70))
    assert not task.satisfied(long) and task.satisfied(long[:60])


def test_exclusive_labels_the_frames_with_two_robots_at_the_lion():
    task = get_task("exclusive")
    near = [[], [("lion", 0)], [("lion", 0), ("lion", 2)], [("lion", 2), ("ball", 0)], [("ball", 0), ("ball", 1)]]
    trace = [vocabulary.frame(pairs) for pairs in near]
    assert trace[2] == {"lion", "lion_r0", "lion_r2", "lion2"} and trace[4] == {"ball", "ball_r0", "ball_r1", "ball2"}
    assert ones(task.frame_labels(trace)) == [2]
    assert not task.satisfied(trace) and task.satisfied(trace[3:])
    long = [vocabulary.frame([("lion", 1)] + ([("lion", 0)] if 40 <= i < 52 else [])) for i in range(70)]
    assert ones(task.frame_labels(long)) == list(range(40, 52))
    assert get_task("mutex").frame_labels(long).sum() == 0  # lion and ball keep their meaning


def test_mistake_frames_exist_exactly_when_a_new_task_is_violated():
    """Over every trace of length <= 5 of four frame kinds (and seconds at 1 fps)."""
    import itertools

    kinds = [frozenset(s) for s in (set(), {"lion"}, {"ball"}, {"lion", "ball"}, {"lion", "lion2"})]
    for n in range(1, 6):
        for trace in itertools.product(kinds, repeat=n):
            for name in NEW:
                task = get_task(name)
                assert task.satisfied(trace, 1) == (not task.frame_labels(trace, 1).any()), (name, trace)


@given(st.lists(st.frozensets(st.sampled_from(("lion", "ball"))), min_size=64, max_size=120),
       st.sampled_from([2, 5, 10]))
def test_on_long_traces_video_and_frame_labels_agree(trace, fps):
    for name in ("mutex", *NEW):
        task = get_task(name)
        assert task.satisfied(trace, fps) == (not task.frame_labels(trace, fps).any()), name


# -- per-robot propositions ----------------------------------------------------------------------
def test_the_forms_of_a_proposition_name():
    assert vocabulary.form("lion") == ("lion", None, False)
    assert vocabulary.form("ball_r12") == ("ball", 12, False)
    assert vocabulary.form("lion2") == ("lion", None, True)
    assert vocabulary.form("lion_x") is None
    assert watched_per_robot(get_task("exclusive")) == {"lion"}
    assert watched_per_robot(get_task("mutex")) == frozenset()


def test_the_trace_says_which_robot_is_at_which_object():
    layout = LAYOUTS[0]
    (lion, lx, ly), (ball, bx, by) = layout.objects
    assert (lion, ball) == ("lion", "ball")
    far = (0.0, -1.6)
    poses = np.zeros((3, 3, 3))
    poses[:, :, :2] = far
    poses[1, 0, :2] = (lx + PROXIMITY_RADIUS - 0.05, ly)
    poses[2, :2, :2] = [(lx + PROXIMITY_RADIUS - 0.05, ly), (lx - PROXIMITY_RADIUS + 0.05, ly)]
    poses[2, 2, :2] = (bx, by + PROXIMITY_RADIUS - 0.05)
    trace = propositions(layout, poses)
    assert trace == [set(), {"lion", "lion_r0"}, {"lion", "lion_r0", "lion_r1", "lion2", "ball", "ball_r2"}]


def _content(*robots):
    return Content(seconds=20.0, visits=tuple(tuple(Visit(place, 3.0) for place in robot) for robot in robots))


def test_overlapping_visits_count_per_robot_only_where_the_task_watches_robots():
    content = _content(["lion", "decoy0"], ["lion", "ball"])
    overlap = [vocabulary.frame(p) for p in ([], [("lion", 0)], [("lion", 0), ("lion", 1)], [("lion", 1)],
                                             [("ball", 1)], [])]
    apart = [vocabulary.frame(p) for p in ([("lion", 0)], [], [("lion", 1)], [], [("ball", 1)])]
    assert not shows_every_visit(content, overlap)  # the union shows one lion visit of two
    assert shows_every_visit(content, overlap, frozenset({"lion"}))
    assert shows_every_visit(content, apart) and shows_every_visit(content, apart, frozenset({"lion"}))
    split = apart[:1] + [set()] + apart  # robot 0 at the lion twice
    assert not shows_every_visit(content, split, frozenset({"lion"}))
    assert can_show(content, frozenset({"lion2", "ball_r1"}))
    assert not can_show(_content(["lion", "lion", "ball"], ["decoy0"]), frozenset({"lion2"}))
    assert not can_show(content, frozenset({"ball_r0"}))


def test_a_visit_held_up_at_a_shared_object_makes_the_execution_unusable():
    """Robot 0 plans 3 s and then 2 s at the lion: each stretch there may last MAX_OVERSTAY more, no longer."""
    content = _content(["lion", "lion"], ["ball"])
    actions = ((hold(0.5), goto("lion"), hold(3.0), goto("decoy0"), hold(1.0), goto("lion"), hold(2.0), goto("home")),
               (hold(0.5), goto("ball"), hold(3.0), goto("home")))
    plan = Plan(content=content, actions=actions)
    fps = 10

    def trace(first: float, second: float) -> list[set[str]]:
        at = vocabulary.frame([("lion", 0)])
        return [set()] + [at] * round(first * fps) + [set()] * 5 + [at] * round(second * fps) + [set()]

    watched = frozenset({"lion"})
    assert keeps_its_stays(plan, trace(3.0 + MAX_OVERSTAY, 2.0 + MAX_OVERSTAY), fps, watched)
    assert not keeps_its_stays(plan, trace(3.0 + MAX_OVERSTAY + 0.2, 2.0), fps, watched)
    assert not keeps_its_stays(plan, trace(3.0, 2.0 + MAX_OVERSTAY + 0.2), fps, watched)
    assert keeps_its_stays(plan, trace(3.0 + MAX_OVERSTAY + 0.2, 2.0), fps, frozenset())  # lion not watched per robot
    assert not keeps_its_stays(plan, trace(3.0, 0.0), fps, watched)  # one stretch for two planned visits


def test_order_free_statistics_count_robot_visits():
    """Two robots overlapping at the lion: two visits, robot-frames summed, the longest stay one robot's."""
    near = [[], [("lion", 0)], [("lion", 0), ("lion", 1)], [("lion", 0), ("lion", 1)], [("lion", 1)], [("ball", 0)]]
    trace = [vocabulary.frame(p) for p in near]
    stats = order_free_statistics(trace, np.zeros((6, 2, 3)), fps=1)
    assert stats["visits_lion"] == 2 and stats["share_lion"] == 6 / 6 and stats["longest_lion"] == 3.0
    assert stats["visits_ball"] == 1 and stats["share_ball"] == 1 / 6


# -- the generic generator on the new tasks ------------------------------------------------------
TINY = get_profile("tiny").dataset


@pytest.mark.parametrize("name", NEW)
def test_the_generic_sampler_gives_both_classes_with_labels_from_the_trace(name):
    """The first pair of each new task at tiny scale, simulated (not rendered)."""
    from timid.sim.episodes import plan_jobs
    from timid.sim.generate import simulate
    from timid.sim.plans import MIN_MISTAKE_SECONDS

    config = replace(TINY, tasks=(name,), shifted_per_task=0)
    task = get_task(name)
    jobs = [job for job in plan_jobs(config, 0) if job.plan in (0, 1)]
    for job in jobs:
        plan, poses, trace, tried = simulate(job, config)
        labels = task.frame_labels(trace, config.fps)
        assert task.satisfied(trace, config.fps) == (job.label == 0) == (not labels.any())
        assert job.label == 0 or labels.sum() >= MIN_MISTAKE_SECONDS * config.fps
        assert {"lion", "ball"} <= set().union(*trace)
    assert {job.label for job in jobs} == {0, 1}


@pytest.mark.slow
def test_generated_datasets_of_the_new_tasks_have_both_classes(tmp_path):
    """`timid generate --tasks ...` at tiny scale (smaller pictures, one view): files, classes, labels."""
    from timid import paths
    from timid.io import read_json
    from timid.sim.generate import generate_dataset

    tiny = get_profile("tiny")
    profile = with_tasks(replace(tiny, dataset=replace(tiny.dataset, image_size=48, views=("top",),
                                                       shifted_per_task=0)), NEW)
    manifest = generate_dataset(profile, root=tmp_path, seed=0, workers=1, progress=False)
    assert manifest.name == "tiny-response+deadline+absence+exclusive" == profile.name
    assert dataset_tasks(manifest.name, tmp_path) == NEW
    for name in NEW:
        episodes = manifest.select(task=name)
        assert sorted(ep.label for ep in episodes) == [0, 0, 0, 1, 1, 1]
        for ep in episodes:
            labels = np.load(paths.labels_path(manifest.name, ep.id, tmp_path))
            trace = read_json(paths.trace_path(manifest.name, ep.id, tmp_path))["propositions"]
            assert np.array_equal(get_task(name).frame_labels(trace, ep.fps), labels)
            assert int(labels.any()) == ep.label == int(not get_task(name).satisfied(trace, ep.fps))


@pytest.mark.slow
def test_the_order_free_probe_of_the_new_tasks_is_computed_without_rendering():
    """The probe's ROC-AUC per new task at tiny scale (3 pairs each: no claim about chance here)."""
    table = simulated_table(replace(TINY, tasks=NEW), seed=0)
    assert table.groupby("task")["label"].mean().to_dict() == dict.fromkeys(NEW, 0.5)
    scores = probe_auc(table, folds=3)
    assert set(scores) == set(NEW) and all(0.0 <= v <= 1.0 for v in scores.values())


# -- `all` is the dataset's tasks ------------------------------------------------------------------
def test_all_stands_for_the_tasks_the_dataset_holds(tmp_path):
    make_feature_tree(tmp_path, dataset="more", tasks=("response", "absence", "exclusive"))
    held = dataset_tasks("more", tmp_path)
    assert held == ("response", "absence", "exclusive")
    together = tasksets.select("all", available=held)
    assert together.train == ("response", "absence", "exclusive") and together.key == "all"
    assert tasksets.select("absence+response+exclusive", available=held).key == "all"
    assert tasksets.select("absence+response", available=held).key == "response+absence"
    loo = tasksets.select("all", "absence", held)
    assert (loo.train, loo.test, loo.key) == (("response", "exclusive"), ("absence",), "all-but-absence")
    assert tasksets.parse("all-but-absence", held) == loo
    assert tasksets.single_task("absence") == "absence" and tasksets.single_task("all") is None
    assert tasksets.held_out_task("all-but-absence") == "absence" and tasksets.held_out_task("all") is None
    data = load_training_data("more", "all", BACKBONE, ENCODER, tmp_path)
    assert data.task == "all" and set(data.task_prompts) == set(held)
    assert {item.task for item in data.train} == set(held)


def test_the_paper_tasks_keep_their_keys_whatever_the_library_holds():
    paper = ("mutex", "ordering")
    assert len(TASKS) > 2
    assert tasksets.select("all", available=paper).key == "all"
    assert tasksets.select("mutex,ordering", "ordering", paper).key == "all-but-ordering"
    assert tasksets.select("mutex,ordering").key == "mutex+ordering"  # no dataset: named tasks only


@pytest.mark.parametrize("task,hold_out,message", [
    ("response", None, "the dataset holds no task 'response' \\(it holds: mutex, ordering\\)"),
    ("mutex+deadline", None, "holds no task 'deadline'"),
])
def test_a_task_the_dataset_does_not_hold_is_refused(task, hold_out, message):
    with pytest.raises(TimidError, match=message):
        tasksets.select(task, hold_out, ("mutex", "ordering"))


def test_all_without_a_dataset_is_refused():
    with pytest.raises(TimidError, match="--task all: which tasks it stands for depends on the dataset"):
        tasksets.parse("all")


# -- profiles and datasets named by their tasks ----------------------------------------------------
def test_a_profile_with_other_tasks_is_named_by_them():
    profile = get_profile("tiny-response+exclusive")
    assert profile == with_tasks(get_profile("tiny"), ["exclusive", "response"])
    assert profile.dataset.tasks == ("response", "exclusive")
    assert profile.dataset == replace(get_profile("tiny").dataset, tasks=("response", "exclusive"))
    assert profile.experiments.ablation_tasks is None  # tiny's ablation task, ordering, is not there
    assert with_tasks(get_profile("tiny"), ["ordering", "mutex"]) is get_profile("tiny")
    paper = get_profile("paper-ordering+deadline").dataset
    assert paper.plans_per_layout_task == (49, 56)  # ordering keeps its count, deadline the largest
    for profile in ("tiny", "default", "paper"):
        assert get_profile(profile).dataset.tasks == ("mutex", "ordering")


@pytest.mark.parametrize("name,message", [
    ("tiny-exclusive+response", "call it 'tiny-response\\+exclusive'"),
    ("tiny-mutex+ordering", "call it 'tiny'"),
    ("tiny-juggling", "unknown task 'juggling'"),
])
def test_badly_named_task_profiles_are_one_line_errors(name, message):
    with pytest.raises(TimidError, match=message):
        get_profile(name)


def test_cli_generate_takes_tasks_only_for_the_multi_robot_dataset(tmp_path, capsys):
    from timid.cli import main

    assert main(["generate", "--profile", "tiny", "--tasks", "response", "--domain", "arm",
                 "--data-root", str(tmp_path)]) == 2
    assert "--tasks: the tasks of a multi-robot dataset" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["generate", "--tasks", "juggling"])
    assert "invalid choice: 'juggling'" in capsys.readouterr().err


def test_resolve_names_a_bad_key_before_reading_the_dataset():
    def unread():
        raise AssertionError("the dataset was read")

    assert tasksets.resolve("response", None, unread).single == "response"  # one task: nothing to resolve
    with pytest.raises(TimidError, match="unknown task 'juggling'"):
        tasksets.resolve("mutex+juggling", None, unread)
    with pytest.raises(TimidError, match="not among the tasks"):
        tasksets.resolve("mutex+ordering", "absence", unread)
    assert tasksets.resolve("all", "absence", lambda: ("absence", "exclusive")).key == "all-but-absence"
