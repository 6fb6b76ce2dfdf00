"""``make bench-check``: fail (exit 1) when a ratio's median grew by more than 25 % over the baseline.

The baseline, ``benchmarks/baseline.json``, is a ``make bench`` result (its
"times" are the per-round ratios, see :mod:`interleave`; each median that of
3 processes, see :mod:`run`).  The check measures the same way, in 3
processes, with pytest-benchmark's ``--benchmark-compare`` printing each
process's comparison with the baseline, and fails a ratio whose merged median
exceeds the baseline's by more than :data:`TOLERANCE`.  Ratios that fail are
measured again (twice at most), and the gate fails only if every attempt does:
a real slow-down persists, a burst of load on a shared machine does not.  A full
check (no pytest selection) also fails when a ratio of the baseline has no result:
one that went unmeasured would go ungated.  The exception is a ratio whose
optional extra is not installed (:attr:`workloads.Ratio.extra`, e.g. the MPC's
``ocp``): its benchmark skips, and the check names it as not gated and why.

Usage::

    python benchmarks/check.py                    # measure now and compare
    python benchmarks/check.py --update-baseline  # measure (as make bench) and save as the new baseline
    python benchmarks/check.py --update-baseline -k mpc_   # re-measure some: their entries replaced, the rest kept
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


def missing(baseline: Path, current: Path, expected: set[str]) -> list[str]:
    """Names of the benchmarks in ``expected`` that ``baseline`` has and ``current`` lacks."""
    before = {bench["fullname"] for bench in json.loads(baseline.read_text())["benchmarks"]}
    after = {bench["fullname"] for bench in json.loads(current.read_text())["benchmarks"]}
    return sorted((before & expected) - after)


def expected_names(baseline: Path) -> set[str]:
    """The baseline's benchmarks that a full check must measure: all but those whose ratio's
    extra is not installed here (each printed, with the extra that would gate it)."""
    import workloads

    expected = set()
    for bench in json.loads(baseline.read_text())["benchmarks"]:
        ratio = workloads.RATIOS.get(bench.get("param") or "")
        why = workloads.extra_missing(ratio) if ratio is not None else ""
        if why:
            print(f"NOT GATED: {bench['param']} {why}")
        else:
            expected.add(bench["fullname"])
    return expected


def gate(
    baseline: Path,
    measure: Callable[[list[str] | None], int],
    results: Path = run.LAST,
    retries: int = RETRIES,
    expected: set[str] | None = None,
) -> int:
    """0 if no ratio regressed, 1 if some did in every attempt (or one of ``expected`` has no
    result), 2 if the benchmarks did not run.

    ``measure(tests)`` measures all ratios (``tests`` None) or those pytest node ids and
    writes the merged result to ``results``.  ``expected``: the baseline's benchmarks that must
    have a result (None: no such check, e.g. under a ``-k`` selection).
    """
    if measure(None) != 0 or not results.is_file():
        return 2
    absent = missing(baseline, results, expected) if expected is not None else []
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
    for name in absent:
        print(f"MISSING (in the baseline, not measured): {name}")
    return 1 if names or absent else 0


def write_baseline(results: Path, baseline: Path, replace_only: bool = False) -> None:
    """``results`` (a pytest-benchmark JSON file) as the baseline, without the per-round
    values (the comparison reads the statistics only).

    ``replace_only``: keep the baseline's other entries (and its machine and commit
    information) and replace or add only the benchmarks ``results`` has (a ``-k`` selection).
    """
    report = json.loads(results.read_text())
    for bench in report["benchmarks"]:
        bench["stats"].pop("data", None)
    if replace_only and baseline.is_file():
        kept = json.loads(baseline.read_text())
        new = {bench["fullname"]: bench for bench in report["benchmarks"]}
        entries = [new.pop(bench["fullname"], bench) for bench in kept["benchmarks"]]
        kept["benchmarks"] = entries + list(new.values())
        report = kept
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
            write_baseline(run.LAST, args.baseline, replace_only=bool(pytest_args))
            print("\n".join(run.summary(run.LAST)))
            print(f"wrote {args.baseline}")
        return status

    def measure(tests: list[str] | None) -> int:
        return run.measure(pytest_args, processes, tests=tests, extra=(f"--benchmark-compare={args.baseline}",))

    verdict = gate(args.baseline, measure, expected=None if pytest_args else expected_names(args.baseline))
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
