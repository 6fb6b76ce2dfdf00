"""Installs as a user makes them: the wheel and what it holds, the base install, each extra, and an
install on a machine without a C compiler.

Fast (the default suite): the wheel, built from a copy of the tree by setuptools' PEP 517 hooks in
this interpreter, holds every package, the URDF, ``py.typed``, the LICENSE and the compiled edge;
built with ``CC=/bin/false`` it holds everything but the edge, and the build says so.

Slow: fresh virtual environments made by ``python -m venv`` from the base interpreter, which see
nothing of this interpreter's site-packages (no ``--system-site-packages``, no ``.pth`` back to it;
checked from inside).  Their packages come from the package index through a wheelhouse filled once
by ``pip download`` (the wheel's dependencies and its extras'), and are installed with
``--no-index --find-links`` on it: the base install (``krang-dyn --help``, ``summary``, ``demo``,
``view`` of the demo's result, a command that needs an extra refused in one line); each extra added
alone, its feature working and the others still refused; ``CC=/bin/false pip install .`` of a copy
of the tree, which installs, warns once that it is slower, and gives the compiled install's numbers.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = sorted(str(p.parent.relative_to(ROOT)) for p in ROOT.glob("krang*/**/__init__.py"))


def copy_tree(destination: Path) -> Path:
    """The files a clone of this tree would have (tracked and new, not ignored), copied to ``destination``."""
    listed = subprocess.run(
        ["git", "ls-files", "--cached", "--others", "--exclude-standard", "-z"],
        cwd=ROOT,
        check=True,
        capture_output=True,
        text=True,
    ).stdout.split("\0")
    for name in filter(None, listed):
        source = ROOT / name
        if source.is_file():  # a file deleted but not yet committed is listed too
            (destination / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(source, destination / name)
    return destination


def clean_environment(tmp: Path, **extra: str) -> dict[str, str]:
    """This process's environment without what would lead a child to the source tree or this venv."""
    env = {
        k: v
        for k, v in os.environ.items()
        if k not in ("PYTHONPATH", "VIRTUAL_ENV", "KRANG_SYMBOLIC_CACHE", "PYTHONHOME", "CC")
    }
    env.update(XDG_CACHE_HOME=str(tmp / "cache"), MPLBACKEND="Agg", **extra)
    return env


def build_wheel(tree: Path, out: Path, env: dict[str, str]) -> tuple[Path, str]:
    """setuptools' ``build_wheel`` hook run on ``tree`` by this interpreter: the wheel and the build's output."""
    out.mkdir(parents=True, exist_ok=True)
    script = f"from setuptools import build_meta; print('WHEEL', build_meta.build_wheel({str(out)!r}))"
    result = subprocess.run(
        [sys.executable, "-c", script], cwd=tree, capture_output=True, text=True, env=env, timeout=600
    )
    assert result.returncode == 0, result.stdout + result.stderr
    name = result.stdout.strip().splitlines()[-1].removeprefix("WHEEL ")
    return out / name, result.stdout + result.stderr


# -- fast: the wheel ------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def wheels(tmp_path_factory) -> dict:
    tmp = tmp_path_factory.mktemp("wheels")
    env = clean_environment(tmp)
    compiled, _ = build_wheel(copy_tree(tmp / "tree"), tmp / "compiled", env)
    plain, log = build_wheel(copy_tree(tmp / "tree-no-cc"), tmp / "plain", {**env, "CC": "/bin/false"})
    return {"compiled": compiled, "plain": plain, "log": log}


def _names(wheel: Path) -> set[str]:
    with zipfile.ZipFile(wheel) as archive:
        return set(archive.namelist())


