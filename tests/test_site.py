"""End to end: `timid reproduce --profile tiny` builds a site that a browser renders."""

import json
import os
import shutil
import subprocess

import pytest

pytestmark = pytest.mark.slow


def test_site_has_index_and_the_executed_walkthrough(tiny_site):
    html = tiny_site / "_build" / "html"
    assert 'url=book/intro.html' in (html / "index.html").read_text()
    assert "TIMID, reproduced" in (html / "book" / "intro.html").read_text()
    walkthrough = (html / "book" / "notebooks" / "00_walkthrough.html").read_text()
    assert "profile &#39;tiny&#39;" in walkthrough or "profile 'tiny'" in walkthrough
    assert "G !(lion &amp; ball)" in walkthrough or "G !(lion & ball)" in walkthrough
    executed = json.loads((tiny_site / "book" / "notebooks" / "00_walkthrough.ipynb").read_text())
    assert executed["metadata"]["timid"]["parameters"]["profile"] == "tiny"
    assert all(c.get("execution_count") for c in executed["cells"] if c["cell_type"] == "code")


def chromium_binary():
    for name in ("chromium", "chromium-browser", "google-chrome"):
        if path := shutil.which(name):
            return path
    if os.environ.get("CI") == "true":
        pytest.fail("Chromium is required under CI=true (.ci/run installs the Debian package 'chromium')")
    pytest.skip("Chromium not found: install it with `apt-get install -y chromium` to run this test")


# --virtual-time-budget lets the page follow index.html's redirect and finish its scripts.
CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync",
                  "--disable-dev-shm-usage", "--virtual-time-budget=5000"]


def test_index_renders_title_and_table_of_contents_in_headless_chromium(tiny_site, tmp_path):
    browser = chromium_binary()
    index = (tiny_site / "_build" / "html" / "index.html").as_uri()
    common = [browser, *CHROMIUM_FLAGS, f"--user-data-dir={tmp_path / 'profile'}", "--window-size=1280,900"]
    shot = tmp_path / "index.png"
    subprocess.run([*common, f"--screenshot={shot}", index], check=True, capture_output=True, timeout=120)
    assert shot.stat().st_size > 10_000
    dom = subprocess.run([*common, "--dump-dom", index], check=True, capture_output=True,
                         text=True, timeout=120).stdout
    assert "<title>" in dom and "TIMID, reproduced" in dom
    for caption in ("Getting started", "Pipeline", "Experiments"):
        assert caption in dom, f"table of contents lacks the part {caption!r}"
    for page in ("00_walkthrough.html", "01_dataset.html", "02_features.html", "03_train_mutex.html"):
        assert page in dom, f"table of contents lacks a link to {page}"
