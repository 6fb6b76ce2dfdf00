"""``make bench``: every ratio of :data:`workloads.RATIOS` through pytest-benchmark, in several processes.

Runs ``benchmarks/bench_*.py`` with the interleaved-ratio timer
(:mod:`interleave`) in ``--processes`` separate Python processes (3 by
default), one after the other.  Within a process the load of a shared machine
cancels in each round's ratio; between processes it does not (a process whose
CPU the host shares with a busy neighbour runs our Python-heavy calls slower
than Pinocchio's C++ floor, by up to some 15 %), so each ratio's value is the
median of the per-process medians, with their range kept beside it.  The first
process is saved in pytest-benchmark's storage under ``benchmarks/.results/``
(git-ignored; ``--benchmark-compare`` reads it), each as
``benchmarks/.results/process<k>.json``, and the merged result as
``benchmarks/.results/last.json``; the ratios' medians are printed against
their goals.  ``make bench-page`` turns ``last.json`` into ``docs/performance.md``.

Usage: ``python benchmarks/run.py [--processes N] [-k EXPRESSION] [extra pytest arguments]``.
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


def merge(paths: list[Path], output: Path) -> None:
    """The reports of several processes as one: per benchmark, the median of the processes'
    medians (``stats.median``), their list (``extra_info["process_medians"]``) and the median
    over processes of each workload's time per call (``extra_info["median_us"]``)."""
    import statistics

    reports = [json.loads(path.read_text()) for path in paths]
    merged = reports[0]
    for bench in merged["benchmarks"]:
        same = [other for report in reports for other in report["benchmarks"] if other["fullname"] == bench["fullname"]]
        values = [other["stats"]["median"] for other in same]
        bench["stats"]["median"] = statistics.median(values)
        bench["extra_info"]["process_medians"] = values
        bench["extra_info"]["median_us"] = {name: statistics.median(other["extra_info"]["median_us"][name]
                                                                    for other in same)
                                            for name in bench["extra_info"]["median_us"]}
        bench["extra_info"]["load_average"] = max(other["extra_info"]["load_average"] for other in same)
    output.write_text(json.dumps(merged, indent=2) + "\n")


def summary(path: Path) -> list[str]:
    """One line per ratio: median (and the processes' range), goal, met."""
    report = json.loads(path.read_text())
    lines = []
    for bench in sorted(report["benchmarks"], key=lambda b: b["name"]):
        extra, value = bench["extra_info"], bench["stats"]["median"]
        goal = extra.get("goal")
        spread = extra.get("process_medians", [value])
        verdict = "" if goal is None else f"  goal <= {goal:.3g}: {'met' if value <= goal else 'NOT MET'}"
        lines.append(f"{bench['param'] or bench['name']:45s} {value:8.3f}  ({min(spread):.3f}-{max(spread):.3f})"
                     f"{verdict}")
    return lines


def main(argv: list[str] | None = None) -> int:
    arguments = list(sys.argv[1:] if argv is None else argv)
    processes = 3
    if "--processes" in arguments:
        at = arguments.index("--processes")
        processes = int(arguments[at + 1])
        del arguments[at:at + 2]
    paths, status = [], 0
    for k in range(processes):
        path = RESULTS / f"process{k}.json"
        path.unlink(missing_ok=True)  # only this run's processes are merged
        status |= run(arguments, path, *(["--benchmark-autosave"] if k == 0 else []))
        if path.is_file():
            paths.append(path)
    if paths:
        merge(paths, LAST)
        print(f"\nmedian over {len(paths)} processes of the per-round ratios' medians (ours / floor; range):")
        print("\n".join(summary(LAST)))
        print(f"\nwrote {LAST.relative_to(ROOT)}; `make bench-page` refreshes docs/performance.md")
    return status


if __name__ == "__main__":
    sys.exit(main())
