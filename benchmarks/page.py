"""``make bench-page``: ``docs/performance.md`` and its size plot from the last ``make bench`` run.

Reads ``benchmarks/.results/last.json`` (pytest-benchmark's JSON: per test
the per-round ratios as "times", and in ``extra_info`` the goal and the median
time per call of every workload), writes the page and
``docs/performance-size.png`` (time per call against the number of bodies).

Usage: ``python benchmarks/page.py [--results PATH] [--output PATH]``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))

import run

PAGE = ROOT / "docs" / "performance.md"
PLOT_NAME = "performance-size.png"


def _verdict(value: float, goal: float | None) -> str:
    return "" if goal is None else ("yes" if value <= goal else "**no**")


def _spread(extra: dict, value: float) -> str:
    """The per-process medians' range, e.g. ``1.21-1.37``."""
    medians = extra.get("process_medians", [value])
    return f"{min(medians):.3f}-{max(medians):.3f}"


def _microseconds(times: dict[str, float], names: list[str], per_call: int) -> str:
    return " + ".join(f"{times[name] / per_call:.2f}" for name in names if name in times)


def ratio_table(benchmarks: list[dict]) -> list[str]:
    """The gated ratios (not the size ones): median, goal, met, the times per call behind them."""
    lines = [
        "| ratio | ours / floor | median | processes | goal | met | ours [us] | floor [us] |",
        "|---|---|---:|---:|---:|---|---:|---:|",
    ]
    for bench in benchmarks:
        extra, value = bench["extra_info"], bench["stats"]["median"]
        if extra.get("robot"):
            continue
        goal, times, per_call = extra.get("goal"), extra["median_us"], extra["per_call"]
        goal_text = "" if goal is None else f"<= {goal:.3g}"
        lines.append(
            f"| `{bench['param']}` | {extra['description']} | {value:.3f} | {_spread(extra, value)} | {goal_text} | "
            f"{_verdict(value, goal)} | {_microseconds(times, extra['numerator'], per_call[0])} | "
            f"{_microseconds(times, extra['denominator'], per_call[1])} |"
        )
    return lines


def size_rows(benchmarks: list[dict]) -> dict[str, dict]:
    """Per robot (smallest first): bodies, speeds and ``{workload: us per call}``, ``{ratio kind: median}``."""
    rows: dict[str, dict] = {}
    for bench in benchmarks:
        extra = bench["extra_info"]
        if not extra.get("robot"):
            continue
        row = rows.setdefault(
            extra["robot"], {"bodies": extra["bodies"], "n_speeds": extra["n_speeds"], "times": {}, "ratios": {}}
        )
        row["times"].update(extra["median_us"])
        row["ratios"][bench["param"].split("[")[0].removeprefix("size_")] = bench["stats"]["median"]
    return dict(sorted(rows.items(), key=lambda item: item[1]["bodies"]))


SIZE_COLUMNS = (
    ("forward_dynamics", "pin.aba"),
    ("mass_matrix+nonlinear_effects", "crba+nonLinearEffects"),
    ("forward_dynamics_derivatives", "pin.computeABADerivatives"),
)


def size_table(rows: dict[str, dict]) -> list[str]:
    header = (
        "| robot | bodies | speeds | "
        + " | ".join(f"`{ours}` [us] (`{floor}`) | ratio" for ours, floor in SIZE_COLUMNS)
        + " |"
    )
    lines = [header, "|---|---:|---:|" + "---:|---:|" * len(SIZE_COLUMNS)]
    kinds = ("fd_over_aba", "mass_nonlinear", "derivatives")
    for name, row in rows.items():
        cells = []
        for (ours, floor), kind in zip(SIZE_COLUMNS, kinds):
            times = row["times"]
            cells.append(
                f"{times.get(ours, float('nan')):.1f} ({times.get(floor, float('nan')):.1f}) | "
                f"{row['ratios'].get(kind, float('nan')):.2f}"
            )
        lines.append(f"| {name} | {row['bodies']} | {row['n_speeds']} | " + " | ".join(cells) + " |")
    return lines