def test_the_wheel_holds_every_package_the_urdf_the_types_and_the_license(wheels):
    names = _names(wheels["compiled"])
    assert all(f"{package}/__init__.py" in names for package in PACKAGES), PACKAGES
    assert {
        "krang/urdf/krang.urdf",
        "krang/parameters.toml",
        "krang_dyn/py.typed",
        "krang/py.typed",
        "krang_dyn/model/_edge.pyi",
    } <= names
    dist_info = next(name.split("/")[0] for name in names if name.endswith(".dist-info/METADATA"))
    assert f"{dist_info}/licenses/LICENSE" in names
    with zipfile.ZipFile(wheels["compiled"]) as archive:
        metadata = archive.read(f"{dist_info}/METADATA").decode()
        license_text = archive.read(f"{dist_info}/licenses/LICENSE").decode()
    assert "License-Expression: BSD-3-Clause" in metadata and "BSD 3-Clause License" in license_text
    assert not any(name.startswith(("scripts/", "tests/", "benchmarks/")) for name in names)
    assert [name for name in names if name.startswith("krang_dyn/model/_edge.") and name.endswith(".so")]


def test_without_a_compiler_the_wheel_is_built_without_the_edge_and_the_build_says_so(wheels):
    """The negative control is the compiled wheel above: same tree, same hooks, the edge in it."""
    plain, compiled = _names(wheels["plain"]), _names(wheels["compiled"])
    assert not [name for name in plain if name.endswith(".so")]
    assert plain <= compiled and {name for name in compiled - plain if not name.endswith(".so")} == set()
    assert 'building extension "krang_dyn.model._edge" failed' in wheels["log"]


# -- slow: fresh virtual environments -------------------------------------------------------------------------


def _run(python: Path, *args: str, env: dict[str, str], cwd: Path, ok: bool = True) -> subprocess.CompletedProcess:
    result = subprocess.run([str(python), *args], capture_output=True, text=True, env=env, cwd=cwd, timeout=1800)
    if ok:
        assert result.returncode == 0, f"{args}: {result.stdout[-3000:]}\n{result.stderr[-3000:]}"
    return result


def _venv(path: Path, env: dict[str, str], cwd: Path) -> Path:
    base = Path(getattr(sys, "_base_executable", sys.executable))
    subprocess.run([str(base), "-m", "venv", str(path)], check=True, env=env, cwd=cwd, timeout=600)
    return path / "bin" / "python"


ISOLATION = r"""
import json, site, sys, sysconfig
print(json.dumps({"path": sys.path, "prefix": sys.prefix, "base": sys.base_prefix,
                  "stdlib": sysconfig.get_paths()["stdlib"], "site": site.getsitepackages()}))
"""


@pytest.fixture(scope="module")
def fresh(tmp_path_factory) -> dict:
    """The wheelhouse, the built wheel and a venv with the base install (nothing but the wheel's dependencies)."""
    tmp = tmp_path_factory.mktemp("fresh")
    env = clean_environment(tmp)
    python = _venv(tmp / "base", env, tmp)
    house = tmp / "wheelhouse"
    # the build's own requirements, then the wheel built from them alone, then everything it and its extras need
    _run(
        python, "-m", "pip", "download", "--quiet", "--dest", str(house), "setuptools>=77", "numpy>=2", env=env, cwd=tmp
    )
    offline = ["--no-index", "--find-links", str(house)]
    _run(
        python,
        "-m",
        "pip",
        "wheel",
        "--quiet",
        "--no-deps",
        *offline,
        "--wheel-dir",
        str(tmp / "dist"),
        str(copy_tree(tmp / "tree")),
        env=env,
        cwd=tmp,
    )
    wheel = next((tmp / "dist").glob("krang_dyn-*.whl"))
    _run(
        python,
        "-m",
        "pip",
        "download",
        "--quiet",
        "--dest",
        str(house),
        f"{wheel}[wbc,sweep,symbolic,ocp]",
        env=env,
        cwd=tmp,
    )
    _run(python, "-m", "pip", "install", "--quiet", *offline, str(wheel), env=env, cwd=tmp)
    return {"tmp": tmp, "env": env, "python": python, "offline": offline, "wheel": wheel, "bin": python.parent}


