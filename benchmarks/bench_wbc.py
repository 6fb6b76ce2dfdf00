"""One whole-body controller tick (task assembly and QP) against ``robot.forward_dynamics``.

Goal: a tick <= 50 forward dynamics, so that the controller can run at 1 kHz from
Python.  The states are those of a simulated reach (the left hand to 0.35 m
forward and 0.25 m up, 0.3 s in, so the QP is warm-started from the previous
tick as in a run); each round times every state once with the controller and
once with the forward dynamics, interleaved, and the ratio is the median over
rounds of the per-round ratio (load on a shared machine cancels in it).

Self-contained (not yet one of ``workloads.RATIOS``, so ``make bench`` does not gate it):
``python benchmarks/bench_wbc.py [--rounds N]`` prints the ratio and the times.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import krang
from krang_dyn.sim.simulation import simulate
from krang_dyn.wbc import WholeBodyController

GOAL = 50.0


def states(count: int = 100):
    """``(robot, controller, [(t, q, u)])``: ``count`` consecutive states of a reach."""
    robot = krang.load()
    controller = WholeBodyController(robot, posture=krang.POSES["home"])
    q0 = controller.equilibrium.q
    target = robot.frame_placement(q0, "left_ee").translation + np.array([0.35, 0.0, 0.25])
    controller.reach("left_ee", target, duration=2.0)
    result = simulate(robot, q0, duration=0.3 + count * 1e-3, controller=controller, progress=False)
    start = len(result.t) - count
    samples = [(float(result.t[i]), result.q[i].copy(), result.u[i].copy()) for i in range(start, len(result.t))]
    return robot, controller, samples


def measure(rounds: int = 30, count: int = 100) -> dict[str, float]:
    """Median per-round ratio (tick / forward dynamics) and the median times [microseconds]."""
    robot, controller, samples = states(count)
    tau = [controller(t, q, u) for t, q, u in samples]  # warm up on the same states
    ratios, ticks, dynamics = [], [], []
    for _ in range(rounds):
        start = time.perf_counter()
        for t, q, u in samples:
            controller(t, q, u)
        tick = (time.perf_counter() - start) / count
        start = time.perf_counter()
        for (_, q, u), torques in zip(samples, tau, strict=True):
            robot.forward_dynamics(q, u, torques)
        forward = (time.perf_counter() - start) / count
        ratios.append(tick / forward)
        ticks.append(tick)
        dynamics.append(forward)
    return {"ratio": float(np.median(ratios)), "tick_us": 1e6 * float(np.median(ticks)),
            "forward_dynamics_us": 1e6 * float(np.median(dynamics)), "goal": GOAL}


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=30)
    args = parser.parse_args()
    figures = measure(args.rounds)
    verdict = "meets" if figures["ratio"] <= GOAL else "misses"
    print(f"whole-body tick / forward_dynamics = {figures['ratio']:.1f} ({verdict} the goal <= {GOAL:g}); "
          f"tick {figures['tick_us']:.0f} us, forward dynamics {figures['forward_dynamics_us']:.1f} us")
