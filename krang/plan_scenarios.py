"""Trajectory-optimization scenarios (``krang-dyn plan --scenario drive|reach|upkie-crouch``).

Each scenario states a :class:`krang_dyn.ocp.Problem`, solves it (FDDP), replays the plan on the
plant through :func:`krang_dyn.simulate` (RK4 at :data:`DT`, the plan's feedforward torques and
Riccati feedback every step) and judges the simulated run, never the plan: goal figures come
from Pinocchio's forward kinematics on the simulated configurations.

* ``drive``: Krang at its home pose's equilibrium drives :data:`DRIVE_DISTANCE` forward and
  stops; goals: the base within :data:`POSITION_TOLERANCE` of the goal and the heading within
  :data:`HEADING_TOLERANCE`, no event.
* ``reach``: Krang's left hand to a point :data:`REACH_AHEAD` ahead of the axle at
  :data:`REACH_HEIGHT` (the base must roll, the torso lean); goals: the hand within
  :data:`HAND_TOLERANCE`, no event.  Euler knots (a quarter of RK4's cost: the solve takes
  some 200 iterations); the hold at the end brings the plant to the plan's last knot.
* ``upkie-crouch``: Upkie rolls :data:`UPKIE_DISTANCE` while its root link goes
  :data:`CROUCH` down (at mid-horizon) and back up; goals: the root's final height within
  :data:`HEIGHT_TOLERANCE` of the start, its lowest within the same of the crouch, the base
  within :data:`POSITION_TOLERANCE` of the goal, no event.

The replay is the plan's horizon (the final figures are at its last knot).  The figures also say
how long the solve took (``solve_time`` [s], ``iterations``) and how far the plant strayed from the plan
(``tracking_error``: the base position's largest distance from the plan's at the knots [m]).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np

import krang
from krang.wbc_scenarios import Outcome, frame_position
from krang_dyn import SimulationResult, WheeledRobot, find_equilibrium, ocp
from krang_dyn.files import write_text

SCENARIOS = ("drive", "reach", "upkie-crouch")
DT = 1e-3
"""The plant's step [s]."""
KNOT = 0.02
"""The plan's knot interval [s]."""
DRIVE_DISTANCE = 2.0
DRIVE_HORIZON = 4.0
POSITION_TOLERANCE = 0.02
HEADING_TOLERANCE = 0.01
REACH_AHEAD, REACH_HEIGHT = 0.6, 0.9
REACH_HORIZON = 3.0
HAND_TOLERANCE = 0.01
UPKIE_DISTANCE = 1.0
CROUCH = 0.05
UPKIE_HORIZON = 4.0
UPKIE_KNOT = 0.05
"""Upkie's knots [s]: its derivatives are central differences (some 50 dynamics evaluations a knot)."""
HEIGHT_TOLERANCE = 0.01


def _base_position(robot: WheeledRobot, q: np.ndarray) -> np.ndarray:
    """``(N, 2)``: the root origin's world (x, y) at each row of ``q``."""
    x_name, y_name = robot.position_coordinates
    return np.column_stack([robot.coordinate_series(q)[:, robot.coordinate_names.index(n)] for n in (x_name, y_name)])


def _tracking_error(robot: WheeledRobot, plan: ocp.Plan, result: SimulationResult) -> float:
    simulated = _base_position(robot, result.q)
    at_knots = np.column_stack([np.interp(plan.t, result.t, simulated[:, i]) for i in range(2)])
    return float(np.linalg.norm(at_knots - _base_position(robot, plan.q), axis=1).max())


def _common(robot: WheeledRobot, plan: ocp.Plan, result: SimulationResult) -> dict[str, float]:
    return {
        "solve_time": plan.solve_time,
        "iterations": float(plan.iterations),
        "converged": float(plan.converged),
        "knots": float(len(plan.tau)),
        "tracking_error": _tracking_error(robot, plan, result),
        "events": float(len(result.events)),
        "duration": float(result.t[-1]),
    }


def drive(short: bool = False) -> Outcome:
    """The ``drive`` scenario (see the module); ``short``: half the distance in three quarters of the time."""
    robot = krang.load()
    q0 = find_equilibrium(robot, krang.POSES["home"]).q
    distance = DRIVE_DISTANCE / 2 if short else DRIVE_DISTANCE
    problem = ocp.Problem(robot, q0, horizon=0.75 * DRIVE_HORIZON if short else DRIVE_HORIZON, dt=KNOT)
    problem.drive_to(x=distance, y=0.0, heading=0.0)
    plan = problem.solve(max_iterations=200)
    result = plan.replay(dt=DT)
    base = _base_position(robot, result.q)
    heading = robot.coordinate_series(result.q)[:, robot.coordinate_names.index(robot.heading_coordinate)]
    figures = {
        "position_error": float(np.linalg.norm(base[-1] - (distance, 0.0))),
        "heading_error": float(abs(heading[-1])),
        **_common(robot, plan, result),
    }
    passed = bool(
        figures["position_error"] <= POSITION_TOLERANCE and figures["heading_error"] <= HEADING_TOLERANCE and result.ok
    )
    verdict = (
        f"drive {distance} m: {'PASS' if passed else 'FAIL'}, base {figures['position_error'] * 100:.2f} cm and "
        f"heading {figures['heading_error']:.4f} rad off, solved in {plan.solve_time:.1f} s "
        f"({plan.iterations} iterations{'' if plan.converged else ', not converged'})"
        + ("" if result.ok else f"; {result.explain()}")
    )
    return Outcome("drive", passed, verdict, figures, {}, {"plan": (robot, result)})