def size_plot(rows: dict[str, dict], path: Path) -> None:
    """Time per call against the number of bodies, ours (solid) and Pinocchio's floor (dashed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    bodies = [row["bodies"] for row in rows.values()]
    # The derivatives' outputs grow with the square of the speeds: their own panel.
    figure, panels = plt.subplots(1, 2, figsize=(10, 4.2))
    for axes, columns in ((panels[0], SIZE_COLUMNS[:2]), (panels[1], SIZE_COLUMNS[2:])):
        for (ours, floor), color in zip(columns, ("C0", "C1")):
            axes.plot(bodies, [row["times"].get(ours) for row in rows.values()], "o-", color=color, label=ours)
            axes.plot(bodies, [row["times"].get(floor) for row in rows.values()], "s--", color=color, label=floor)
        for name, row in rows.items():
            axes.annotate(
                name,
                (row["bodies"], 0),
                textcoords="offset points",
                xytext=(0, 4),
                ha="center",
                fontsize=8,
                xycoords=("data", "axes fraction"),
            )
        axes.set_xlabel("bodies (joints of the full model)")
        axes.set_ylabel("time per call [us] (median of interleaved rounds)")
        axes.set_xlim(left=0)
        axes.set_ylim(bottom=0)
        axes.grid(alpha=0.3)
        axes.legend(fontsize=8)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)


def _load_range(benchmarks: list[dict]) -> str:
    loads = [bench["extra_info"]["load_average"] for bench in benchmarks if "load_average" in bench["extra_info"]]
    return f"{min(loads):.1f}-{max(loads):.1f}" if loads else "not recorded"


def write_page(results: Path, page: Path) -> None:
    report = json.loads(results.read_text())
    benchmarks = sorted(report["benchmarks"], key=lambda b: b["name"])
    machine, commit = report["machine_info"], report.get("commit_info") or {}
    rows = size_rows(benchmarks)
    plot = page.parent / PLOT_NAME
    if rows:
        size_plot(rows, plot)
    text = [
        "# Performance",
        "",
        "Written by `make bench-page` from the last `make bench` run (`benchmarks/`); do not edit by hand.",
        f"Measured {report['datetime'][:16].replace('T', ' ')} UTC on {machine.get('machine')} "
        f"({machine.get('cpu', {}).get('brand_raw', 'unknown CPU')}), Python {machine.get('python_version')}, "
        f"commit {str(commit.get('id', 'unknown'))[:10]}; one-minute load average during the run "
        f"{_load_range(benchmarks)} (a machine shared with other jobs).",
        "",
        "Each ratio is one pytest-benchmark test whose rounds are interleaved: a round times a batch of "
        "our call and a batch of its Pinocchio floor right after one another (shuffled order), every call "
        "at a new one of 64 seeded states, and records ours / floor; a process's value is the median over "
        "its rounds.  Load cancels within a process but not between processes (ours is Python-heavy, the "
        "floor C++), so `make bench` runs every ratio in several processes: the median column is the "
        "median of the processes' values, the processes column their range, and the times per call are "
        "medians too.  `make bench-check` fails when a median grows by more than 25 % over "
        "`benchmarks/baseline.json` (pytest-benchmark's `--benchmark-compare-fail=median:25%`).",
        "",
        "## Ratios",
        "",
        *ratio_table(benchmarks),
        "",
        "## What the public methods pay above the floor",
        "",
        "`core_over_pin` prices `robot.core`, the unchecked core that the simulator, the controllers and "
        "the derivatives call, against the same floors: on the speed model its ABA and CRBA run in "
        "Pinocchio's WORLD convention and it pays for the copy of the tree's joint entries of `q` into the "
        "speed model's configuration and for the turning term written into its gravity; its "
        "`forward_dynamics` (the simulator's call) does that setting-up in C.  The public "
        "`forward_dynamics`, `mass_matrix`, `nonlinear_effects`, `gravity` and `ee_jacobian` first offer "
        "their arguments to the compiled edge (`krang_dyn/model/_edge.c`), which tests type, dtype, shape, "
        "finiteness and the normalization of `q`, forms `B tau` and makes the core's Pinocchio call itself: "
        "those ratios are the speed model's own cost against the full model's, plus well under a "
        "microsecond.  The Coriolis matrix and the derivatives test their arguments there and compute in "
        "Python (a projection with `S`; the turning-term correction).  A batch runs Pinocchio's "
        "`abaInParallel`, whose ABA has no WORLD convention; `batch1000_over_parallel_aba` prices what the "
        "batch adds to that call (checks, layout, `B tau`).",
        "",
        "## Cost against model size",
        "",
        "Krang and synthetic wheeled trees (two arms of 3, 12 and 30 links, generated as URDFs and loaded "
        "with `krang_dyn.load_robot`); times per call, ours with the floor in parentheses.",
        "",
        *size_table(rows),
        "",
        f"![time per call against the number of bodies]({PLOT_NAME})",
        "",
    ]
    page.write_text("\n".join(text))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--results", type=Path, default=run.LAST)
    parser.add_argument("--output", type=Path, default=PAGE)
    args = parser.parse_args(argv)
    if not args.results.is_file():
        print(f"no {args.results}: run `make bench` first", file=sys.stderr)
        return 2
    write_page(args.results, args.output)
    print(f"wrote {args.output} and {args.output.parent / PLOT_NAME}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
