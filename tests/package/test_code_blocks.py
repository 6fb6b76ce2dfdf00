"""Every Python block of the README and of the docs' pages runs as written, each one alone.

A reader copies one block into a fresh interpreter, from the root of a clone: so each block
runs in a fresh namespace, in a working folder that holds only a link to ``docs/`` (the pages
read their committed data from there; whatever a block writes stays in the test's folder).
A block that takes long carries ``<!-- slow -->`` on the line above its fence and runs in the
slow suite only. The negative control: a block that uses a name it does not define fails.
"""

from __future__ import annotations

import re
import runpy
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("**/*.md"))]
BLOCK = re.compile(r"^(<!--\s*slow\b[^>]*-->\n)?```python\n(.*?)^```", re.M | re.S)


def blocks(page: Path) -> list[tuple[int, bool, str]]:
    """(line of the fence, marked slow, code) of every ```python block of ``page``."""
    text = page.read_text(encoding="utf-8")
    found = []
    for match in BLOCK.finditer(text):
        line = text.count("\n", 0, match.start(2))
        found.append((line, match.group(1) is not None, match.group(2)))
    return found


def _cases():
    for page in PAGES:
        if "_build" in page.parts or "gallery" in page.parts:
            continue
        for line, slow, code in blocks(page):
            name = f"{page.relative_to(ROOT)}:{line}"
            yield pytest.param(page, line, code, id=name, marks=[pytest.mark.slow] if slow else [])


def run_block(code: str, name: str, folder: Path, monkeypatch) -> dict:
    """Run ``code`` alone as a script named ``name`` inside ``folder``; return its namespace."""
    (folder / "docs").symlink_to(ROOT / "docs", target_is_directory=True)
    monkeypatch.chdir(folder)
    script = folder / (re.sub(r"\W", "_", name) + ".py")  # the traceback names the page and the line
    script.write_text(code, encoding="utf-8")
    # As a script: `if __name__ == "__main__":` blocks (the sweeps' Dask guard) run.
    return runpy.run_path(str(script), run_name="__main__")


@pytest.mark.parametrize("page, line, code", list(_cases()))
def test_block_runs_alone(page, line, code, tmp_path, monkeypatch):
    run_block(code, f"{page.name}:{line}", tmp_path, monkeypatch)  # any exception fails the test


def test_the_readme_blocks_compute_what_they_say(tmp_path, monkeypatch):
    first, second = (code for _, _, code in blocks(ROOT / "README.md")[:2])
    for folder in ("first", "second"):
        (tmp_path / folder).mkdir()
    assert run_block(first, "README:first", tmp_path / "first", monkeypatch)["A"].shape == (19, 19)
    run_block(second, "README:second", tmp_path / "second", monkeypatch)
    assert (tmp_path / "second" / "run.npz").is_file()


def test_a_block_that_needs_an_earlier_one_fails(tmp_path, monkeypatch):
    """The control: a block that leans on another's names is caught."""
    with pytest.raises(NameError, match="robot"):
        run_block("import numpy as np\nq = robot.neutral()\n", "control", tmp_path, monkeypatch)


def test_every_page_with_code_is_seen():
    """The pattern finds the blocks: the README has its five, the marked ones are seen as slow."""
    readme = blocks(ROOT / "README.md")
    assert len(readme) >= 5
    assert any(slow for _, slow, _ in readme)
    assert all(not code.lstrip().startswith("```") for _, _, code in readme)
