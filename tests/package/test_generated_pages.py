"""Pages of docs/ whose figures are measured are the output of their scripts, run now.

A page that differs from what its script writes is stale (the code changed
after it was written) or was edited by hand; either way the fix is to run the
script (``make pages``), never to edit the figures.  The balance page is computed
afresh; the sweeps page from its committed table (the sweep itself takes minutes); the
whole-body page's figures by running every scenario again (slow).  Every image a page
shows exists.
"""

from __future__ import annotations

import importlib.util
import re
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _script(name: str):
    spec = importlib.util.spec_from_file_location(name, ROOT / "scripts" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize(
    "script, function, page",
    [("write_balance_page", "page", "docs/balance.md"), ("write_sweeps_page", "committed_page", "docs/sweeps.md")],
)
def test_committed_page_is_what_its_script_writes_now(script, function, page):
    written = getattr(_script(script), function)()
    committed = (ROOT / page).read_text(encoding="utf-8")
    assert committed == written, f"{page} is stale: run python scripts/{script}.py"


def test_balance_page_says_what_was_compared():
    text = (ROOT / "docs" / "balance.md").read_text(encoding="utf-8")
    assert "not the lab's own linearization" in text
    assert "M + m + I_w/R²" in text
    assert "Written by scripts/write_balance_page.py" in text


def test_a_changed_figure_makes_the_page_stale(tmp_path, monkeypatch):
    """The comparison can fail: a page with one figure changed is caught by --check."""
    module = _script("write_balance_page")
    text = module.page()
    page = tmp_path / "balance.md"
    page.write_text(text.replace("| home | ", "| home | 9", 1), encoding="utf-8")
    monkeypatch.setattr(module, "PAGE", page)
    assert module.main(["--check"]) == 1
    page.write_text(text, encoding="utf-8")
    assert module.main(["--check"]) == 0


def test_every_image_a_page_shows_exists():
    pages = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
    shown = [
        (page, target)
        for page in pages
        for target in re.findall(r"!\[[^\]]*\]\(([^)\s]+)\)", page.read_text(encoding="utf-8"))
    ]
    assert len(shown) >= 8  # the control: the pattern finds the pages' images
    missing = [f"{page.name}: {target}" for page, target in shown if not (page.parent / target).is_file()]
    assert not missing
    for name in ("balance", "sweeps", "whole-body-control", "wheel-legged"):
        assert any(page.stem == name for page, _ in shown), f"docs/{name}.md shows no image"


def _generated(text: str, markers: tuple[str, str]) -> str:
    start, end = text.index(markers[0]) + len(markers[0]), text.index(markers[1])
    return text[start:end].strip()


@pytest.mark.slow
def test_whole_body_page_is_what_the_scenarios_give_now():
    """Every scenario run again (minutes): the page's figures between its markers are theirs."""
    from krang import upkie_scenarios, wbc_scenarios

    text = (ROOT / "docs" / "whole-body-control.md").read_text(encoding="utf-8")
    for scenarios, markers in (
        (wbc_scenarios, (wbc_scenarios.DOC_START, wbc_scenarios.DOC_END)),
        (upkie_scenarios, upkie_scenarios.DOC_MARKERS),
    ):
        outcomes = [scenarios.RUNNERS[name](False) for name in scenarios.SCENARIOS]
        fresh = wbc_scenarios.markdown_figures(outcomes, "whole-body-control")
        assert _generated(text, markers) == fresh.strip(), "docs/whole-body-control.md is stale: run make pages"
