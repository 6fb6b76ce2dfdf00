"""``make bench-check``: fail (exit 1) when a ratio's median grew by more than 25 % over the baseline.

The baseline, ``benchmarks/baseline.json``, is a ``make bench`` result (its
"times" are the per-round ratios, see :mod:`interleave`; each median that of
3 processes, see :mod:`run`).  The check measures the same way, in 3
processes, with pytest-benchmark's ``--benchmark-compare`` printing each
process's comparison with the baseline, and fails a ratio whose merged median
exceeds the baseline's by more than :data:`TOLERANCE`.  Ratios that fail are
measured again (twice at most), and the gate fails only if every attempt does:
a real slow-down persists, a burst of load on a shared machine does not.

Usage::

    python benchmarks/check.py                    # measure now and compare
    python benchmarks/check.py --update-baseline  # measure (as make bench) and save as the new baseline
    python benchmarks/check.py -k fd_over_aba     # further arguments go to pytest (also --processes N)
    KRANG_BENCH_SLOWDOWN=mass_matrix=3 python benchmarks/check.py   # must fail
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import run

BASELINE = HERE / "baseline.json"
TOLERANCE = 0.25
RETRIES = 2


def failing(baseline: Path, current: Path, tolerance: float = TOLERANCE) -> list[str]:
    """Names (pytest ``fullname``) of the benchmarks whose median grew by more than
    ``tolerance`` over ``baseline``: the ones a retry measures again."""
    before = {bench["fullname"]: bench["stats"]["median"] for bench in json.loads(baseline.read_text())["benchmarks"]}
    after = {bench["fullname"]: bench["stats"]["median"] for bench in json.loads(current.read_text())["benchmarks"]}
    return sorted(name for name, value in after.items() if name in before and value > before[name] * (1 + tolerance))


def gate(
    baseline: Path, measure: Callable[[list[str] | None], int], results: Path = run.LAST, retries: int = RETRIES
) -> int:
    """0 if no ratio regressed, 1 if some did in every attempt, 2 if the benchmarks did not run.

    ``measure(tests)`` measures all ratios (``tests`` None) or those pytest node ids and
    writes the merged result to ``results``.
    """
    if measure(None) != 0 or not results.is_file():
        return 2
    names = failing(baseline, results)
    for attempt in range(retries):
        if not names:
            break
        print(
            f"\nre-measuring {len(names)} regressed ratio(s) (attempt {attempt + 2} of {retries + 1}): {names}",
            flush=True,
        )
        if measure(names) != 0 or not results.is_file():
            return 2
        names = failing(baseline, results)
    for name in names:
        print(f"REGRESSED: {name}")
    return 1 if names else 0


def write_baseline(results: Path, baseline: Path) -> None:
    """``results`` (a pytest-benchmark JSON file) as the baseline, without the per-round
    values (the comparison reads the statistics only)."""
    report = json.loads(results.read_text())
    for bench in report["benchmarks"]:
        bench["stats"].pop("data", None)
    baseline.write_text(json.dumps(report, indent=2) + "\n")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", type=Path, default=BASELINE)
    parser.add_argument("--update-baseline", action="store_true", help="measure and save as the baseline")
    args, rest = parser.parse_known_args(argv)  # the rest goes to pytest (e.g. -k fd_over_aba)
    processes, pytest_args = run.processes_option(rest)
    if args.update_baseline:  # the median of make bench's processes, not one process's luck
        status = run.measure(pytest_args, processes)
        if status == 0:
            write_baseline(run.LAST, args.baseline)
            print("\n".join(run.summary(run.LAST)))
            print(f"wrote {args.baseline}")
        return status

    def measure(tests: list[str] | None) -> int:
        return run.measure(pytest_args, processes, tests=tests, extra=(f"--benchmark-compare={args.baseline}",))

    verdict = gate(args.baseline, measure)
    print(
        {
            0: f"OK: no ratio grew by more than {TOLERANCE:.0%}",
            1: "FAIL: see the regressions above",
            2: "FAIL: the benchmarks did not run",
        }[verdict]
    )
    return verdict


if __name__ == "__main__":
    sys.exit(main())
