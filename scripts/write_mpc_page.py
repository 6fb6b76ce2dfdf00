"""Write docs/mpc-push-recovery.md, its plot and table: the MPC against the balance controller on saturating motors.

Usage: ``python scripts/write_mpc_page.py [--work output/mpc-docs] [--workers 2]``

Runs the grid of :func:`krang.push_comparison.push_grid` (both controllers, pushes of growing
force at a fixed duration) through the sweep module into ``--work`` (resuming whatever is
there), then writes ``docs/mpc/results.parquet``, ``docs/mpc/push-recovery.png`` and
``docs/mpc-push-recovery.md``; every figure on the page is computed here from the table.
"""

from __future__ import annotations

import argparse
import shutil
from pathlib import Path

import numpy as np
import pandas as pd

from krang.push_comparison import (
    BALANCE,
    CONTROLLERS,
    DEFAULTS,
    FALL_ANGLE,
    MPC,
    MPC_HORIZON,
    MPC_KNOTS,
    MPC_PERIOD,
    SETTLED,
    UNITS,
    largest_recovered,
    push_comparison,
    push_grid,
)
from krang_dyn.analysis.ground_reactions import DEFAULT_FRICTION
from krang_dyn.sweep.runner import run_sweep

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
FORCES = np.arange(120.0, 281.0, 10.0)
"""The push forces of the grid [N], at the default duration."""
DURATION = 3.0
"""Simulated seconds per run."""


def _markdown_table(frame: pd.DataFrame) -> str:
    header = "| " + " | ".join(str(c) for c in frame.columns) + " |"
    rule = "|" + "|".join("---" for _ in frame.columns) + "|"
    rows = ["| " + " | ".join(str(v) for v in row) + " |" for row in frame.itertuples(index=False)]
    return "\n".join([header, rule, *rows])


def summary(table: pd.DataFrame) -> pd.DataFrame:
    """One row per controller: the largest recovered push, its impulse, and against the balance controller."""
    largest = largest_recovered(table)
    duration = float(table["push_duration"].iloc[0])
    rows = []
    for kind in (BALANCE, MPC):
        runs = table[table["controller"] == kind].sort_values("push_force")
        first_failed = runs.loc[~runs["recovered"].astype(bool), "push_force"]
        force = largest[kind]
        rows.append(
            (
                CONTROLLERS[kind],
                f"{force:.0f}",
                f"{force * duration:.0f}",
                f"{first_failed.min():.0f}" if len(first_failed) else "none failed",
                f"{force / largest[BALANCE]:.2f}",
            )
        )
    return pd.DataFrame(
        rows,
        columns=[
            "controller",
            "largest recovered push [N]",
            "its impulse [N s]",
            "smallest push not recovered [N]",
            "impulse / BalanceController's",
        ],
    )


def runs_table(table: pd.DataFrame) -> pd.DataFrame:
    """Every run: push, impulse and outcome per controller, side by side."""
    duration = float(table["push_duration"].iloc[0])
    rows = []
    for force, runs in table.groupby("push_force"):
        row = [f"{force:.0f}", f"{force * duration:.0f}"]
        for kind in (BALANCE, MPC):
            run = runs[runs["controller"] == kind].iloc[0]
            if run["recovered"]:
                row.append(f"recovered, peak {run['peak_pitch']:.3f} rad")
            else:
                why = [cause for cause in ("fallen", "lift_off", "slip", "diverged") if run[cause]]
                row.append("not recovered (" + (", ".join(why) or "a stopping event") + ")")
        rows.append(row)
    return pd.DataFrame(rows, columns=["push [N]", "impulse [N s]", CONTROLLERS[BALANCE], CONTROLLERS[MPC]])


