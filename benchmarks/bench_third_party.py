"""TIAGo's forward dynamics against ``pin.aba`` on its own Pinocchio model, in the same run.

TIAGo (example-robot-data) takes the projection path (its CAD wheels are not
exactly axisymmetric), so this measures what that path costs: ``S^T M S`` and
``S^T h`` and a Cholesky solve, against Pinocchio's ABA on the full planar model
of the same file at the same states.

    python benchmarks/bench_third_party.py          # interleaved rounds, prints the median ratio
    python -m pytest benchmarks/bench_third_party.py -o python_files='bench_*.py'
"""

from __future__ import annotations

import statistics
import sys
import time
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from tests.third_party import ROBOTS  # noqa: E402

import krang_dyn  # noqa: E402


def _setup(name: str = "tiago_no_hand", states: int = 64):
    entry = ROBOTS[name]
    robot = krang_dyn.load_robot(entry.path, entry.wheel_joints, locked_joints=entry.locked_joints)
    rng = np.random.default_rng(0)
    cases = []
    for _ in range(states):
        q = robot.configuration({n: rng.uniform(-1, 1) for n in robot.speed_names[2:]})
        u, tau = rng.standard_normal(robot.n_speeds), rng.standard_normal(robot.n_torques)
        v = robot.speed_map @ u
        tau_full = robot.full_input_matrix @ tau
        cases.append((q, u, tau, v, tau_full))
    return robot, robot.model.createData(), cases


def _ours(robot, cases):
    for q, u, tau, _, _ in cases:
        robot.forward_dynamics(q, u, tau)


def _pinocchio(robot, data, cases):
    for q, _, _, v, tau_full in cases:
        pin.aba(robot.model, data, q, v, tau_full)


@pytest.fixture(scope="module")
def tiago():
    return _setup()


def test_tiago_forward_dynamics(benchmark, tiago):
    robot, _, cases = tiago
    benchmark.group = "TIAGo forward dynamics vs aba"
    benchmark(_ours, robot, cases)


def test_tiago_pin_aba(benchmark, tiago):
    robot, data, cases = tiago
    benchmark.group = "TIAGo forward dynamics vs aba"
    benchmark(_pinocchio, robot, data, cases)


def interleaved_ratio(rounds: int = 200) -> dict[str, float]:
    """Median over interleaved rounds of (ours / pin.aba), each round over 64 new states."""
    robot, data, cases = _setup()
    ratios = []
    for _ in range(rounds):
        start = time.perf_counter()
        _ours(robot, cases)
        middle = time.perf_counter()
        _pinocchio(robot, data, cases)
        end = time.perf_counter()
        ratios.append((middle - start) / (end - middle))
    return {"tiago_fd_over_aba": statistics.median(ratios), "evaluation": robot.evaluation,
            "n_speeds": robot.n_speeds, "nv": robot.model.nv}


if __name__ == "__main__":
    print(interleaved_ratio())
