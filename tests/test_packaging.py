"""The built wheel, installed in a fresh virtual environment, ships the URDF and the compiled edge,
and runs the symbolic reference.

The fresh environment gets only the wheel; its dependencies are borrowed from the
running interpreter's site-packages (added after the environment's own, so the
wheel's copy of krang and krang_dyn is the one imported, not the source tree).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import sysconfig
import venv
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> dict:
    """A fresh venv with the wheel installed: its python, site-packages and a clean environment."""
    tmp = tmp_path_factory.mktemp("wheel")
    # no PYTHONPATH: pip would take the source tree on it for an installed krang-dyn
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "KRANG_SYMBOLIC_CACHE")}
    env["XDG_CACHE_HOME"] = str(tmp / "cache")
    wheels = tmp / "wheels"
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "--no-build-isolation",
                    "--wheel-dir", str(wheels), str(ROOT)], check=True, cwd=tmp, env=env)
    wheel = next(wheels.glob("krang_dyn-*.whl"))
    venv.create(tmp / "venv", with_pip=False)
    python = tmp / "venv" / "bin" / "python"
    subprocess.run([sys.executable, "-m", "pip", "--python", str(python), "install", "--quiet", "--no-deps",
                    str(wheel)], check=True, cwd=tmp, env=env)
    site = Path(subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                               check=True, capture_output=True, text=True).stdout.strip())
    # the dependencies: this interpreter's site-packages, processed (.pth files) after the venv's own
    (site / "_dependencies.pth").write_text(f"import site; site.addsitedir({sysconfig.get_paths()['purelib']!r})\n")
    return {"python": python, "site": site, "env": env, "cwd": tmp, "cache": tmp / "cache"}


def _run(installed: dict, *args: str) -> subprocess.CompletedProcess:
    result = subprocess.run([str(installed["python"]), *args], check=False, capture_output=True, text=True,
                            cwd=installed["cwd"], env=installed["env"], timeout=600)
    assert result.returncode == 0, result.stderr
    return result


def test_the_wheel_ships_every_package_and_the_urdf(installed):
    script = ("import json, krang, krang_dyn.symbolic, krang.symbolic; "
              "print(json.dumps([krang.__file__, str(krang.URDF_PATH), krang_dyn.symbolic.__file__, "
              "krang.load().n_speeds]))")
    *files, n_speeds = json.loads(_run(installed, "-c", script).stdout)
    assert all(Path(f).is_relative_to(installed["site"]) for f in files), files
    assert Path(files[1]) == installed["site"] / "krang" / "urdf" / "krang.urdf" and Path(files[1]).is_file()
    assert n_speeds == 19
    packages = {str(p.parent.relative_to(ROOT)) for p in ROOT.glob("krang*/**/__init__.py")}
    assert all((installed["site"] / package).is_dir() for package in packages), packages
    assert (installed["site"] / "krang" / "parameters.toml").is_file()
    assert not (installed["site"] / "scripts").exists()  # the generator is a repository tool, not installed


def test_the_wheel_ships_the_compiled_edge_and_krang_takes_it(installed):
    script = ("import json, krang, krang_dyn.model._edge as e; r = krang.load(); "
              "q = r.configuration(); print(json.dumps([e.__file__, type(r._edge).__name__, "
              "r._edge.mass_matrix(q) is not None]))")
    path, kind, accepted = json.loads(_run(installed, "-c", script).stdout)
    assert Path(path).is_relative_to(installed["site"]) and Path(path).suffix == ".so", path
    assert kind == "Edge" and accepted


def test_the_installed_symbolic_reference_builds_a_sub_model_in_the_user_cache(installed):
    """``python -m krang.symbolic build --spec wip`` from the wheel: both routes generated
    into $XDG_CACHE_HOME/krang-dyn/symbolic (nothing written inside the installed
    package), and the two routes agree on the planar wheeled pendulum."""
    _run(installed, "-m", "krang.symbolic", "build", "--spec", "wip", "a", "b")
    cached = sorted(p.name for p in (installed["cache"] / "krang-dyn" / "symbolic").glob("*.py"))
    assert [name.rsplit("_", 1)[0] for name in cached] == ["krang_wip_a", "krang_wip_b"]
    assert not list(installed["site"].rglob("krang_wip_*"))
    script = ("import json, numpy as np; from krang import symbolic as K; from krang_dyn import symbolic as S; "
              "c, u = S.random_states(K.TREE, 5, seed=1); u = u[:, [0, 2]]; "
              "a, b = (K.numeric_model(r, K.WIP).terms(c, u) for r in 'ab'); "
              "print(json.dumps({k: float(np.abs(a[k] - b[k]).max() / max(np.abs(b[k]).max(), 1.0)) for k in a}))")
    differences = json.loads(_run(installed, "-c", script).stdout)
    assert set(differences) == {"A", "Cu", "Q", "B"}
    assert max(differences.values()) <= 1e-12, differences
