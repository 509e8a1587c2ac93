"""End to end: `timid reproduce --profile tiny` builds a site that a browser renders.

The browser test opens every page of the built site in headless Chromium and
checks what a reader would see: no failed request (every figure, embedded video,
script and style loads), every video plays and has controls, no request leaving the
machine (MathJax is served with the site), every formula typeset, no code block
wider than the page, no table wider than the text column, no machine path, and at a
phone's width no page wider than the screen (wide tables scroll inside their box);
the chapters are numbered and "next" runs in their order. A screenshot of each page
(and its phone view under ``phone/``) is kept under ``test-artefacts/site/`` (or
``$TIMID_ARTEFACTS/site/``).
"""

import json
import os
import re
import shutil
from pathlib import Path

import pytest
import yaml
from browser import Chromium

pytestmark = pytest.mark.slow

REPO_ROOT = Path(__file__).resolve().parents[1]


def test_site_has_index_and_the_executed_walkthrough(tiny_site):
    html = tiny_site / "_build" / "html"
    root = yaml.safe_load((REPO_ROOT / "_toc.yml").read_text())["root"]
    assert f"url={root}.html" in (html / "index.html").read_text()
    assert "TIMID, reproduced" in (html / f"{root}.html").read_text()
    walkthrough = (html / "book" / "notebooks" / "00_walkthrough.html").read_text()
    assert "profile &#39;tiny&#39;" in walkthrough or "profile 'tiny'" in walkthrough
    assert "G !(lion &amp; ball)" in walkthrough or "G !(lion & ball)" in walkthrough
    executed = json.loads((tiny_site / "book" / "notebooks" / "00_walkthrough.ipynb").read_text())
    assert executed["metadata"]["timid"]["parameters"]["profile"] == "tiny"
    assert all(c.get("execution_count") for c in executed["cells"] if c["cell_type"] == "code")


def test_pages_hide_their_parameter_cells_and_fold_their_code(tiny_site):
    executed = json.loads((tiny_site / "book" / "notebooks" / "00_walkthrough.ipynb").read_text())
    tags = [c["metadata"].get("tags", []) for c in executed["cells"]]
    defaults = [t for t in tags if "parameters" in t]
    injected = [t for t in tags if "injected-parameters" in t]
    assert len(defaults) == 1 and "remove-cell" in defaults[0]
    assert len(injected) == 1 and "remove-cell" in injected[0]
    page = (tiny_site / "_build" / "html" / "book" / "notebooks" / "00_walkthrough.html").read_text()
    assert '<span class="n">profile</span> <span class="o">=</span>' not in page
    assert "# Parameters" not in page and str(tiny_site) not in page  # no machine path
    assert "tag_hide-input" in page  # code folded behind a toggle, still there to read


def toc_pages(toc: dict) -> list[str]:
    """Every file the table of contents names, depth first."""
    found = [toc["root"]] if "root" in toc else []
    for part in toc.get("parts", []):
        found += toc_pages({"parts": [], "sections": part.get("chapters", [])})
    for entry in toc.get("sections", []):
        found += [entry["file"]] + toc_pages({"sections": entry.get("sections", [])})
    return found


def chromium_binary():
    for name in ("chromium", "chromium-browser", "google-chrome"):
        if path := shutil.which(name):
            return path
    if os.environ.get("CI") == "true":
        pytest.fail("Chromium is required under CI=true (.ci/run installs the Debian package 'chromium')")
    pytest.skip("Chromium not found: install it with `apt-get install -y chromium` to run this test")


PHONE = (390, 844)
NUMBERED = re.compile(r"(\d\d) ·")


