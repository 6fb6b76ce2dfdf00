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
PROCESSES = 3
"""Processes a ratio is measured in (``--processes``)."""


def pytest_command(paths: list[str], *arguments: str) -> list[str]:
    """The pytest invocation of the benchmarks: our timer, the benchmark files, no test-suite options."""
    return [
        sys.executable,
        "-m",
        "pytest",
        *paths,
        "-q",
        "-p",
        "pytest_benchmark.plugin",
        "-p",
        "no:cacheprovider",
        "-o",
        "python_files=bench_*.py",
        "-o",
        "addopts=",
        "-o",
        "testpaths=",
        f"--benchmark-timer={TIMER}",
        "--benchmark-sort=name",
        "-rs",
        "--benchmark-columns=median,min,max,rounds",
        f"--benchmark-storage=file://{RESULTS}",
        *arguments,
    ]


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


def merge(paths: list[Path], output: Path) -> None:
    """The reports of several processes as one.

    Per benchmark (every one that any process has): the median of the processes'
    medians (``stats.median``), their list (``extra_info["process_medians"]``), the
    median over processes of each workload's time per call (``extra_info["median_us"]``)
    and the highest load average; the other statistics are those of one process.
    """
    import statistics

    reports = [json.loads(path.read_text()) for path in paths]
    merged = dict(reports[0])
    by_name: dict[str, list[dict]] = {}
    for report in reports:
        for bench in report["benchmarks"]:
            by_name.setdefault(bench["fullname"], []).append(bench)
    merged["benchmarks"] = []
    for same in by_name.values():
        bench = json.loads(json.dumps(same[0]))  # a copy to fill in
        values = [other["stats"]["median"] for other in same]
        bench["stats"]["median"] = statistics.median(values)
        extra = bench["extra_info"]
        extra["process_medians"] = values
        if "median_us" in extra:
            extra["median_us"] = {
                name: statistics.median(other["extra_info"]["median_us"][name] for other in same)
                for name in extra["median_us"]
            }
        loads = [other["extra_info"]["load_average"] for other in same if "load_average" in other["extra_info"]]
        if loads:
            extra["load_average"] = max(loads)
        merged["benchmarks"].append(bench)
    output.write_text(json.dumps(merged, indent=2) + "\n")


def measure(
    arguments: list[str],
    processes: int = PROCESSES,
    tests: list[str] | None = None,
    extra_first: tuple[str, ...] = (),
    extra: tuple[str, ...] = (),
) -> int:
    """Run the benchmarks (all, or the pytest node ids ``tests``) in ``processes`` processes
    one after the other and merge them into :data:`LAST`; returns the OR of pytest's exit codes.

    ``extra_first`` goes to the first process only (e.g. ``--benchmark-autosave``), ``extra`` to all.
    """
    paths, status = [], 0
    for k in range(processes):
        path = RESULTS / f"process{k}.json"
        path.unlink(missing_ok=True)  # only this run's processes are merged
        status |= run(arguments, path, *(extra_first if k == 0 else ()), *extra, tests=tests)
        if path.is_file():
            paths.append(path)
    LAST.unlink(missing_ok=True)
    if paths:
        merge(paths, LAST)
    return status


def processes_option(arguments: list[str]) -> tuple[int, list[str]]:
    """``--processes N`` taken out of ``arguments`` (default :data:`PROCESSES`), and the rest."""
    arguments = list(arguments)
    if "--processes" not in arguments:
        return PROCESSES, arguments
    at = arguments.index("--processes")
    count = int(arguments[at + 1])
    if count < 1:
        raise SystemExit(f"--processes: expected an integer >= 1, got {count}")
    return count, arguments[:at] + arguments[at + 2 :]


def summary(path: Path) -> list[str]:
    """One line per ratio: median (and the processes' range), goal, met."""
    report = json.loads(path.read_text())
    lines = []
    for bench in sorted(report["benchmarks"], key=lambda b: b["name"]):
        extra, value = bench["extra_info"], bench["stats"]["median"]
        goal = extra.get("goal")
        spread = extra.get("process_medians", [value])
        verdict = "" if goal is None else f"  goal <= {goal:.3g}: {'met' if value <= goal else 'NOT MET'}"
        lines.append(
            f"{bench['param'] or bench['name']:45s} {value:8.3f}  ({min(spread):.3f}-{max(spread):.3f}){verdict}"
        )
    return lines


def main(argv: list[str] | None = None) -> int:
    processes, arguments = processes_option(sys.argv[1:] if argv is None else argv)
    status = measure(arguments, processes, extra_first=("--benchmark-autosave",))
    if LAST.is_file():
        print(f"\nmedian over {processes} processes of the per-round ratios' medians (ours / floor; range):")
        print("\n".join(summary(LAST)))
        print(f"\nwrote {LAST.relative_to(ROOT)}; `make bench-page` refreshes docs/performance.md")
    return status


if __name__ == "__main__":
    sys.exit(main())
