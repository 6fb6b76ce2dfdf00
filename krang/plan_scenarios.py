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
  :data:`CROUCH` down and back up (:func:`crouch_profile`, asked at every knot; the heading
  held); goals: the root's final height within
  :data:`HEIGHT_TOLERANCE` of the start, its lowest within the same of the crouch, the base
  within :data:`POSITION_TOLERANCE` of the goal, no event.

The replay is the plan's horizon (the final figures are at its last knot).  The figures also say
how long the solve took (``solve_time`` [s], ``iterations``) and how far the plant strayed from the plan
(``tracking_error``: the base position's largest distance from the plan's at the knots [m]).

:func:`write_outputs` writes, beside the simulated run, the plan (``plan-knots.npz``,
:meth:`krang_dyn.ocp.Plan.save_npz`) and two figures of the plan against the plant:
``planned-vs-simulated.png`` (:func:`trajectory_figure`: the base position, heading, pitch and
the scenario's own measure) and ``torques-planned-vs-applied.png`` (:func:`torque_figure`).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

import krang
from krang.wbc_scenarios import Outcome, frame_position
from krang_dyn import SimulationResult, WheeledRobot, find_equilibrium, ocp
from krang_dyn.errors import InvalidInputError
from krang_dyn.files import atomic_write, write_text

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


PLANNED_FILES = ("planned-vs-simulated.png", "torques-planned-vs-applied.png", "plan-knots.npz")
"""What :func:`write_outputs` adds to the simulated run's files: the two figures and the plan."""


@dataclass
class Measure:
    """What a scenario is about, for the figures: ``value(q)`` of shape ``(N, len(components))``.

    Attributes:
        label: the axis label, unit included.  components: a name per column.
        value: from configurations, shape ``(N, nq)`` (by forward kinematics, on the plan's
            knots and on the plant's samples alike).
    """

    label: str
    components: tuple[str, ...]
    value: Callable[[np.ndarray], np.ndarray]


@dataclass
class PlanOutcome(Outcome):
    """A scenario's :class:`~krang.wbc_scenarios.Outcome` with its plan (and its measure, if any)."""

    plan: ocp.Plan | None = field(default=None, repr=False)
    measure: Measure | None = field(default=None, repr=False)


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


def drive(short: bool = False) -> PlanOutcome:
    """The ``drive`` scenario (see the module); ``short``: half the distance in three quarters of the time."""
    robot = krang.load()
    q0 = find_equilibrium(robot, krang.POSES["home"]).q
    distance = DRIVE_DISTANCE / 2 if short else DRIVE_DISTANCE
    problem = ocp.Problem(robot, q0, horizon=0.75 * DRIVE_HORIZON if short else DRIVE_HORIZON, dt=KNOT)
    problem.drive_to(x=distance, y=0.0, heading=0.0)
    plan = problem.solve(max_iterations=200, progress=True)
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
    return PlanOutcome("drive", passed, verdict, figures, {}, {"plan": (robot, result)}, plan=plan)


def reach(short: bool = False) -> PlanOutcome:
    """The ``reach`` scenario (see the module)."""
    robot = krang.load()
    q0 = find_equilibrium(robot, krang.POSES["home"]).q
    hand = frame_position(robot, q0[None], "left_ee")[0]
    axle = robot.coordinate(q0, "x0")
    target = np.array([axle + REACH_AHEAD, hand[1], REACH_HEIGHT])
    problem = ocp.Problem(robot, q0, horizon=REACH_HORIZON, dt=KNOT, integrator="euler")
    problem.reach("left_ee", target)
    plan = problem.solve(max_iterations=200, progress=True)
    result = plan.replay(dt=DT)
    final = frame_position(robot, result.q[-1:], "left_ee")[0]
    figures = {"hand_error": float(np.linalg.norm(final - target)), **_common(robot, plan, result)}
    passed = bool(figures["hand_error"] <= HAND_TOLERANCE and result.ok)
    verdict = (
        f"reach {REACH_AHEAD} m ahead at {REACH_HEIGHT} m: {'PASS' if passed else 'FAIL'}, hand "
        f"{figures['hand_error'] * 100:.2f} cm off, solved in {plan.solve_time:.1f} s ({plan.iterations} iterations"
        f"{'' if plan.converged else ', not converged'})" + ("" if result.ok else f"; {result.explain()}")
    )
    measure = Measure("left_ee position [m]", ("x", "y", "z"), lambda q: frame_position(robot, q, "left_ee"))
    return PlanOutcome("reach", passed, verdict, figures, {}, {"plan": (robot, result)}, plan=plan, measure=measure)


def crouch_profile(t: float, horizon: float) -> float:
    """How far below its start the root is asked to be at time ``t`` [s]: :data:`CROUCH` at mid-horizon.

    A raised cosine, ``CROUCH (1 - cos(2 pi t / horizon)) / 2`` [m]: at rest in height at both ends.
    """
    return CROUCH * 0.5 * (1.0 - float(np.cos(2.0 * np.pi * t / horizon)))


def upkie_crouch(short: bool = False) -> PlanOutcome:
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
    # The heading held (left free, the plan drifted 3e-4 rad in yaw and its legs out of mirror symmetry), and
    # the height asked at every knot along crouch_profile (one goal at mid-horizon made a torque pulse there
    # that slipped the replay's wheels).
    heading = robot.coordinate(q0, robot.heading_coordinate)
    problem.drive_to(x=x0 + distance, y=robot.coordinate(q0, robot.position_coordinates[1]), heading=heading)
    for k in range(1, problem.knots + 1):
        problem.base_height(start_height - crouch_profile(k * problem.dt, horizon), at=k * problem.dt)
    plan = problem.solve(max_iterations=200, progress=True)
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
    measure = Measure("root height [m]", ("z",), lambda q: upkie_scenarios.root_height(robot, q)[:, None])
    return PlanOutcome(
        "upkie-crouch", passed, verdict, figures, {}, {"plan": (robot, result)}, plan=plan, measure=measure
    )


RUNNERS: dict[str, Callable[[bool], PlanOutcome]] = {"drive": drive, "reach": reach, "upkie-crouch": upkie_crouch}


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")  # files only
    import matplotlib.pyplot as plt

    return plt


def trajectory_figure(outcome: PlanOutcome) -> Any:
    """The plan's knots against the plant's samples over time: a matplotlib figure.

    Panels: the base's world position ``(x, y)`` [m], its heading [rad], the pitch [rad] (on a
    balancing robot), then the outcome's :class:`Measure` (the hand's position for ``reach``,
    the root's height for ``upkie-crouch``).  Planned curves are dashed with a marker at each
    knot, simulated ones solid; each line's ``gid`` is ``"planned:<name>"`` or
    ``"simulated:<name>"``, ``<name>`` a coordinate of the robot or ``<measure label>:<component>``.
    """
    plan, (robot, result) = outcome.plan, next(iter(outcome.runs.values()))
    if plan is None:
        raise InvalidInputError("outcome", "a scenario's outcome with its plan", f"{outcome.name!r} without one")
    plt = _pyplot()
    planned = robot.coordinate_series(plan.q)
    simulated = robot.coordinate_series(result.q)
    groups: list[tuple[str, list[tuple[str, np.ndarray, np.ndarray]]]] = []

    def coordinates(names: tuple[str, ...]) -> list[tuple[str, np.ndarray, np.ndarray]]:
        columns = [robot.coordinate_names.index(n) for n in names]
        return [(n, planned[:, c], simulated[:, c]) for n, c in zip(names, columns, strict=True)]

    groups.append(("base position [m]", coordinates(tuple(robot.position_coordinates))))
    groups.append(("heading [rad]", coordinates((robot.heading_coordinate,))))
    if robot.layout.pitch is not None:
        groups.append(("pitch [rad]", coordinates((robot.pitch_coordinate,))))
    if outcome.measure is not None:
        m = outcome.measure
        on_plan, on_plant = m.value(plan.q), m.value(result.q)
        groups.append(
            (m.label, [(f"{m.label}:{c}", on_plan[:, i], on_plant[:, i]) for i, c in enumerate(m.components)])
        )
    fig, axes = plt.subplots(len(groups), 1, figsize=(8, 2.1 * len(groups) + 0.6), sharex=True, squeeze=False)
    for ax, (label, lines) in zip(axes[:, 0], groups, strict=True):
        for index, (name, on_plan, on_plant) in enumerate(lines):
            color = f"C{index}"
            short = name.rsplit(":", 1)[-1]
            ax.plot(result.t, on_plant, color=color, lw=1.2, label=f"{short} simulated", gid=f"simulated:{name}")
            ax.plot(
                plan.t, on_plan, "o--", color=color, ms=2.5, lw=0.8, label=f"{short} planned", gid=f"planned:{name}"
            )
        ax.set_ylabel(label)
        ax.legend(fontsize=7, ncol=2 * len(lines) if len(lines) > 1 else 2, loc="best")
    axes[-1, 0].set_xlabel("t [s]")
    fig.suptitle(f"{outcome.name}: planned (knots, dashed) and simulated (plant, solid)", fontsize=10)
    fig.tight_layout()
    return fig


def torque_figure(outcome: PlanOutcome) -> Any:
    """The plan's feedforward torques (held over each interval) against those the plant got: a figure.

    One panel per torque [N m]; line ``gid``s ``"planned:<torque name>"`` (a step through the
    knots, the last value repeated at the end) and ``"applied:<torque name>"`` (feedforward and
    Riccati feedback, each simulator sample).
    """
    plan, (robot, result) = outcome.plan, next(iter(outcome.runs.values()))
    if plan is None:
        raise InvalidInputError("outcome", "a scenario's outcome with its plan", f"{outcome.name!r} without one")
    plt = _pyplot()
    names = robot.torque_names
    columns = min(4, len(names))
    rows = -(-len(names) // columns)
    fig, axes = plt.subplots(rows, columns, figsize=(3 * columns, 1.7 * rows + 0.6), sharex=True, squeeze=False)
    steps = np.vstack([plan.tau, plan.tau[-1:]])
    for i, ax in enumerate(axes.ravel()):
        if i >= len(names):
            ax.set_visible(False)
            continue
        ax.plot(result.t, result.tau[:, i], color="C0", lw=0.9, label="applied", gid=f"applied:{names[i]}")
        ax.plot(
            plan.t,
            steps[:, i],
            "--",
            color="C1",
            lw=0.9,
            drawstyle="steps-post",
            label="planned",
            gid=f"planned:{names[i]}",
        )
        ax.set_title(names[i], fontsize=8)
        ax.tick_params(labelsize=7)
    axes[0, 0].legend(fontsize=7)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]", fontsize=8)
    fig.suptitle(f"{outcome.name}: torques [N m], planned feedforward and applied on the plant", fontsize=10)
    fig.tight_layout()
    return fig


def save_figure(fig: Any, path: str | Path) -> Path:
    """Write ``fig`` to ``path`` (PNG, atomically), close it and return ``path``."""
    plt = _pyplot()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_write(path) as stream:
        fig.savefig(stream, dpi=100, format="png")
    plt.close(fig)
    return path


def write_outputs(outcome: PlanOutcome, folder: str | Path, html: bool = True) -> list[Path]:
    """The plant's run (``plan.npz``, plots, ``playback.html``), the plan and its figures, ``summary.json``.

    Beside :func:`krang.wbc_scenarios.write_outputs`'s files: :data:`PLANNED_FILES` (the figures
    of :func:`trajectory_figure` and :func:`torque_figure`, the plan's arrays).
    """
    from krang.wbc_scenarios import write_outputs as write_run

    folder = Path(folder)
    paths = write_run(outcome, folder, html=html)
    if outcome.plan is not None:
        figure_name, torques_name, knots_name = PLANNED_FILES
        paths.append(save_figure(trajectory_figure(outcome), folder / figure_name))
        paths.append(save_figure(torque_figure(outcome), folder / torques_name))
        paths.append(outcome.plan.save_npz(folder / knots_name))
    summary = {"scenario": outcome.name, "passed": outcome.passed, "verdict": outcome.verdict, **outcome.figures}
    write_text(folder / "summary.json", json.dumps(summary, indent=2))
    return paths