def _isolated(python: Path, env: dict[str, str], cwd: Path) -> None:
    """The venv's sys.path: its own site-packages and the base interpreter's standard library, nothing else."""
    facts = json.loads(_run(python, "-c", ISOLATION, env=env, cwd=cwd).stdout)
    prefix, base = Path(facts["prefix"]).resolve(), Path(facts["base"]).resolve()
    for entry in facts["path"]:
        resolved = Path(entry).resolve() if entry else cwd.resolve()
        if resolved == cwd.resolve() or resolved.is_relative_to(prefix):
            continue
        # the standard library (lib/python3.X, its zip, lib-dynload), never a site-packages outside the venv
        assert resolved.is_relative_to(base) and not {"site-packages", "dist-packages"} & set(resolved.parts), entry
    assert str(Path(sys.prefix).resolve()) not in {str(Path(p).resolve()) for p in facts["path"] if p}
    venv_site = Path(facts["site"][0])
    assert venv_site.is_relative_to(prefix)
    for pth in venv_site.glob("*.pth"):  # what pip's own packages leave; nothing that adds another folder
        text = pth.read_text()
        assert "site-packages" not in text.replace(str(venv_site), "") and "addsitedir" not in text, (pth, text)


@pytest.mark.slow
def test_the_base_install_is_isolated_and_has_no_extra(fresh):
    _isolated(fresh["python"], fresh["env"], fresh["tmp"])
    # the negative control: a .pth back to this interpreter's site-packages, as the old test had, is seen
    site = Path(
        json.loads(_run(fresh["python"], "-c", ISOLATION, env=fresh["env"], cwd=fresh["tmp"]).stdout)["site"][0]
    )
    outer = next(p for p in sys.path if p.endswith("site-packages"))
    (site / "_outer.pth").write_text(f"import site; site.addsitedir({outer!r})\n")
    try:
        with pytest.raises(AssertionError):
            _isolated(fresh["python"], fresh["env"], fresh["tmp"])
    finally:
        (site / "_outer.pth").unlink()
    script = (
        "import importlib.util, json, krang, krang_dyn; print(json.dumps([krang_dyn.__file__, "
        "[m for m in ('proxsuite', 'dask', 'distributed', 'pandas', 'pyarrow', 'sympy') "
        "if importlib.util.find_spec(m)]]))"
    )
    path, extras_found = json.loads(_run(fresh["python"], "-c", script, env=fresh["env"], cwd=fresh["tmp"]).stdout)
    assert Path(path).is_relative_to(fresh["tmp"] / "base") and extras_found == []


@pytest.mark.slow
def test_the_base_install_runs_help_summary_demo_and_view(fresh):
    env, cwd, krang_dyn = fresh["env"], fresh["tmp"], fresh["bin"] / "krang-dyn"
    commands = ("summary", "demo", "wbc", "sweep", "view")
    assert all(c in _run(krang_dyn, "--help", env=env, cwd=cwd).stdout for c in commands)
    for command in ([c, "--help"] for c in ("summary", "demo", "wbc", "view")):
        _run(krang_dyn, *command, env=env, cwd=cwd)
    summary = _run(krang_dyn, "summary", env=env, cwd=cwd)
    assert "track width L" in summary.stdout and summary.stderr == ""  # compiled: no warning
    demo = _run(krang_dyn, "demo", "--short", "--output", "demo", env=env, cwd=cwd)
    assert "the rolling model held for the whole run" in demo.stdout
    view = _run(krang_dyn, "view", "demo/demo.npz", "--html", "demo/view.html", env=env, cwd=cwd)
    assert "wrote" in view.stdout and (cwd / "demo" / "view.html").stat().st_size > 10_000
    edge = "import krang; print(type(krang.load()._edge).__name__)"
    assert _run(fresh["python"], "-c", edge, env=env, cwd=cwd).stdout.strip() == "Edge"


@pytest.mark.slow
def test_the_base_install_refuses_a_command_that_needs_an_extra_in_one_line(fresh):
    env, cwd = fresh["env"], fresh["tmp"]
    refused = _run(fresh["bin"] / "krang-dyn", "wbc", "--short", env=env, cwd=cwd, ok=False)
    assert refused.returncode == 1
    assert refused.stderr.strip().splitlines() == [refused.stderr.strip()]
    assert "pip install 'krang-dyn[wbc]'" in refused.stderr


