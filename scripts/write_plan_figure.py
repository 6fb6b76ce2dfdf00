"""Write docs/trajectory-optimization/<scenario>.png: a scenario's plan against its replay on the plant.

Usage: ``python scripts/write_plan_figure.py [--scenario drive] [--short]``

Runs the scenario of :mod:`krang.plan_scenarios` (the 2 m drive: minutes of solving), then draws
:func:`krang.plan_scenarios.trajectory_figure` of its outcome (the plan's knots and the simulated
plant's samples) into the page's image folder, and prints the scenario's verdict.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from krang import plan_scenarios

ROOT = Path(__file__).resolve().parents[1]
IMAGES = ROOT / "docs" / "trajectory-optimization"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", choices=plan_scenarios.SCENARIOS, default="drive")
    parser.add_argument("--short", action="store_true", help="the scenario's shorter motion")
    args = parser.parse_args(argv)
    outcome = plan_scenarios.RUNNERS[args.scenario](args.short)
    path = plan_scenarios.save_figure(plan_scenarios.trajectory_figure(outcome), IMAGES / f"{args.scenario}.png")
    print(outcome.verdict)
    print(f"wrote {path}")
    return 0 if outcome.passed else 1


if __name__ == "__main__":
    raise SystemExit(main())
