"""Per-step cost of ``simulate`` against its floor, in one process, interleaved.

Workload (README setup): Krang balancing at ``home`` with ``BalanceController``
at 2 ms, RK4 at 1 ms.  Floor: 4 ``pin.aba`` on the speed model and one
``pin.integrate`` on the full model per step, in a Python loop, every call at a
new state.  Prints the median of the per-round ratios.

Run: ``python benchmarks/simulation_step.py [rounds]``.
"""

from __future__ import annotations

import statistics
import sys
import time

import numpy as np
import pinocchio as pin

import krang
from krang_dyn.control.balance import BalanceController
from krang_dyn.simulation import simulate

STEPS = 1000


def floor_per_step(robot, states) -> float:
    speed = robot.speed_model
    model, data, full = speed.model, speed.model.createData(), robot.model
    tau = np.zeros(robot.n_speeds)
    start = time.perf_counter()
    for q_speed, u, q, v in states:
        for _ in range(4):
            pin.aba(model, data, q_speed, u, tau)
        pin.integrate(full, q, v)
    return (time.perf_counter() - start) / len(states)


def simulate_per_step(robot, controller, q0) -> float:
    result = simulate(robot, q0, duration=STEPS * 1e-3, dt=1e-3, controller=controller, control_period=2e-3,
                      progress=False)
    assert result.ok, result.explain()
    return result.wall_time / STEPS


def main(rounds: int = 5) -> None:
    robot = krang.load()
    controller = BalanceController(robot, krang.POSES["home"])
    eq = controller.equilibrium
    q0 = robot.configuration({**eq.coordinates, "q_imu": eq.pitch + 0.02})
    rng = np.random.default_rng(0)
    speed = robot.speed_model
    states = []
    for _ in range(STEPS):
        q = robot.configuration({**eq.coordinates, "q_imu": eq.pitch + rng.uniform(-0.1, 0.1)})
        q_speed = np.zeros(speed.model.nq)
        q_speed[2:] = q[speed.tree_q]
        u = 0.1 * rng.standard_normal(robot.n_speeds)
        states.append((q_speed, u, q, 1e-3 * robot.speed_map @ u))
    ratios, floors, steps = [], [], []
    for _ in range(rounds):
        floor = floor_per_step(robot, states)
        step = simulate_per_step(robot, controller, q0)
        floors.append(floor)
        steps.append(step)
        ratios.append(step / floor)
    print(f"floor {statistics.median(floors) * 1e6:.1f} us/step, simulate {statistics.median(steps) * 1e6:.1f} "
          f"us/step, ratio {statistics.median(ratios):.2f} (rounds {[round(r, 2) for r in ratios]})")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 5)
