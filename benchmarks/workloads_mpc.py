"""The MPC's gated ratios, beside :mod:`workloads`': they need the ``ocp`` extra (Crocoddyl).

The step: :meth:`krang_dyn.ocp.MPC.solve` of Krang at home, horizon 1 s in 50 knots, one
box-FDDP iteration warm-started from the previous step's solution shifted by one period, at
the states of a recorded push recovery (every call the next state, 20 ms later).  Two planning
models: Krang with its arms locked (``light``, the model of ``docs/mpc-push-recovery.md``) and
the whole Krang (``full``, 19 speeds).  Its floor: ``forward_dynamics_derivatives`` of the whole
Krang at the benchmarks' seeded states (:func:`workloads.pool`).  The knot: ``calc`` +
``calcDiff`` of Crocoddyl's Euler step of the MPC's model against ``forward_dynamics_derivatives``
of the planning model at the same states, every call at a point the knot model does not
remember (in the MPC step its ``calc`` finds most warm-start points evaluated by the previous
solve's rollout: that saving is the step's, not the knot's).

Each is registered in :data:`workloads.RATIOS` by :func:`ratios` with ``extra="ocp"``: without
Crocoddyl the benchmark skips, saying which extra to install, and ``make bench-check`` says that
it did not gate them.  This module imports Crocoddyl and :mod:`workloads` inside its functions only.
"""

from __future__ import annotations

import functools
from collections.abc import Callable

import numpy as np

Workloads = dict[str, Callable[[], object]]

LIMITS_WHEEL = 40.0
"""Wheel torque limit [N m] of the recorded run and of the box (the comparison's)."""
RECORDED = 1.2
"""Duration [s] of the recorded push recovery: 61 states, 20 ms apart."""
TORQUE_VARIANTS = 40
"""Torque offsets per recorded state in the knot's workload: more points than a knot model remembers
(:data:`krang_dyn.ocp.mpc.MEMO_SIZE`), so that every ``calc`` evaluates a new point."""


@functools.cache
def _recorded():
    """``(robot, limits, [(t, q, u), ...])``: Krang, its torque limits and its state every 20 ms of
    a run with a 150 N push on the torso, recorded with its own MPC (light model)."""
    import krang
    from krang.push_comparison import planning_model
    from krang_dyn import find_equilibrium, simulate
    from krang_dyn.ocp import MPC
    from krang_dyn.sweep.disturbances import Push

    robot = krang.load()
    limits = np.full(robot.n_torques, 150.0)
    limits[list(robot.layout.wheel_torques)] = LIMITS_WHEEL
    home = krang.POSES["home"]
    recorder = MPC(robot, home, torque_limits=limits, model=planning_model())
    result = simulate(
        robot,
        find_equilibrium(robot, home).q,
        duration=RECORDED,
        controller=recorder,
        control_period=2e-3,
        wrenches={"torso": Push(150.0, 0.0, 0.1, 0.2)},
        torque_limits=limits,
        progress=False,
    )
    states = [(float(t), q, u) for t, q, u in zip(result.t[::20], result.q[::20], result.u[::20], strict=True)]
    return robot, limits, states


def _planning(name: str):
    """The planning model ``name``: ``"light"`` (arms locked) or ``"full"`` (None: the robot itself)."""
    from krang.push_comparison import planning_model

    return {"light": planning_model, "full": lambda: None}[name]()


def _step(name: str) -> Callable[[], None]:
    """One MPC step with planning model ``name``, each call at the next recorded state (in turn)."""
    import krang
    from krang_dyn.ocp import MPC

    robot, limits, states = _recorded()
    mpc = MPC(
        robot,
        krang.POSES["home"],
        horizon=1.0,
        knots=50,
        period=0.02,
        torque_limits=limits,
        model=_planning(name),
        iterations=1,
    )
    clock = [0.0]
    position = [-1]

    def step() -> None:
        position[0] = (position[0] + 1) % len(states)
        _, q, u = states[position[0]]
        clock[0] += 0.02
        mpc.solve(clock[0], q, u)

    step()  # the first solve starts from the equilibrium's plan
    return step


def _derivatives_floor() -> Callable[[], object]:
    """The step's floor: ``forward_dynamics_derivatives`` of the whole Krang at the seeded states."""
    from workloads import pool

    from krang_dyn import forward_dynamics_derivatives

    p = pool("krang")
    return lambda: forward_dynamics_derivatives(p.robot, p.q(), p.u(), p.tau())


def _knot(name: str) -> tuple[Callable[[], None], Callable[[], object]]:
    """One knot's ``calc`` + ``calcDiff`` and its planning model's ``forward_dynamics_derivatives``,
    both at the recorded states, each with :data:`TORQUE_VARIANTS` torques, in turn."""
    import krang
    from krang_dyn import forward_dynamics_derivatives
    from krang_dyn.ocp import MPC
    from krang_dyn.ocp.mpc import MEMO_SIZE

    robot, limits, states = _recorded()
    mpc = MPC(robot, krang.POSES["home"], torque_limits=limits, model=_planning(name))
    knot = mpc.problem.runningModels[0]
    data = knot.createData()
    planned = mpc.model
    points = [
        (mpc.state(q, u), mpc._map.q(q), u[mpc._map.speeds], mpc.equilibrium.torques + 0.1 * k + 1e-3 * j)
        for j in range(TORQUE_VARIANTS)
        for k, (_, q, u) in enumerate(states)
    ]
    if len(points) <= MEMO_SIZE:
        raise RuntimeError(f"the knot's workload has {len(points)} points, not more than MEMO_SIZE = {MEMO_SIZE}")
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


def mpc_step(name: str) -> tuple[Workloads, Workloads]:
    """One MPC step (planning model ``name``) vs one ``forward_dynamics_derivatives`` of the whole Krang."""
    return {f"MPC step ({name})": _step(name)}, {"forward_dynamics_derivatives": _derivatives_floor()}


def mpc_knot(name: str) -> tuple[Workloads, Workloads]:
    """One knot's ``calc`` + ``calcDiff`` vs its planning model's ``forward_dynamics_derivatives``."""
    calc_and_diff, derivatives = _knot(name)
    return {f"knot calc+calcDiff ({name})": calc_and_diff}, {f"forward_dynamics_derivatives ({name})": derivatives}


def ratios() -> dict:
    """The MPC's entries of :data:`workloads.RATIOS`."""
    from workloads import Ratio

    steps = round(RECORDED / 0.02) + 1
    # Rounds: two passes over the recorded states, whose steps differ in cost (a push, then the recovery).
    return {
        f"mpc_step_{name}_over_derivatives": Ratio(
            functools.partial(mpc_step, name),
            f"MPC step (Krang, {label}, horizon 1 s in 50 knots, one warm-started box-FDDP iteration, at a "
            "recorded push recovery's states) / forward_dynamics_derivatives of the whole Krang "
            "(goal: <= 20 ms absolute, see the times)",
            rounds=2 * steps,
            extra="ocp",
        )
        for name, label in (("light", "arms locked"), ("full", "whole"))
    } | {
        f"mpc_knot_{name}_over_derivatives": Ratio(
            functools.partial(mpc_knot, name),
            f"one knot's calc + calcDiff (Crocoddyl Euler step, {label}) / forward_dynamics_derivatives of "
            "its planning model, at new points",
            1.5,
            rounds=200,
            extra="ocp",
        )
        for name, label in (("light", "arms locked"), ("full", "whole Krang"))
    }
