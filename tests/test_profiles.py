"""Profiles: one definition per scale, readable by name, unknown names refused."""

import pytest

from timid.profiles import PROFILES, UnknownProfileError, get_profile
from timid.sim.episodes import plan_counts, plan_jobs


def test_the_three_profiles_exist_and_grow_in_size():
    tiny, default, paper = (get_profile(n) for n in ("tiny", "default", "paper"))

    def size(p):
        return sum(plan_counts(p.dataset)) * p.dataset.layouts * p.dataset.episode_seconds * p.dataset.fps

    assert size(tiny) < size(default) < size(paper)
    assert all(p.name == name for name, p in PROFILES.items())


def test_paper_profile_follows_the_authors_release():
    paper = get_profile("paper").dataset
    # the release: about 507 mutex and 438 ordering simulated videos, 2000-2800 frames at 30 fps
    videos = dict(zip(paper.tasks, (n * paper.layouts * len(paper.views) for n in plan_counts(paper))))
    assert abs(videos["mutex"] - 507) <= 6 and abs(videos["ordering"] - 438) <= 6
    shortest = paper.fps * paper.episode_seconds * (1 - paper.length_jitter)
    longest = paper.fps * paper.episode_seconds * (1 + paper.length_jitter)
    assert paper.fps == 30 and 2000 <= shortest and longest <= 2800
    assert paper.layouts == 3 and len(paper.views) == 3
    paper = get_profile("paper")
    assert paper.features.crops == 10 and paper.features.segment_length == 16


def test_arm_sections_grow_to_the_papers_bridge_scale():
    tiny, default, paper = (get_profile(n).arm for n in ("tiny", "default", "paper"))
    assert tiny.episodes < default.episodes < paper.episodes == 1000  # BridgeData V2's first 1000
    assert paper.test_fraction == 0.2


def test_default_profile_holds_24_test_executions_per_task():
    jobs = plan_jobs(get_profile("default").dataset, 0)
    for task in ("mutex", "ordering"):
        assert sum(j.task == task and j.domain == "sim" and j.split == "test" for j in jobs) >= 24


def test_unknown_profile_names_the_choices():
    with pytest.raises(UnknownProfileError, match="unknown profile 'big'.*tiny, default, paper"):
        get_profile("big")
