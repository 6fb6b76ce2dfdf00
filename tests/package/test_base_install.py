"""The command line on the base install: every command that needs no extra works, the others say which
extra to install in one line.

A subprocess hides every extra's packages (pandas, pyarrow, Dask, proxsuite, SymPy) behind a
``sys.meta_path`` finder that refuses them, as on ``pip install krang-dyn`` without extras, and runs
the commands in it one after the other.  The real base install, in a fresh virtual environment,
is ``tests/package/test_packaging.py`` (slow).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import krang
from krang_dyn.sim.simulate import simulate
from tests.package.hidden_extras import HIDDEN, run_hidden

SCRIPT = r"""
import contextlib, io, runpy, traceback

COMMANDS = ARGS[0]
report = {"refused": []}
for module in sorted(HIDDEN):
    try:
        __import__(module)
    except ImportError:
        report["refused"].append(module)

from krang.cli import main

answers = []
for argv in COMMANDS:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            if argv[0] == "-m":
                sys.argv = [argv[1], *argv[2:]]
                runpy.run_module(argv[1], run_name="__main__", alter_sys=True)
                code = 0
            else:
                code = main(argv)
        except SystemExit as exit:
            code = exit.code if isinstance(exit.code, int) else (print(exit.code, file=sys.stderr) or 1)
        except BaseException:
            traceback.print_exc()
            code = "traceback"
    answers.append({"argv": argv, "code": code, "out": out.getvalue(), "err": err.getvalue()})
report["answers"] = answers
report["loaded"] = sorted(m for m in sys.modules if m.partition(".")[0] in HIDDEN)
print(json.dumps(report))
"""

WORKING = [
    ["--help"],
    *([command, "--help"] for command in ("summary", "demo", "wbc", "view")),
    ["sweep", "push-recovery", "--help"],
    ["summary"],
]
"""Commands of the base install: exit status 0."""

NEEDS_EXTRA = {
    "wbc": ["wbc", "--short", "--no-html"],
    "sweep": ["sweep", "push-recovery", "--runs", "2"],
    "symbolic": ["-m", "krang.symbolic", "build", "--spec", "wip", "a"],
}
"""Extra -> a command that needs it."""


def _run(hidden: list[str], commands: list[list[str]], cwd: Path) -> dict:
    return run_hidden(SCRIPT, hidden, commands, cwd=cwd)


@pytest.fixture(scope="module")
def saved_result(tmp_path_factory) -> Path:
    robot = krang.load()
    result = simulate(robot, robot.configuration(krang.POSES["home"]), duration=0.02, progress=False)
    return result.save_npz(tmp_path_factory.mktemp("base") / "run.npz")


def test_the_commands_of_the_base_install_work_without_any_extra(saved_result, tmp_path):
    html = tmp_path / "run.html"
    report = _run(HIDDEN, [*WORKING, ["view", str(saved_result), "--html", str(html)]], tmp_path)
    assert report["refused"] == HIDDEN  # the finder hides them all
    for answer in report["answers"]:
        assert answer["code"] == 0, answer
    help_text = report["answers"][0]["out"]
    assert all(command in help_text for command in ("summary", "demo", "wbc", "sweep", "view"))
    summary = report["answers"][len(WORKING) - 1]["out"]
    assert "track width L" in summary and "reduced terms at pose 'home'" in summary
    assert html.is_file() and html.stat().st_size > 10_000
    assert report["loaded"] == []


def test_a_command_that_needs_an_extra_says_which_in_one_line(tmp_path):
    report = _run(HIDDEN, list(NEEDS_EXTRA.values()), tmp_path)
    for extra, answer in zip(NEEDS_EXTRA, report["answers"]):
        assert answer["code"] == 1, answer
        lines = answer["err"].strip().splitlines()
        assert len(lines) == 1, answer["err"]
        assert f"pip install 'krang-dyn[{extra}]'" in lines[0] and "Traceback" not in answer["err"]
    assert not list(tmp_path.iterdir()), "a refused command wrote files"


def test_summary_says_krangs_facts_once_and_no_raw_matrix(saved_result, tmp_path):
    report = _run([], [["summary"]], tmp_path)
    text = report["answers"][0]["out"]
    robot = krang.load()
    assert text.count("0.715") == 1 and text.count(str(krang.URDF_PATH)) == 1
    assert text.count(", ".join(robot.speed_names)) == 1
    assert "[[" not in text and len(text.splitlines()) <= 25
    assert max(len(line) for line in text.splitlines()) <= 200
    # the spectrum it prints is the mass matrix's (numpy's eigenvalues of Pinocchio's CRBA through S)
    q = robot.configuration(krang.POSES["home"])
    eigenvalues = np.linalg.eigvalsh(robot.mass_matrix(q))
    assert f"eigenvalues {eigenvalues.min():.4g} to {eigenvalues.max():.4g}" in text
