"""Write docs/sweeps.md, its heatmaps and table from a 200-run push-recovery sweep.

Usage: ``python scripts/write_sweeps_page.py [--work output/sweeps-docs] [--runs 200] [--workers 2]``

Runs the sweep of ``krang-dyn sweep push-recovery`` into ``--work`` (resuming
whatever is there), then writes ``docs/sweeps/results.parquet``, what the run was
(``docs/sweeps/sweep.json``: runs, workers, simulated duration, seconds from the first
to the last shard), the two heatmaps in ``docs/sweeps/`` and ``docs/sweeps.md``; every
figure on the page is computed here from the table.  ``--from-table`` rewrites the page
and heatmaps from the committed table without running the sweep; ``--check`` exits 1 when
the committed page differs from what the committed table gives
(``tests/package/test_generated_pages.py`` checks it).
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from krang.sweeps import (
    DEFAULTS,
    DRIVE_END,
    DRIVE_START,
    FALL_ANGLE,
    SETTLED,
    UNITS,
    default_space,
    plot_heatmaps,
    push_recovery,
)
from krang_dyn.analysis.ground_reactions import DEFAULT_FRICTION
from krang_dyn.sweep.runner import run_sweep

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
PAGE = DOCS / "sweeps.md"
TABLE = DOCS / "sweeps" / "results.parquet"
RUN = DOCS / "sweeps" / "sweep.json"


def _markdown_table(frame: pd.DataFrame) -> str:
    header = "| " + " | ".join(str(c) for c in frame.columns) + " |"
    rule = "|" + "|".join("---" for _ in frame.columns) + "|"
    rows = ["| " + " | ".join(str(v) for v in row) + " |" for row in frame.itertuples(index=False)]
    return "\n".join([header, rule, *rows])


def _space_table(space: dict) -> pd.DataFrame:
    rows = []
    for name in DEFAULTS:
        d = space["distributions"].get(name, DEFAULTS[name])
        if isinstance(d, dict) and "uniform" in d:
            text = "uniform on [{:.4g}, {:.4g})".format(*d["uniform"])
        elif isinstance(d, dict) and "normal" in d:
            text = "normal, mean {:.4g}, std {:.4g}".format(*d["normal"])
        elif isinstance(d, dict):
            text = "one of " + ", ".join(f"{v:g}" for v in d["choice"])
        else:
            text = f"{d:g} (fixed)"
        rows.append((f"`{name}`", UNITS[name], text))
    return pd.DataFrame(rows, columns=["parameter", "unit", "values"])


def page(table: pd.DataFrame, space: dict, span: float, workers: int, duration: float) -> str:
    n = len(table)
    recovered = table["recovered"]
    causes = {cause: int(table[cause].sum()) for cause in ("fallen", "lift_off", "slip", "diverged")}
    by_loop = (
        table.groupby(["control_period", "delay_periods"])
        .agg(runs=("run", "size"), diverged=("diverged", "sum"), recovered=("recovered", "sum"))
        .reset_index()
    )
    by_loop["control_period"] = (1e3 * by_loop["control_period"]).round(1).astype(str) + " ms"
    stable = table[~table["diverged"]]
    force_edges = np.arange(0, 801, 200)
    force_bin = pd.cut(stable["push_force"], force_edges, right=False)
    by_force = (
        stable.groupby(force_bin, observed=False)
        .agg(
            runs=("run", "size"),
            recovered=("recovered", "sum"),
            slip=("slip", "sum"),
            lift_off=("lift_off", "sum"),
            fallen=("fallen", "sum"),
        )
        .reset_index()
        .rename(columns={"push_force": "push force [N]"})
    )
    start_edges = np.linspace(table["push_start"].min(), table["push_start"].max(), 5).round(2)
    start_edges[-1] += 0.01  # the latest push falls in the last bin
    by_start = (
        stable.groupby(pd.cut(stable["push_start"], start_edges, right=False), observed=False)
        .agg(
            runs=("run", "size"),
            recovered=("recovered", "sum"),
            settled=("settling_time", lambda x: int(x.notna().sum())),
        )
        .reset_index()
        .rename(columns={"push_start": "push start [s]"})
    )
    ok = table[recovered]
    example = int(table.index[recovered][0]) if recovered.any() else 0
    lines = [
        "# Robustness sweeps: push recovery on Dask",
        "",
        "<!-- Written by scripts/write_sweeps_page.py from docs/sweeps/results.parquet; do not edit. -->",
        "",
        f"{n} random runs of Krang's push-recovery scenario (`krang.sweeps`, {duration:g} s simulated each): the",
        (
            f"robot balances at the home pose while it drives {DEFAULTS['drive_distance']:g} m forward between "
            f"{DRIVE_START:g} s and {DRIVE_END:g} s, and a {DEFAULTS['push_duration']:g} s"
        ),
        "horizontal push lands on its torso. The simulated robot carries a payload on the torso and a base",
        "centre-of-mass error that its controller (the wheel-state LQR of `BalanceController`, designed on the",
        "nominal model) does not know; the controller sees the state after a delay of whole control periods,",
        "with noise on the pitch and its rate. A run is *recovered* when the pitch never left the plant's",
        (
            f"balancing pitch by more than {FALL_ANGLE} rad, no wheel lost the ground or slipped (friction "
            f"{DEFAULT_FRICTION}),"
        ),
        f"and the pitch was back within {SETTLED} rad of it before the end, for good. The simulator stops a run at",
        "the first event that invalidates its rolling model (lift-off, slip, fall, a joint limit): such a run",
        "is not recovered.",
        "",
        "Reproduce: `krang-dyn sweep push-recovery --runs 200 --output output/sweeps-docs` (this page:",
        f"`python scripts/write_sweeps_page.py`). The space, `krang.sweeps.default_space` (seed {space['seed']}):",
        "",
        _markdown_table(_space_table(space)),
        "",
        "## Outcome",
        "",
        f"- recovered: {int(recovered.sum())} of {n} ({recovered.mean():.0%});",
        (
            f"- failed: fallen {causes['fallen']}, wheel lift-off {causes['lift_off']}, slip {causes['slip']}, "
            f"diverged {causes['diverged']} (a run can show lift-off and slip both);"
        ),
        f"- recovered runs: median settling time {ok['settling_time'].median():.2f} s, median peak pitch "
        f"{ok['peak_pitch'].median():.3f} rad, median actuator energy {ok['energy'].median():.0f} J;"
        if len(ok)
        else "- no run recovered;",
        (
            f"- {workers} worker processes on a local Dask cluster; first to last shard stored: {span:.0f} s "
            "(on a machine shared with other jobs: not a speed figure, `benchmarks/bench_sweep.py` measures that)."
        ),
        "",
        (
            "By control period and sensor delay (*diverged*: the simulator's `diverged` event, or the watchdog "
            "stopping a run at a speed above 50 rad/s):"
        ),
        "",
        _markdown_table(by_loop),
        "",
        "Of the runs whose loop held, by push size:",
        "",
        _markdown_table(by_force),
        "",
        "and by push timing (*settled*: back in the band before the end, whatever else happened; a late push",
        "leaves less of the run to settle in):",
        "",
        _markdown_table(by_start),
        "",
        "## Largest recovered push against the payload",
        "",
        "Each cell: the largest push force among the recovered runs whose payload falls in the cell, and",
        "the number of runs in it (any direction, timing, loop); a random sweep estimates the boundary only",
        "as finely as its runs sample it.",
        "",
        "![largest recovered push](sweeps/push-vs-payload.png)",
        "",
        "## Recovered share over push direction and timing",
        "",
        "Direction 0 is forward (the direction of travel), 90 degrees to the left; the shaded band is the",
        "drive.",
        "",
        "![recovered share](sweeps/direction-timing.png)",
        "",
        "## One row, alone",
        "",
        "Each row holds every parameter and the run's seed; it reruns alone to the same numbers:",
        "",
        f"<!-- slow: {duration:g} simulated seconds -->",
        "```python",
        "import pandas as pd",
        "from krang.sweeps import push_recovery",
        "from krang_dyn import rerun",
        "",
        'table = pd.read_parquet("docs/sweeps/results.parquet")',
        f"print(rerun(push_recovery({duration:g}), table.iloc[{example}].to_dict()))",
        "```",
        "",
    ]
    return "\n".join(lines)


def committed_page() -> str:
    """The page as the committed table and ``sweep.json`` give it now."""
    run = json.loads(RUN.read_text(encoding="utf-8"))
    table = pd.read_parquet(TABLE)
    return page(table, default_space(run["runs"]).describe(), run["span_s"], run["workers"], run["duration"])


def main(argv: list[str] | None = None) -> int:
    """Run the sweep and write the page, or rewrite it from the table (``--from-table``), or ``--check`` it."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--work", default=str(ROOT / "output" / "sweeps-docs"))
    parser.add_argument("--runs", type=int, default=200)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--duration", type=float, default=5.0)
    parser.add_argument("--from-table", action="store_true", help="no sweep: the page from the committed table")
    parser.add_argument("--check", action="store_true", help="exit 1 if the page differs from the table's")
    args = parser.parse_args(argv)
    out = DOCS / "sweeps"
    if args.check:
        if PAGE.read_text(encoding="utf-8") != committed_page():
            print(f"{PAGE} is stale: run python scripts/write_sweeps_page.py --from-table", file=sys.stderr)
            return 1
        return 0
    if not args.from_table:
        space = default_space(args.runs)
        run_sweep(push_recovery(args.duration), space, args.work, n_workers=args.workers, progress=True)
        times = sorted(path.stat().st_mtime for path in (Path(args.work) / "shards").glob("*.parquet"))
        out.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(Path(args.work) / "results.parquet", TABLE)
        run = {"runs": args.runs, "workers": args.workers, "duration": args.duration, "span_s": times[-1] - times[0]}
        RUN.write_text(json.dumps(run, indent=2) + "\n", encoding="utf-8")
    plot_heatmaps(pd.read_parquet(TABLE), out)
    PAGE.write_text(committed_page(), encoding="utf-8")
    print(f"wrote {PAGE} and {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
