"""``make bench``: every ratio of :data:`workloads.RATIOS` through pytest-benchmark.

Runs ``benchmarks/bench_*.py`` with the interleaved-ratio timer
(:mod:`interleave`), saves the run in pytest-benchmark's storage under
``benchmarks/.results/`` (git-ignored; ``--benchmark-compare`` reads it) and as
``benchmarks/.results/last.json``, and prints each ratio's median against its
goal.  ``make bench-page`` turns ``last.json`` into ``docs/performance.md``.

Usage: ``python benchmarks/run.py [-k EXPRESSION] [extra pytest arguments]``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
RESULTS = HERE / ".results"
LAST = RESULTS / "last.json"
TIMER = "interleave.clock"


def pytest_command(paths: list[str], *arguments: str) -> list[str]:
    """The pytest invocation of the benchmarks: our timer, the benchmark files, no test-suite options."""
    return [sys.executable, "-m", "pytest", *paths, "-q", "-p", "pytest_benchmark.plugin", "-p", "no:cacheprovider",
            "-o", "python_files=bench_*.py", "-o", "addopts=", "-o", "testpaths=",
            f"--benchmark-timer={TIMER}", "--benchmark-sort=name", "-rs",
            "--benchmark-columns=median,min,max,rounds", f"--benchmark-storage=file://{RESULTS}", *arguments]


def environment() -> dict[str, str]:
    """The environment of the run: ``benchmarks/`` importable (pytest-benchmark loads the timer
    while parsing its options, before any conftest runs); no plugin but pytest-benchmark."""
    env = dict(os.environ)
    env["PYTEST_DISABLE_PLUGIN_AUTOLOAD"] = "1"
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(HERE), str(ROOT), env.get("PYTHONPATH", "")]))
    return env


def run(arguments: list[str], json_path: Path, *extra: str, tests: list[str] | None = None) -> int:
    """Run the benchmarks (all, or the pytest node ids ``tests``), writing pytest-benchmark's
    JSON to ``json_path``; returns pytest's exit code."""
    RESULTS.mkdir(exist_ok=True)
    command = pytest_command(tests or [str(HERE)], f"--benchmark-json={json_path}", *extra, *arguments)
    print("$", " ".join(command), flush=True)
    return subprocess.call(command, cwd=ROOT, env=environment())


def medians(path: Path) -> dict[str, float]:
    """``{ratio name: median of the per-round ratios}`` of a pytest-benchmark JSON file."""
    report = json.loads(path.read_text())
    return {bench["param"] if bench.get("param") else bench["name"]: bench["stats"]["median"]
            for bench in report["benchmarks"]}


def summary(path: Path) -> list[str]:
    """One line per ratio: median, goal, met."""
    report = json.loads(path.read_text())
    lines = []
    for bench in sorted(report["benchmarks"], key=lambda b: b["name"]):
        extra, value = bench["extra_info"], bench["stats"]["median"]
        goal = extra.get("goal")
        verdict = "" if goal is None else f"  goal <= {goal:.3g}: {'met' if value <= goal else 'NOT MET'}"
        lines.append(f"{bench['param'] or bench['name']:45s} {value:8.3f}{verdict}")
    return lines


def main(argv: list[str] | None = None) -> int:
    arguments = list(sys.argv[1:] if argv is None else argv)
    status = run(arguments, LAST, "--benchmark-autosave")
    if LAST.is_file():
        print("\nmedian of the per-round ratios (ours / floor):")
        print("\n".join(summary(LAST)))
        print(f"\nwrote {LAST.relative_to(ROOT)}; `make bench-page` refreshes docs/performance.md")
    return status


if __name__ == "__main__":
    sys.exit(main())