FEATURES = {
    "wbc": (
        "import krang, numpy as np; from krang_dyn import WholeBodyController, simulate; r = krang.load(); "
        "c = WholeBodyController(r, posture=krang.POSES['home']); "
        "res = simulate(r, r.configuration(krang.POSES['home']), duration=0.01, controller=c, progress=False); "
        "print(len(res.t), bool(np.isfinite(res.tau).all()))",
        "11 True",
    ),
    "sweep": (
        "import tempfile, krang_dyn as k; from krang.sweeps import push_recovery, default_space; "
        "t = k.run_sweep(push_recovery(0.2, 'home'), default_space(2, 0), tempfile.mkdtemp(), n_workers=1, "
        "progress=False); "
        "print(len(t), sorted(t['run']))",
        "2 [0, 1]",
    ),
    "symbolic": (
        "from krang import symbolic as K; m = K.numeric_model('a', K.WIP); print(type(m).__name__)",
        "NumericModel",
    ),
    "ocp": (
        "import krang; from krang_dyn import find_equilibrium, ocp; r = krang.load(); "
        "q0 = find_equilibrium(r, krang.POSES['home']).q; p = ocp.Problem(r, q0, horizon=0.1, dt=0.02); "
        "p.drive_to(x=0.01, y=0.0, heading=0.0); print(len(p.solve(max_iterations=2).tau))",
        "5",
    ),
}
"""Extra -> (a script using its feature, what it prints)."""


@pytest.mark.slow
def test_each_extra_installed_alone_brings_its_feature_and_only_its_own(fresh):
    env, cwd, python = fresh["env"], fresh["tmp"], fresh["python"]
    # each extra's feature is refused until its own extra is installed, whatever was installed before it
    for extra, (script, expected) in FEATURES.items():
        refused = _run(python, "-c", script, env=env, cwd=cwd, ok=False)
        assert refused.returncode != 0 and f"pip install 'krang-dyn[{extra}]'" in refused.stderr, refused.stderr
        # the error's own line (krang-dyn is installed, so pip takes the extra's requirements from it)
        _run(python, "-m", "pip", "install", "--quiet", *fresh["offline"], f"krang-dyn[{extra}]", env=env, cwd=cwd)
        assert _run(python, "-c", script, env=env, cwd=cwd).stdout.strip().splitlines()[-1] == expected


@pytest.mark.slow
def test_without_a_compiler_pip_install_of_a_clone_installs_and_warns_once(fresh):
    """``CC=/bin/false pip install .`` on a copy of the tree: installed without the edge, one warning
    naming what is slower, and the numbers of the compiled install (the Python path against the C edge)."""
    tmp, env = fresh["tmp"], fresh["env"]
    python = _venv(tmp / "no-cc", env, tmp)
    tree = copy_tree(tmp / "tree-no-cc")
    _run(python, "-m", "pip", "install", "--quiet", *fresh["offline"], ".", env={**env, "CC": "/bin/false"}, cwd=tree)
    _isolated(python, env, tmp)
    summary = _run(tmp / "no-cc" / "bin" / "krang-dyn", "summary", env=env, cwd=tmp)
    warnings = [line for line in summary.stderr.splitlines() if "Warning" in line]
    assert len(warnings) == 1 and "slower" in warnings[0] and "_edge" in warnings[0], summary.stderr
    script = (
        "import json, warnings, numpy as np, krang; warnings.simplefilter('ignore'); r = krang.load(); "
        "q = r.configuration(krang.POSES['home']); u = np.linspace(-1, 1, r.n_speeds); "
        "print(json.dumps([type(r._edge).__name__, r.mass_matrix(q).tolist(), "
        "r.nonlinear_effects(q, u).tolist()]))"
    )
    kind, A, h = json.loads(_run(python, "-c", script, env=env, cwd=tmp).stdout)
    compiled_kind, A_c, h_c = json.loads(_run(fresh["python"], "-c", script, env=env, cwd=tmp).stdout)
    assert kind == "RefusingEdge" and compiled_kind == "Edge"
    np.testing.assert_allclose(A, A_c, rtol=0, atol=1e-12)
    np.testing.assert_allclose(h, h_c, rtol=0, atol=1e-10)


def test_every_extra_has_its_feature_checked_in_a_venv_of_its_own():
    """The table of the slow test covers every extra the package names (a new extra needs its row)."""
    from krang_dyn import extras

    assert set(FEATURES) == set(extras.EXTRAS)
