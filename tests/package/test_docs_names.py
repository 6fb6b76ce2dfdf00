"""The dotted names the README and the docs' pages quote (``krang_dyn.x.y``, ``krang.x``) exist.

A name in backticks that starts with ``krang_dyn.`` or ``krang.`` must resolve: a module, or an
attribute of the longest importable prefix, then attributes (``krang_dyn.analysis.ground_reactions``,
``krang_dyn.WheeledRobot.mass_matrix``).  The control: a name the package does not have is refused.
"""

from __future__ import annotations

import importlib
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md")), *sorted((ROOT / "docs" / "api").glob("*.md"))]
NAME = re.compile(r"`((?:krang_dyn|krang)(?:\.[A-Za-z_][A-Za-z0-9_]*)+)")


def resolves(name: str) -> bool:
    """Whether ``name`` is a module, or attributes of the longest importable module prefix."""
    parts = name.split(".")
    for split in range(len(parts), 0, -1):
        try:
            value = importlib.import_module(".".join(parts[:split]))
        except ImportError:
            continue
        for part in parts[split:]:
            if not hasattr(value, part):
                return False
            value = getattr(value, part)
        return True
    return False


def quoted() -> list[tuple[str, str]]:
    return sorted({(page.name, name) for page in PAGES for name in NAME.findall(page.read_text(encoding="utf-8"))})


def test_every_quoted_name_exists():
    names = quoted()
    assert len(names) > 30  # the control of the pattern: the pages quote many
    missing = [f"{page}: {name}" for page, name in names if not resolves(name)]
    assert not missing


@pytest.mark.parametrize("name", ["krang_dyn.analysis.no_such_module", "krang_dyn.WheeledRobot.no_such_method"])
def test_a_name_the_package_lacks_is_refused(name):
    assert not resolves(name)
