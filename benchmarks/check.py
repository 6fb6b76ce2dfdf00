"""``make bench-check``: fail (exit 1) when a ratio's median grew by more than 25 % over the baseline.

The baseline, ``benchmarks/baseline.json``, is a pytest-benchmark JSON file of
a ``make bench`` run (its "times" are the per-round ratios, see
:mod:`interleave`).  The comparison is pytest-benchmark's own:
``--benchmark-compare=benchmarks/baseline.json --benchmark-compare-fail=median:25%``.
A failing run is repeated (twice at most) for the ratios that failed, and the
gate fails only if every attempt does: a real slow-down persists, a burst of
load on a shared machine does not.

Usage::

    python benchmarks/check.py                    # measure now and compare
    python benchmarks/check.py --update-baseline  # measure (as make bench) and save as the new baseline
    python benchmarks/check.py -k fd_over_aba     # further arguments go to pytest
    KRANG_BENCH_SLOWDOWN=mass_matrix=3 python benchmarks/check.py   # must fail
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import run

BASELINE = HERE / "baseline.json"
FAIL_WHEN = "median:25%"
TOLERANCE = 0.25
RETRIES = 2


def compare_arguments(baseline: Path) -> list[str]:
    """pytest-benchmark's regression check against ``baseline``."""
    return [f"--benchmark-compare={baseline}", f"--benchmark-compare-fail={FAIL_WHEN}"]


def failing(baseline: Path, current: Path, tolerance: float = TOLERANCE) -> list[str]:
    """Names (pytest ``fullname``) of the benchmarks whose median grew by more than
    ``tolerance`` over ``baseline``: the ones a retry measures again."""
    before = {bench["fullname"]: bench["stats"]["median"] for bench in json.loads(baseline.read_text())["benchmarks"]}
    after = {bench["fullname"]: bench["stats"]["median"] for bench in json.loads(current.read_text())["benchmarks"]}
    return sorted(name for name, value in after.items() if name in before and value > before[name] * (1 + tolerance))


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
    args, pytest_args = parser.parse_known_args(argv)  # the rest goes to pytest (e.g. -k fd_over_aba)
    args.pytest_args = pytest_args
    current = run.RESULTS / "check.json"
    if args.update_baseline:  # the median of make bench's processes, not one process's luck
        status = run.main(args.pytest_args)
        if status == 0:
            write_baseline(run.LAST, args.baseline)
            print(f"wrote {args.baseline}")
        return status
    status = run.run(args.pytest_args, current, *compare_arguments(args.baseline))
    for attempt in range(RETRIES):
        if status == 0:
            break
        names = failing(args.baseline, current)
        if not names:  # failed for another reason than a regression: report it as is
            break
        print(f"\nre-measuring {len(names)} regressed ratio(s) (attempt {attempt + 2} of {RETRIES + 1})", flush=True)
        status = run.run(args.pytest_args, current, *compare_arguments(args.baseline), tests=names)
    print("OK: no ratio grew by more than 25 %" if status == 0 else "FAIL: see the regressions above")
    return 0 if status == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
