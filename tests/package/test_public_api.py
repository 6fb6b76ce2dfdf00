"""The public face: ``krang_dyn``'s top level, its lazy names and the extras they need.

``import krang_dyn`` must work on the base install: a subprocess hides the
extras' packages behind a ``sys.meta_path`` finder that refuses them, imports
the package, and asks for the names that need them, which must raise
:class:`~krang_dyn.errors.MissingExtraError` naming the extra.  The same script
without the finder (the negative control) gets every name, so the errors are
the hidden packages' doing.
"""

from __future__ import annotations

import ast
import re
import tomllib
from pathlib import Path

import pytest

import krang_dyn
from krang_dyn import extras
from krang_dyn.errors import KrangDynError, MissingExtraError
from tests.package.hidden_extras import HIDDEN, ROOT, run_hidden

NEEDS_EXTRA = {
    "WholeBodyController": "wbc",
    "run_sweep": "sweep",
    "run_serial": "sweep",
    "rerun": "sweep",
    "ResultStore": "sweep",
    "symbolic": "symbolic",
    "ocp": "ocp",
}

SCRIPT = r"""report = {}
try:
    import proxsuite  # noqa: F401
    report["blocker"] = "proxsuite imported"
except ImportError:
    report["blocker"] = "refused"

import krang_dyn
import krang

report["loaded_by_import"] = sorted(m for m in sys.modules if m.partition(".")[0] in
                                    HIDDEN | {"proxsuite", "dask", "distributed", "pandas", "pyarrow", "sympy",
                                              "meshcat", "matplotlib"})
from krang_dyn import *  # noqa: F403  everything of __all__, on the base install

robot = krang.load()
result = krang_dyn.simulate(robot, robot.configuration(krang.POSES["home"]), duration=0.004, dt=1e-3,
                            progress=False, stop_on=())
report["simulated"] = len(result.t)
from krang.cli import build_parser

report["parser"] = build_parser().prog
report["loaded_after_use"] = sorted(m for m in sys.modules if m.partition(".")[0] in HIDDEN)
report["names"] = {}
for name in ARGS[0]:
    try:
        value = getattr(krang_dyn, name)
    except krang_dyn.MissingExtraError as error:
        report["names"][name] = {"extra": error.extra, "missing": error.missing, "message": str(error),
                                 "import_error": isinstance(error, ImportError)}
    else:
        report["names"][name] = {"module": getattr(value, "__module__", None) or value.__name__}
for statement in ("import krang_dyn.symbolic", "from krang_dyn import symbolic", "import krang_dyn.ocp",
                  "from krang_dyn import ocp"):
    try:
        exec(statement)
    except krang_dyn.MissingExtraError as error:
        report[statement] = error.extra
    else:
        report[statement] = "imported"
print(json.dumps(report))
"""


def _run(hidden: list[str]) -> dict:
    return run_hidden(SCRIPT, hidden, list(NEEDS_EXTRA), timeout=300)


def test_import_krang_dyn_needs_no_extra_and_the_lazy_names_name_theirs():
    report = _run(HIDDEN)
    assert report["blocker"] == "refused"
    assert report["loaded_by_import"] == [], "import krang_dyn imported an extra or the viewer's packages"
    assert report["simulated"] == 5 and report["parser"]
    assert report["loaded_after_use"] == []
    for name, extra in NEEDS_EXTRA.items():
        answer = report["names"][name]
        assert answer.get("extra") == extra, (name, answer)
        assert answer["import_error"] and answer["missing"] in extras.EXTRAS[extra]
        assert f"pip install 'krang-dyn[{extra}]'" in answer["message"], answer["message"]
    assert report["import krang_dyn.symbolic"] == "symbolic"
    assert report["from krang_dyn import symbolic"] == "symbolic"
    assert report["import krang_dyn.ocp"] == report["from krang_dyn import ocp"] == "ocp"


def test_without_hiding_anything_the_same_names_resolve():
    """The negative control: the extras installed, nothing hidden, every lazy name comes."""
    missing = [module for module in HIDDEN if not extras.installed(module)]
    if missing:
        pytest.skip(f"extras not installed here: {missing}")
    report = _run([])
    assert report["blocker"] == "proxsuite imported"
    for name in NEEDS_EXTRA:
        assert "module" in report["names"][name], (name, report["names"][name])
    assert report["names"]["WholeBodyController"]["module"] == "krang_dyn.control.wbc.controller"
    assert report["import krang_dyn.symbolic"] == "imported"
    assert report["import krang_dyn.ocp"] == "imported"


def test_every_public_name_resolves_to_its_owner():
    for name in krang_dyn.__all__:
        value = getattr(krang_dyn, name)
        owner = getattr(value, "__module__", None)
        if owner is not None:  # a class or a function: defined in a module of the package, not here
            assert owner.startswith("krang_dyn.") and owner != "krang_dyn", (name, owner)
    assert set(krang_dyn._LAZY) <= set(dir(krang_dyn))
    assert krang_dyn.Viewer is __import__("krang_dyn.viz.server", fromlist=["Viewer"]).Viewer
    with pytest.raises(AttributeError, match="no_such_name"):
        krang_dyn.no_such_name  # noqa: B018


def test_missing_extra_error_is_a_krang_dyn_error_and_an_import_error():
    error = MissingExtraError("krang_dyn.WholeBodyController", "wbc", "proxsuite")
    assert isinstance(error, KrangDynError) and isinstance(error, ImportError)
    assert (error.feature, error.extra, error.missing, error.name) == (
        "krang_dyn.WholeBodyController",
        "wbc",
        "proxsuite",
        "proxsuite",
    )
    assert "pip install 'krang-dyn[wbc]'" in str(error)
    with pytest.raises(MissingExtraError) as raised:
        extras.EXTRAS["no_such_extra"] = ("no_such_module_krang_dyn_test",)
        try:
            extras.require("no_such_extra", "a test")
        finally:
            del extras.EXTRAS["no_such_extra"]
    assert raised.value.missing == "no_such_module_krang_dyn_test"


