"""One MPC step against one ``forward_dynamics_derivatives`` call, interleaved.

Usage: ``python benchmarks/bench_mpc.py [--rounds 20]`` (a script, not a gated ratio: it
reports, it asserts nothing).

The step: :meth:`krang_dyn.ocp.MPC.solve` of Krang at home, horizon 1 s in 50 knots, one
box-FDDP iteration warm-started from the previous step's solution shifted by one period, at
the states of a recorded push recovery (every call the next state, 20 ms later).  Two planning
models: Krang with its arms locked (``light``, the model of ``docs/mpc-push-recovery.md``) and
the whole Krang (``full``, 19 speeds).  The floor: ``forward_dynamics_derivatives`` of the whole
Krang at the benchmarks' seeded states (:func:`workloads.pool`).  Also one knot (``calc`` +
``calcDiff`` of Crocoddyl's Euler step of the MPC's model) against ``forward_dynamics_derivatives``
of the planning model at the same states, every call at a point the knot model does not
remember (in the MPC step its ``calc`` finds most warm-start points evaluated by the previous
solve's rollout: that saving is the step's, not the knot's).  Each round times a batch of
both, one right after the other (:class:`interleave.Runner`); the ratio's median over the
rounds and each call's median absolute time are written to ``benchmarks/mpc_last.json``, with
the load average before and after (the machine's cores are shared).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
from pathlib import Path

import numpy as np
from interleave import Runner
from workloads import pool

import krang
from krang.push_comparison import planning_model
from krang_dyn import find_equilibrium, forward_dynamics_derivatives, simulate
from krang_dyn.ocp import MPC
from krang_dyn.ocp.mpc import MEMO_SIZE
from krang_dyn.sweep.disturbances import Push

OUT = Path(__file__).resolve().parent / "mpc_last.json"
HOME = krang.POSES["home"]
LIMITS_WHEEL = 40.0
"""Wheel torque limit [N m] of the recorded run and of the box (the comparison's)."""


def _states(robot, limits, duration: float = 1.2) -> list[tuple[float, np.ndarray, np.ndarray]]:
    """``(t, q, u)`` every 20 ms of a run with a 150 N push (recorded with its own MPC)."""
    recorder = MPC(robot, HOME, torque_limits=limits, model=planning_model())
    result = simulate(
        robot,
        find_equilibrium(robot, HOME).q,
        duration=duration,
        controller=recorder,
        control_period=2e-3,
        wrenches={"torso": Push(150.0, 0.0, 0.1, 0.2)},
        torque_limits=limits,
        progress=False,
    )
    return [(float(t), q, u) for t, q, u in zip(result.t[::20], result.q[::20], result.u[::20], strict=True)]


def _step(robot, limits, model, states):
    mpc = MPC(robot, HOME, horizon=1.0, knots=50, period=0.02, torque_limits=limits, model=model, iterations=1)
    clock = [0.0]
    position = [-1]

    def step() -> None:
        position[0] = (position[0] + 1) % len(states)
        _, q, u = states[position[0]]
        clock[0] += 0.02
        mpc.solve(clock[0], q, u)

    step()  # the first solve starts from the equilibrium's plan
    return step


TORQUE_VARIANTS = 40
"""Torque offsets per recorded state in the knot's workload: more points than a knot model remembers
(:data:`krang_dyn.ocp.mpc.MEMO_SIZE`), so that every ``calc`` evaluates a new point."""


def _knot(robot, limits, model, states):
    """One knot's ``calc`` + ``calcDiff`` and the planning model's derivatives, at the run's states in turn.

    Every call at a point the knot has not seen lately: the run's states, each with
    :data:`TORQUE_VARIANTS` torques, in turn.
    """
    mpc = MPC(robot, HOME, torque_limits=limits, model=model)
    knot = mpc.problem.runningModels[0]
    data = knot.createData()
    planned = mpc.model
    points = [
        (mpc.state(q, u), mpc._map.q(q), u[mpc._map.speeds], mpc.equilibrium.torques + 0.1 * k + 1e-3 * j)
        for j in range(TORQUE_VARIANTS)
        for k, (_, q, u) in enumerate(states)
    ]
    assert len(points) > MEMO_SIZE
    position = [-1, -1]

    def calc_and_diff() -> None:
        position[0] = (position[0] + 1) % len(points)
        x, _, _, tau = points[position[0]]
        knot.calc(data, x, tau)
        knot.calcDiff(data, x, tau)

    def derivatives() -> None:
        position[1] = (position[1] + 1) % len(points)
        _, q, u, tau = points[position[1]]
        forward_dynamics_derivatives(planned, q, u, tau)

    return calc_and_diff, derivatives


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=20)
    args = parser.parse_args()
    load_before = os.getloadavg()
    robot = krang.load()
    limits = np.full(robot.n_torques, 150.0)
    limits[list(robot.layout.wheel_torques)] = LIMITS_WHEEL
    states = _states(robot, limits)
    p = pool("krang")

    def derivatives() -> None:
        forward_dynamics_derivatives(p.robot, p.q(), p.u(), p.tau())

    report: dict[str, object] = {}
    for name, model in (("light", planning_model()), ("full", None)):
        runner = Runner({f"mpc_step_{name}": _step(robot, limits, model, states)}, {"derivatives": derivatives})
        ratios = [runner.round() for _ in range(args.rounds)]
        times = runner.median_times_us()
        report[name] = {
            "ratio_median": float(np.median(ratios)),
            "ratio_range": [float(np.min(ratios)), float(np.max(ratios))],
            "mpc_step_ms": times[f"mpc_step_{name}"] / 1e3,
            "derivatives_us": times["derivatives"],
            "rounds": args.rounds,
        }
        print(
            f"{name}: one MPC step = {report[name]['ratio_median']:.0f} x forward_dynamics_derivatives "
            f"(rounds {min(ratios):.0f}-{max(ratios):.0f}); {report[name]['mpc_step_ms']:.1f} ms against "
            f"{times['derivatives']:.0f} us"
        )
    for name, model in (("light", planning_model()), ("full", None)):
        calc_and_diff, derivatives_there = _knot(robot, limits, model, states)
        runner = Runner({f"knot_{name}": calc_and_diff}, {f"derivatives_{name}": derivatives_there})
        ratios = [runner.round() for _ in range(args.rounds)]
        times = runner.median_times_us()
        report[f"knot_{name}"] = {
            "ratio_median": float(np.median(ratios)),
            "knot_us": times[f"knot_{name}"],
            "derivatives_us": times[f"derivatives_{name}"],
        }
        print(
            f"{name}: one knot's calc + calcDiff = {np.median(ratios):.2f} x its model's "
            f"forward_dynamics_derivatives ({times[f'knot_{name}']:.0f} us against {times[f'derivatives_{name}']:.0f} us)"
        )
    report["load_average"] = {"before": load_before, "after": os.getloadavg()}
    report["cpu_count"] = os.cpu_count()
    report["machine"] = platform.machine()
    report["omp_openblas_threads"] = os.environ.get("OPENBLAS_NUM_THREADS")
    OUT.write_text(json.dumps(report, indent=2) + "\n")
    print(f"load average {load_before} -> {report['load_average']['after']}; wrote {OUT}")


if __name__ == "__main__":
    main()