def plot(table: pd.DataFrame, path: Path) -> Path:
    """Peak pitch against the push's impulse, each controller; hollow markers: not recovered."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    duration = float(table["push_duration"].iloc[0])
    largest = largest_recovered(table)
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for kind, colour in ((BALANCE, "tab:blue"), (MPC, "tab:orange")):
        runs = table[table["controller"] == kind].sort_values("push_force")
        impulse = runs["push_force"] * duration
        ok = runs["recovered"].astype(bool)
        # a run the watchdog stopped has no peak: drawn at the fall angle
        peak = runs["peak_pitch"].fillna(FALL_ANGLE)
        ax.plot(impulse[ok], peak[ok], "o-", color=colour, label=f"{CONTROLLERS[kind]}: recovered")
        ax.plot(impulse[~ok], peak[~ok], "o", mfc="none", color=colour, label=f"{CONTROLLERS[kind]}: not recovered")
        ax.axvline(largest[kind] * duration, color=colour, ls=":", lw=1)
    ax.set(
        xlabel=f"push impulse [N s] (force x {duration:g} s on the torso)",
        ylabel=f"peak pitch excursion [rad] (fallen: at {FALL_ANGLE:g})",
        title="Push recovery on saturating motors, Krang at home",
    )
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def page(table: pd.DataFrame, workers: int, span: float) -> str:
    largest = largest_recovered(table)
    gain = largest[MPC] / largest[BALANCE] - 1
    failed = table.loc[(table["controller"] == BALANCE) & ~table["recovered"].astype(bool), "push_force"]
    bound = largest[MPC] / failed.min() - 1 if len(failed) else float("nan")
    fixed = ", ".join(f"`{k}` {DEFAULTS[k]:g} {UNITS[k]}" for k in DEFAULTS if k not in ("controller", "push_force"))
    lines = [
        "# Push recovery on saturating motors: MPC against the balance controller",
        "",
        "<!-- Written by scripts/write_mpc_page.py from docs/mpc/results.parquet; do not edit. -->",
        "",
        "Krang balances at the home pose and a horizontal push lands on its torso, forward; its motors",
        f"saturate at {DEFAULTS['wheel_torque_limit']:g} N m (each wheel) and {DEFAULTS['joint_torque_limit']:g} N m",
        "(every other motor): `simulate(..., torque_limits=...)`, the plant gets each command clipped.",
        "Krang's URDF gives no effort limits (the published ones are placeholders), so these limits are",
        "the comparison's parameters, not Krang's data. The same pushes, the same plant, two controllers:",
        "",
        "- `BalanceController`: the wheel-state LQR (designed for its 2 ms period) and the joints' PD with",
        "  gravity compensation; it does not know the limits, the plant clips its commands;",
        (
            f"- `krang_dyn.ocp.MPC`: {MPC_KNOTS} knots over {MPC_HORIZON:g} s of the exact rolling dynamics, "
            f"re-solved every {MPC_PERIOD * 1e3:g} ms"
        ),
        "  from the measured state by one warm-started box-FDDP iteration within the limits, the discrete",
        "  LQR's cost-to-go as terminal cost, its Riccati feedback applied every 2 ms between solves; it",
        "  plans on Krang with the arms locked at the pose (their motors hold them by PD).",
        "",
        (
            f"A run is *recovered* when the pitch never left its balancing value by more than {FALL_ANGLE} rad, "
            f"no wheel lost the ground or slipped (friction {DEFAULT_FRICTION}), no joint reached a limit, and the "
            f"pitch was back within {SETTLED} rad before the end ({DURATION:g} s simulated)."
        ),
        f"Fixed: {fixed}.",
        "",
        "## Largest recovered push",
        "",
        "The largest push below which every run recovered:",
        "",
        _markdown_table(summary(table)),
        "",
        f"The MPC recovers pushes {gain:.0%} larger (impulse, at the same duration) than the balance controller;",
        (
            f"at the grid's resolution, at least {bound:.0%} larger (its largest recovered push against the "
            "balance controller's smallest failure)."
        ),
        "",
        "![peak pitch against impulse](mpc/push-recovery.png)",
        "",
        "## Every run",
        "",
        _markdown_table(runs_table(table)),
        "",
        "Reproduce: `python scripts/write_mpc_page.py` (the grid `krang.push_comparison.push_grid` through",
        "`krang_dyn.run_sweep`; the table, one row per run with every parameter, is",
        (
            f"`docs/mpc/results.parquet`). {workers} worker processes on a local Dask cluster; first to last "
            f"shard stored: {span:.0f} s on a machine shared with other jobs (not a speed figure: "
            "the `mpc_step_*` ratios of `make bench`, `benchmarks/workloads_mpc.py`, measure one MPC step)."
        ),
        "",
    ]
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--work", default=str(ROOT / "output" / "mpc-docs"))
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    table = run_sweep(push_comparison(DURATION), push_grid(FORCES), args.work, n_workers=args.workers, progress=True)
    times = sorted(path.stat().st_mtime for path in (Path(args.work) / "shards").glob("*.parquet"))
    out = DOCS / "mpc"
    out.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(Path(args.work) / "results.parquet", out / "results.parquet")
    plot(table, out / "push-recovery.png")
    (DOCS / "mpc-push-recovery.md").write_text(page(table, args.workers, times[-1] - times[0]))
    print(f"wrote {DOCS / 'mpc-push-recovery.md'} and {out}")


if __name__ == "__main__":
    main()