def test_the_extras_table_is_what_pyproject_installs():
    """extras.EXTRAS names, for each extra the lazy names need, the modules its distributions bring."""
    declared = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    for extra, modules in extras.EXTRAS.items():
        brought = set()
        for requirement in declared[extra]:
            name, _, rest = requirement.partition("[")
            brought |= {name.strip().replace("-", "_")} | ({rest.rstrip("]")} if rest else set())
        assert brought == set(modules), (extra, sorted(brought), modules)


# -- what users read uses the top level ---------------------------------------------------

TOP_LEVEL = set(krang_dyn.__all__) | set(krang_dyn._LAZY) | {"errors"}


def _names_used(code: str) -> set[str]:
    """What the code takes from the package: ``name`` for ``krang_dyn.name`` (an import from the
    top level or an attribute of it), ``"path:sub"`` for an import of a module path ``krang_dyn.sub...``."""
    used = set()
    for node in ast.walk(ast.parse(code)):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.partition(".")[0] == "krang_dyn":
            if node.module == "krang_dyn":
                used |= {alias.name for alias in node.names}
            else:
                used.add("path:" + node.module.split(".")[1])
        elif isinstance(node, ast.Import):
            used |= {"path:" + alias.name.split(".")[1] for alias in node.names if alias.name.startswith("krang_dyn.")}
        elif isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id == "krang_dyn":
            used.add(node.attr)
    return used


def _not_top_level(code: str) -> set[str]:
    return _names_used(code) - TOP_LEVEL


def _code_blocks(path: Path) -> list[str]:
    return re.findall(r"```python\n(.*?)```", path.read_text(), re.S)


@pytest.mark.parametrize(
    "path",
    [
        "README.md",
        "docs/whole-body-control.md",
        "docs/sweeps.md",
        "docs/getting-started.md",
        "docs/wheel-legged.md",
        *sorted(str(p.relative_to(ROOT)) for p in (ROOT / "examples").glob("*.py")),
    ],
)
def test_the_readme_docs_and_examples_use_only_top_level_names(path):
    file = ROOT / path
    blocks = [file.read_text()] if file.suffix == ".py" else _code_blocks(file)
    assert blocks, f"{path} has no Python"
    for code in blocks:
        try:
            bad = _not_top_level(code)
        except SyntaxError:  # an elided example (``{"left_hip": 0.6, ...}``): its import lines
            bad = _not_top_level("\n".join(line for line in code.splitlines() if "import" in line))
        assert not bad, f"{path} uses krang_dyn names off the top level: {sorted(bad)}"


def test_the_top_level_check_catches_a_module_path():
    assert _not_top_level("from krang_dyn.sim.simulate import simulate") == {"path:sim"}
    assert _not_top_level("import krang_dyn\nkrang_dyn.control.balance.BalanceController") == {"control"}
    assert _not_top_level("import krang_dyn.viz.scene") == {"path:viz"}
    assert _not_top_level("from krang_dyn import no_such_name") == {"no_such_name"}
    assert (
        _not_top_level("from krang_dyn import simulate, BalanceController\nimport krang_dyn\nkrang_dyn.load_robot")
        == set()
    )


def test_the_api_index_lists_every_public_name():
    text = (ROOT / "docs" / "api" / "index.md").read_text()
    listed = set(re.findall(r"`krang_dyn\.([A-Za-z_]+)[ `]", text))
    errors = {
        name
        for name in krang_dyn.__all__
        if isinstance(getattr(krang_dyn, name), type) and issubclass(getattr(krang_dyn, name), KrangDynError)
    }
    assert TOP_LEVEL - {"errors"} - errors <= listed, sorted(TOP_LEVEL - {"errors"} - errors - listed)
    assert listed <= TOP_LEVEL, sorted(listed - TOP_LEVEL)


WALK = r"""
import importlib
import pkgutil

import krang
import krang_dyn

answers = {}
for package in (krang_dyn, krang):
    for module in pkgutil.walk_packages(package.__path__, package.__name__ + "."):
        try:
            importlib.import_module(module.name)
        except krang_dyn.MissingExtraError as error:
            answers[module.name] = f"extra {error.extra}"
        except BaseException as error:
            answers[module.name] = f"{type(error).__name__}: {error}"
        else:
            answers[module.name] = "imported"
print(json.dumps(answers))
"""


def test_every_module_imports_on_the_base_install_or_names_its_extra():
    """Also modules imported directly (``import krang_dyn.control.wbc.qp``), not only the top level's names."""
    answers = run_hidden(WALK, HIDDEN, timeout=300)
    assert len(answers) > 40
    wrong = {
        name: answer for name, answer in answers.items() if answer != "imported" and not answer.startswith("extra ")
    }
    assert not wrong
    assert answers["krang_dyn.control.wbc.qp"] == "extra wbc"


def test_the_module_walk_sees_a_bare_import_error():
    """Negative control: SciPy (a base dependency) unloaded and hidden after the top level, modules fail bare."""
    unload = "import krang_dyn\nfor name in [m for m in sys.modules if m.partition('.')[0] == 'scipy']:\n"
    unload += "    del sys.modules[name]\nHIDDEN.add('scipy')\n"
    answers = run_hidden(unload + WALK, HIDDEN, timeout=300)
    assert answers["krang_dyn.control.wbc.state"].startswith("ModuleNotFoundError")
