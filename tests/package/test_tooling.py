"""The habits' configuration agrees with itself: the Python that ``requires-python`` names is the one
ruff and mypy check for, and the pre-commit hooks run the commands of ``make lint`` with the
project's own tools."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())


def test_ruff_and_mypy_check_for_the_oldest_python_the_package_supports():
    oldest = re.fullmatch(r">=\s*3\.(\d+)", PYPROJECT["project"]["requires-python"])
    assert oldest, PYPROJECT["project"]["requires-python"]
    assert PYPROJECT["tool"]["ruff"]["target-version"] == f"py3{oldest[1]}"
    assert PYPROJECT["tool"]["mypy"]["python_version"] == f"3.{oldest[1]}"
    assert PYPROJECT["tool"]["mypy"]["check_untyped_defs"] is True


def _make_lint_commands() -> list[str]:
    """The recipe of ``make lint``: its commands, without the venv prefix."""
    makefile = (ROOT / "Makefile").read_text()
    recipe = re.search(r"^lint:.*\n((?:\t.*\n)+)", makefile, re.M)
    assert recipe, "Makefile has no lint recipe"
    return [line.strip().removeprefix("$(VENV)/bin/") for line in recipe[1].splitlines()]


def test_pre_commit_runs_make_lint_and_ruff_format_with_the_lint_extras_tools():
    yaml = pytest.importorskip("yaml")
    config = yaml.safe_load((ROOT / ".pre-commit-config.yaml").read_text())
    hooks = {hook["id"]: hook for repo in config["repos"] for hook in repo["hooks"]}
    assert {repo["repo"] for repo in config["repos"]} == {"local"}
    # language "system": the tools installed with the project (the lint extra), not pre-commit's own copies
    assert {hook["language"] for hook in hooks.values()} == {"system"}
    assert {"ruff", "ruff-format", "mypy"} <= set(hooks)
    entries = [hook["entry"].split() for hook in hooks.values()]
    commands = _make_lint_commands()
    assert commands, "make lint runs nothing"
    for command in commands:
        # make lint passes the tree, a hook its files; a formatting hook rewrites them and pre-commit
        # fails on the change, which is make lint's `--check`
        words = [word for word in command.split() if word not in {".", "--check"}]
        assert any(entry[: len(words)] == words for entry in entries), f"no hook runs `{command}`"
    assert hooks["ruff-format"]["entry"].split()[:2] == ["ruff", "format"]
    distributions = {"ruff": "ruff", "mypy": "mypy", "lint-imports": "import-linter"}
    lint_extra = {
        re.split(r"[<>=\[ ]", requirement)[0] for requirement in PYPROJECT["project"]["optional-dependencies"]["lint"]
    }
    assert {distributions[entry[0]] for entry in entries} <= lint_extra