def test_every_page_renders_in_headless_chromium_with_figures_videos_and_math(tiny_site, tmp_path):
    browser = chromium_binary()
    html = tiny_site / "_build" / "html"
    pages = toc_pages(yaml.safe_load((REPO_ROOT / "_toc.yml").read_text()))
    assert len(pages) >= 10
    artefacts = Path(os.environ.get("TIMID_ARTEFACTS", REPO_ROOT / "test-artefacts")) / "site"
    shutil.rmtree(artefacts, ignore_errors=True)  # screenshots of this build only
    chrome = Chromium(browser, tmp_path / "profile")
    problems, seen, phone = [], {}, {}
    machine_paths = {str(tiny_site), str(tiny_site.resolve()), str(REPO_ROOT)}
    try:
        for page in pages:
            file = html / f"{page}.html"
            assert file.exists(), f"the site lacks the page {page}"
            report = chrome.open(file.as_uri(), artefacts / f"{page.replace('/', '__')}.png")
            seen[page] = report
            for kind, items in (("failed request", report["failed"]),
                                ("request leaving the machine", report["external"]),
                                ("untypeset math", report["raw_math"]),
                                ("code wider than the page", report["wide_code"]),
                                ("table wider than its column", report["wide_tables"])):
                problems += [f"{page}: {kind}: {item}" for item in items]
            problems += [f"{page}: {m['kind']} did not load: {m['src']}"
                         for m in report["media"] if not m["ok"]]
            problems += [f"{page}: a video did not play ({v['why']}): {v['src']}"
                         for v in report["played"] if not v["played"]]
            problems += [f"{page}: a video without controls" for v in report["played"]
                         if v["played"] and not v["controls"]]
            source = file.read_text()
            problems += [f"{page}: shows the machine path {path}" for path in machine_paths
                         if path in source]
            if report["math"] and not report["mathjax_done"]:
                problems.append(f"{page}: MathJax did not finish")
            if report["text"] < 200:
                problems.append(f"{page}: nearly empty ({report['text']} characters)")
        chrome.viewport(*PHONE, mobile=True)
        for page in pages:
            phone[page] = chrome.open((html / f"{page}.html").as_uri(),
                                      artefacts / "phone" / f"{page.replace('/', '__')}.png")
            if phone[page]["page_overflow"] > 2:
                problems.append(f"{page}: at {PHONE[0]} px the page runs "
                                f"{phone[page]['page_overflow']} px past the screen")
    finally:
        chrome.close()
    assert not problems, "\n".join(problems)
    assert sum(r["typeset"] for r in seen.values()) > 0, "no page has typeset math"
    figures = {p: sum(m["kind"] == "img" for m in r["media"]) for p, r in seen.items()}
    for page in ("intro", "01_dataset", "03_train_mutex", "04_sim2real", "05_ablations",
                 "06_baselines", "07_qualitative", "08_multitask", "09_signal"):
        assert figures[f"book/notebooks/{page}"] > 0, f"{page} shows no figure"
    assert seen["book/notebooks/07_qualitative"]["played"], "chapter 07 plays no video"
    assert all((artefacts / f"{p.replace('/', '__')}.png").stat().st_size > 10_000 for p in pages)


def test_pages_are_numbered_and_next_runs_in_the_order_of_the_chapters(tiny_site, tmp_path):
    html = tiny_site / "_build" / "html"
    pages = toc_pages(yaml.safe_load((REPO_ROOT / "_toc.yml").read_text()))
    chrome = Chromium(chromium_binary(), tmp_path / "profile")
    try:
        seen = [chrome.open((html / f"{page}.html").as_uri()) for page in pages]
    finally:
        chrome.close()
    numbers = []
    for page, report in zip(pages, seen):
        stem = page.rsplit("/", 1)[-1]
        if found := re.match(r"\d\d(?=_)", stem):
            assert NUMBERED.match(report["heading"]) and report["heading"][:2] == found[0], \
                f"{page}: its title {report['heading']!r} lacks its number {found[0]}"
        if heading := NUMBERED.match(report["heading"]):
            numbers.append(int(heading[1]))
    assert numbers == sorted(numbers) and set(numbers) == set(range(max(numbers) + 1)), numbers
    assert seen[-1]["next"] is None
    for page, report, following in zip(pages, seen, pages[1:]):
        assert report["next"] == (html / f"{following}.html").as_uri(), \
            f"{page}: 'next' leads to {report['next']}, not {following}"
