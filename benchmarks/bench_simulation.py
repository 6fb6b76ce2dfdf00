"""pytest-benchmark: 10 s of simulated time at 1 kHz (RK4) with the wheel-state LQR balancing Krang.

Alone: ``python -m pytest benchmarks/bench_simulation.py -o python_files='bench_*.py'``.
One round: the run is long enough (seconds) that repeating it adds little.
"""

from __future__ import annotations

import krang
from krang_dyn.control.balance import BalanceController
from krang_dyn.sim.simulation import simulate


def test_simulate_10s_with_lqr(benchmark) -> None:
    benchmark.group = "simulation"
    robot = krang.load()
    controller = BalanceController(robot, krang.POSES["home"])
    q0 = controller.equilibrium.q

    def run():
        return simulate(robot, q0, duration=10.0, dt=1e-3, controller=controller, control_period=1e-3,
                        progress=False)

    result = benchmark.pedantic(run, rounds=1, iterations=1)
    benchmark.extra_info["simulated_s"] = float(result.t[-1])
    benchmark.extra_info["wall_s"] = result.wall_time
    assert abs(result.coordinate("q_imu")[-1] - controller.equilibrium.pitch) < 1e-3
