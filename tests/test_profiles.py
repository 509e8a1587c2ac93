"""Profiles: one definition per scale, readable by name, unknown names refused."""

import pytest

from timid.profiles import PROFILES, UnknownProfileError, get_profile


def test_the_three_profiles_exist_and_grow_in_size():
    tiny, default, paper = (get_profile(n) for n in ("tiny", "default", "paper"))
    size = lambda p: p.dataset.plans_per_layout_task * p.dataset.layouts * p.dataset.episode_seconds * p.dataset.fps
    assert size(tiny) < size(default) < size(paper)
    assert all(p.name == name for name, p in PROFILES.items())


def test_paper_profile_follows_the_paper():
    paper = get_profile("paper")
    assert 25 <= paper.dataset.plans_per_layout_task <= 30
    assert paper.dataset.layouts == 3 and len(paper.dataset.views) == 3
    assert paper.features.crops == 10 and paper.features.segment_length == 16


def test_unknown_profile_names_the_choices():
    with pytest.raises(UnknownProfileError, match="unknown profile 'big'.*tiny, default, paper"):
        get_profile("big")
