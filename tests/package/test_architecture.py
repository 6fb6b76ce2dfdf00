"""The layers contract (import-linter, configured in pyproject.toml) holds, and fails when broken.

The package is copied into a temporary directory; each case adds one import
that breaks one contract (an upward import, a cycle inside a layer, the
symbolic reference reaching for Pinocchio) and ``lint-imports`` with the
project's own configuration must then fail, naming the offending import.  The
untouched copy must pass, so the failures are the added lines' doing.
"""

from __future__ import annotations

import ast
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
LINT_IMPORTS = Path(sys.executable).with_name("lint-imports")

pytestmark = pytest.mark.skipif(not LINT_IMPORTS.is_file(), reason="import-linter is not installed (the lint extra)")


def _lint_copy(tmp_path: Path, module: str | None = None, line: str = "") -> subprocess.CompletedProcess:
    """Run lint-imports on a copy of the package, with ``line`` appended to ``module`` (a path in it)."""
    shutil.copytree(ROOT / "krang_dyn", tmp_path / "krang_dyn", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copyfile(ROOT / "pyproject.toml", tmp_path / "pyproject.toml")
    if module is not None:
        target = tmp_path / module
        target.write_text(target.read_text() + f"\n{line}\n")
    environment = {**os.environ, "PYTHONPATH": str(tmp_path)}
    return subprocess.run(
        [str(LINT_IMPORTS), "--no-cache", str(tmp_path / "pyproject.toml")],
        cwd=tmp_path,
        env=environment,
        capture_output=True,
        text=True,
        timeout=120,
    )


def test_the_package_keeps_its_contracts(tmp_path):
    result = _lint_copy(tmp_path)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "3 kept, 0 broken" in result.stdout


LAYERS = "Layers: viz above sim"
SYMBOLIC = "The symbolic reference shares no code"
CYCLES = "No import cycles"


@pytest.mark.parametrize(
    "module, line, contract, evidence",
    [
        # model, the bottom of the Pinocchio path, must not know the viewer at the top.
        (
            "krang_dyn/model/urdf.py",
            "import krang_dyn.viz.scene",
            LAYERS,
            "krang_dyn.model.urdf -> krang_dyn.viz.scene",
        ),
        # analysis below control: the former gains <-> linearization cycle.
        (
            "krang_dyn/analysis/linearization.py",
            "from krang_dyn.control import gains",
            LAYERS,
            "krang_dyn.analysis.linearization -> krang_dyn.control.gains",
        ),
        # a cycle inside one layer
        (
            "krang_dyn/analysis/derivatives.py",
            "import krang_dyn.analysis.linearization",
            CYCLES,
            "No cycles are allowed in krang_dyn.analysis",
        ),
        # the symbolic reference shares no code with the Pinocchio path
        ("krang_dyn/symbolic/rotations.py", "import pinocchio", SYMBOLIC, "krang_dyn.symbolic.rotations -> pinocchio"),
        (
            "krang_dyn/symbolic/tree.py",
            "from krang_dyn.model import urdf",
            SYMBOLIC,
            "krang_dyn.symbolic.tree -> krang_dyn.model.urdf",
        ),
    ],
)
def test_a_forbidden_import_breaks_a_contract(tmp_path, module, line, contract, evidence):
    result = _lint_copy(tmp_path, module, line)
    assert result.returncode != 0, result.stdout
    text = " ".join(result.stdout.split())  # the report wraps long contract names
    assert f"{contract}" in text and "BROKEN" in text, text
    broken = text[text.index("Broken contracts") :]
    assert contract in broken and evidence in broken, broken


def test_the_architecture_page_names_every_module():
    """docs/architecture.md's table names only modules that exist, and every module of
    krang_dyn's folders (a new module must find its row; a removed one must lose it)."""
    import re

    page = (ROOT / "docs" / "architecture.md").read_text().split("The folders are layers")[0]
    rows = "\n".join(line for line in page.splitlines() if line.startswith("|"))
    named = set()
    for cell in re.findall(r"`([a-z_]+/(?:[a-z_]+/)*(?:[a-z_]+\.py)?)`", rows):
        path = ROOT / "krang_dyn" / cell
        assert path.exists(), f"docs/architecture.md names {cell}, which is not in krang_dyn/"
        named |= {path} if path.is_file() else set(path.glob("*.py"))
    folders = [p for p in (ROOT / "krang_dyn").rglob("*") if p.is_dir() and (p / "__init__.py").is_file()]
    modules = {m for folder in folders for m in folder.glob("*.py") if m.name != "__init__.py"}
    missing = sorted(str(m.relative_to(ROOT / "krang_dyn")) for m in modules - named)
    assert not missing, f"docs/architecture.md has no row for {missing}"


def _re_exports_only(source: str) -> bool:
    """A shim: a docstring, imports and ``__all__``, nothing of its own."""
    body = ast.parse(source).body
    return any(isinstance(node, (ast.Import, ast.ImportFrom)) for node in body) and all(
        isinstance(node, (ast.Import, ast.ImportFrom))
        or (isinstance(node, ast.Expr) and isinstance(node.value, ast.Constant))
        or (isinstance(node, ast.Assign) and [getattr(t, "id", "") for t in node.targets] == ["__all__"])
        for node in body
    )


def _imported_names(source: str) -> set[str]:
    """The names a module binds by ``from ... import`` at its top level."""
    return {
        alias.asname or alias.name
        for node in ast.parse(source).body
        if isinstance(node, ast.ImportFrom)
        for alias in node.names
    }


def _top_level_names() -> set[str]:
    """The public names of ``krang_dyn`` (``__all__`` and the lazy ones), read from its source."""
    body = ast.parse((ROOT / "krang_dyn" / "__init__.py").read_text()).body
    names: set[str] = set()
    for node in body:
        target = (
            node.target
            if isinstance(node, ast.AnnAssign)
            else (node.targets[0] if isinstance(node, ast.Assign) else None)
        )
        if getattr(target, "id", None) == "__all__":
            names |= set(ast.literal_eval(node.value))
        if getattr(target, "id", None) == "_LAZY":
            for key in node.value.keys:
                names |= {key.value} if key is not None else set()
            for key, value in zip(node.value.keys, node.value.values):  # the ** {name: ... for name in (...)} parts
                if key is None:
                    names |= set(ast.literal_eval(value.generators[0].iter))
    return names


def test_no_module_only_re_exports_another_modules_names():
    """One name per thing: a public name lives in the module that owns it and at the top level
    (``krang_dyn/__init__.py``), never in a module that only imports it from elsewhere, nor in a
    package's ``__init__`` beside the top level (``krang_dyn.symbolic``, the independent reference,
    keeps its own names, which the top level does not export)."""
    top = _top_level_names()
    assert {"load_robot", "simulate", "WholeBodyController", "run_sweep", "symbolic"} <= top, sorted(top)
    shims, doubled = [], {}
    for module in sorted((ROOT / "krang_dyn").rglob("*.py")):
        if module == ROOT / "krang_dyn" / "__init__.py":
            continue
        source = module.read_text()
        if module.name == "__init__.py":
            if _imported_names(source) & top:
                doubled[str(module.relative_to(ROOT))] = sorted(_imported_names(source) & top)
        elif _re_exports_only(source):
            shims.append(str(module.relative_to(ROOT)))
    assert not shims, f"modules that only re-export: {shims}"
    assert not doubled, f"package faces that repeat top-level names: {doubled}"


def test_the_shim_detectors_find_a_shim():
    shim = '"""Doc."""\n\nfrom krang_dyn.sim.simulate import simulate\n\n__all__ = ["simulate"]\n'
    assert _re_exports_only(shim) and "simulate" in _imported_names(shim)
    assert not _re_exports_only(shim + "\n\ndef own():\n    return simulate\n")
    assert not _re_exports_only('"""A package face that is a docstring alone."""\n')
