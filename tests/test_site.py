"""End to end: `timid reproduce --profile tiny` builds a site that a browser renders.

The browser test opens every page of the built site in headless Chromium and
checks what a reader would see: no failed request (every figure, embedded video,
script and style loads), no request leaving the machine (MathJax is served with
the site), every formula typeset, no code block wider than the page. A
screenshot of each page is kept under ``test-artefacts/site/`` (or
``$TIMID_ARTEFACTS/site/``).
"""

import json
import os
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


def test_every_page_renders_in_headless_chromium_with_figures_videos_and_math(tiny_site, tmp_path):
    browser = chromium_binary()
    html = tiny_site / "_build" / "html"
    pages = toc_pages(yaml.safe_load((REPO_ROOT / "_toc.yml").read_text()))
    assert len(pages) >= 10
    artefacts = Path(os.environ.get("TIMID_ARTEFACTS", REPO_ROOT / "test-artefacts")) / "site"
    shutil.rmtree(artefacts, ignore_errors=True)  # screenshots of this build only
    chrome = Chromium(browser, tmp_path / "profile")
    problems, seen = [], {}
    try:
        for page in pages:
            file = html / f"{page}.html"
            assert file.exists(), f"the site lacks the page {page}"
            report = chrome.open(file.as_uri(), artefacts / f"{page.replace('/', '__')}.png")
            seen[page] = report
            for kind, items in (("failed request", report["failed"]),
                                ("request leaving the machine", report["external"]),
                                ("untypeset math", report["raw_math"]),
                                ("code wider than the page", report["wide_code"])):
                problems += [f"{page}: {kind}: {item}" for item in items]
            problems += [f"{page}: {m['kind']} did not load: {m['src']}"
                         for m in report["media"] if not m["ok"]]
            if report["math"] and not report["mathjax_done"]:
                problems.append(f"{page}: MathJax did not finish")
            if report["text"] < 200:
                problems.append(f"{page}: nearly empty ({report['text']} characters)")
    finally:
        chrome.close()
    assert not problems, "\n".join(problems)
    assert sum(r["typeset"] for r in seen.values()) > 0, "no page has typeset math"
    figures = {p: sum(m["kind"] == "img" for m in r["media"]) for p, r in seen.items()}
    for page in ("intro", "01_dataset", "03_train_mutex", "04_sim2real", "05_ablations",
                 "06_baselines", "07_qualitative", "09_multitask", "10_signal"):
        assert figures[f"book/notebooks/{page}"] > 0, f"{page} shows no figure"
    animated = [m for m in seen["book/notebooks/07_qualitative"]["media"] if m.get("animated")]
    assert animated and all(m["ok"] for m in animated), "chapter 07 plays no animation"
    assert all((artefacts / f"{p.replace('/', '__')}.png").stat().st_size > 10_000 for p in pages)
