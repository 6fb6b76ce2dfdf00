"""Pages of docs/ whose figures are measured are the output of their scripts, run now.

A page that differs from what its script writes is stale (the code changed
after it was written) or was edited by hand; either way the fix is to run the
script, never to edit the figures.
"""

from __future__ import annotations

import importlib.util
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


@pytest.mark.parametrize("script, page", [("write_balance_page", "docs/balance.md")])
def test_committed_page_is_what_its_script_writes_now(script, page):
    written = _script(script).page()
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