def reach(short: bool = False) -> Outcome:
    """The ``reach`` scenario (see the module)."""
    robot = krang.load()
    q0 = find_equilibrium(robot, krang.POSES["home"]).q
    hand = frame_position(robot, q0[None], "left_ee")[0]
    axle = robot.coordinate(q0, "x0")
    target = np.array([axle + REACH_AHEAD, hand[1], REACH_HEIGHT])
    problem = ocp.Problem(robot, q0, horizon=REACH_HORIZON, dt=KNOT, integrator="euler")
    problem.reach("left_ee", target)
    plan = problem.solve(max_iterations=200)
    result = plan.replay(dt=DT)
    final = frame_position(robot, result.q[-1:], "left_ee")[0]
    figures = {"hand_error": float(np.linalg.norm(final - target)), **_common(robot, plan, result)}
    passed = bool(figures["hand_error"] <= HAND_TOLERANCE and result.ok)
    verdict = (
        f"reach {REACH_AHEAD} m ahead at {REACH_HEIGHT} m: {'PASS' if passed else 'FAIL'}, hand "
        f"{figures['hand_error'] * 100:.2f} cm off, solved in {plan.solve_time:.1f} s ({plan.iterations} iterations"
        f"{'' if plan.converged else ', not converged'})" + ("" if result.ok else f"; {result.explain()}")
    )
    return Outcome("reach", passed, verdict, figures, {}, {"plan": (robot, result)})


def upkie_crouch(short: bool = False) -> Outcome:
    """The ``upkie-crouch`` scenario (see the module).

    Raises:
        MissingExtraError: ``upkie_description`` is not installed.
    """
    from krang import upkie_scenarios

    robot = upkie_scenarios.load()
    q0 = find_equilibrium(robot, upkie_scenarios.POSTURE).q
    start_height = float(upkie_scenarios.root_height(robot, q0[None])[0])
    x0 = robot.coordinate(q0, robot.position_coordinates[0])
    horizon = UPKIE_HORIZON / 2 if short else UPKIE_HORIZON
    distance = UPKIE_DISTANCE / 2 if short else UPKIE_DISTANCE
    problem = ocp.Problem(robot, q0, horizon=horizon, dt=UPKIE_KNOT, integrator="euler")
    problem.drive_to(x=x0 + distance, y=robot.coordinate(q0, robot.position_coordinates[1]), heading=None)
    problem.base_height(start_height - CROUCH, at=horizon / 2)
    problem.base_height(start_height)
    plan = problem.solve(max_iterations=200)
    result = plan.replay(dt=DT)
    height = upkie_scenarios.root_height(robot, result.q)
    end = _base_position(robot, result.q[-1:])[0]
    figures = {
        "final_height_error": float(abs(height[-1] - start_height)),
        "crouch_error": float(abs(height.min() - (start_height - CROUCH))),
        "position_error": float(abs(end[0] - (x0 + distance))),
        **_common(robot, plan, result),
    }
    passed = bool(
        figures["final_height_error"] <= HEIGHT_TOLERANCE
        and figures["crouch_error"] <= HEIGHT_TOLERANCE
        and figures["position_error"] <= POSITION_TOLERANCE
        and result.ok
    )
    verdict = (
        f"upkie-crouch {distance} m, {CROUCH * 100:.0f} cm down and up: {'PASS' if passed else 'FAIL'}, height "
        f"{figures['final_height_error'] * 100:.2f} cm off at the end, lowest {figures['crouch_error'] * 100:.2f} cm "
        f"off the crouch, base {figures['position_error'] * 100:.2f} cm off, solved in {plan.solve_time:.1f} s"
        + ("" if result.ok else f"; {result.explain()}")
    )
    return Outcome("upkie-crouch", passed, verdict, figures, {}, {"plan": (robot, result)})


RUNNERS: dict[str, Callable[[bool], Outcome]] = {"drive": drive, "reach": reach, "upkie-crouch": upkie_crouch}


def write_outputs(outcome: Outcome, folder: str | Path, html: bool = True) -> list[Path]:
    """The plant's run (``plan.npz``, plots, ``playback.html``) and ``summary.json`` in ``folder``."""
    from krang.wbc_scenarios import write_outputs as write_run

    paths = write_run(outcome, folder, html=html)
    summary = {"scenario": outcome.name, "passed": outcome.passed, "verdict": outcome.verdict, **outcome.figures}
    write_text(Path(folder) / "summary.json", json.dumps(summary, indent=2))
    return paths
