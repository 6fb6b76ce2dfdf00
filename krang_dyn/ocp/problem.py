"""``Problem``: a motion of a rolling robot over a horizon, solved by Crocoddyl; ``Plan``: what came out.

A :class:`Problem` starts from rest (or ``u0``) at ``q0`` and holds, on every knot, the posture
and speeds of ``q0`` (:func:`~krang_dyn.ocp.costs.state_regularization`, light), torques near
those that hold ``q0`` (Crocoddyl's ``ResidualModelControl``, light) and the joints inside their
limits (:func:`~krang_dyn.ocp.costs.joint_limits`, a barrier :data:`LIMIT_MARGIN` inside); the
terminal knot asks for rest.  The goals are added by name:

* :meth:`Problem.drive_to`: the base's final world position and heading
  (:class:`~krang_dyn.ocp.costs.BasePose`);
* :meth:`Problem.reach`: a frame's world position at the end or at a time
  (:class:`~krang_dyn.ocp.costs.FrameTranslation`);
* :meth:`Problem.base_height`: the root link's height at the end or at a time (a wheel-legged
  robot's crouch), the root joint's frame under :class:`~krang_dyn.ocp.costs.FrameTranslation`.

:meth:`Problem.ground_margins` asks, on every running knot, for each wheel's normal force above a
floor and its force inside a friction cone: penalties under FDDP, inequality constraints under
CSQP (:class:`~krang_dyn.ocp.constraints.GroundConstraints`), stacked there with the torque
limits' rows (:class:`~krang_dyn.ocp.constraints.TorqueLimits`).

:meth:`Problem.solve` builds Crocoddyl's shooting problem (semi-implicit Euler knots of
:class:`~krang_dyn.ocp.action.DifferentialActionModelRolling`) and runs ``SolverFDDP``
(``SolverBoxFDDP`` with torque limits) or mim-solvers' ``SolverCSQP`` (``solver="csqp"``),
warm-started at rest with the holding torques.  The :class:`Plan` keeps the knots, the feedforward
torques and the Riccati gains; :meth:`Plan.replay` runs them on the plant through
:func:`krang_dyn.simulate`, with the feedback law ``tau = tau_k - K_k diff(x_ref(t), x)`` (the
reference interpolated along the chart between knots), then holds the last knot (on a balancing
robot with a :class:`~krang_dyn.BalanceController` about it), and returns the
:class:`~krang_dyn.SimulationResult`.
"""

from __future__ import annotations

import os
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import crocoddyl
import mim_solvers
import numpy as np
from tqdm import tqdm

from krang_dyn import checks
from krang_dyn.analysis.equilibrium import holding_torques
from krang_dyn.control.balance import BalanceController, Reference
from krang_dyn.errors import InvalidInputError, RollingContactError
from krang_dyn.files import atomic_write
from krang_dyn.model.robot import WheeledRobot
from krang_dyn.ocp.action import DifferentialActionModelRolling
from krang_dyn.ocp.constraints import ConstraintStack, GroundConstraints, KnotConstraints, TorqueLimits
from krang_dyn.ocp.costs import (
    BasePose,
    FrameTranslation,
    GroundMargins,
    RollingTerm,
    joint_limits,
    state_regularization,
)
from krang_dyn.ocp.dynamics import RollingDynamics
from krang_dyn.ocp.state import RollingState
from krang_dyn.sim.result import SimulationResult, result_path
from krang_dyn.sim.simulate import simulate

POSTURE_WEIGHT = 1.0
"""Running weight of each actuated joint's angle from ``q0`` [1 / rad^2]."""
PITCH_WEIGHT = 1.0
"""Running weight of the passive pitch from ``q0``'s [1 / rad^2]."""
SPEED_WEIGHT = 0.1
"""Running weight of every speed [s^2 / rad^2 or s^2 / m^2]."""
TORQUE_WEIGHT = 1e-3
"""Running weight of the torques' departure from the holding torques [1 / (N m)^2]."""
REST_WEIGHT = 100.0
"""Weight of every speed over the last :data:`SETTLE_TIME` and at the end: the motion ends at rest,
several knots in a row, so with no acceleration either (balanced)."""
SETTLE_TIME = 0.2
"""How long before the end the speeds are held at rest [s]."""
GOAL_WEIGHT = 1e4
"""Weight of a goal's every entry [1 / m^2 or 1 / rad^2]."""
LIMIT_WEIGHT = 1e5
"""Weight of a joint's excursion past its limit less :data:`LIMIT_MARGIN` [1 / rad^2]."""
LIMIT_MARGIN = 0.01
"""How far inside its limits a joint's barrier starts [rad or m]."""
GROUND_WEIGHT = 1.0
"""Weight of a ground margin's shortfall under FDDP (:class:`~krang_dyn.ocp.costs.GroundMargins`) [1 / N^2]."""
CSQP_TOLERANCE = 1e-4
"""``SolverCSQP``'s termination tolerance (on the KKT residual, constraint violations included)."""


@dataclass(frozen=True)
class Plan:
    """A solved :class:`Problem`.

    Attributes:
        t: knot times, shape ``(N + 1,)`` [s].
        q: configurations at the knots, shape ``(N + 1, nq)``.
        u: speeds at the knots, shape ``(N + 1, n_speeds)``.
        tau: feedforward torques held over each interval, shape ``(N, n_torques)`` [N m].
        gains: Riccati feedback gains, shape ``(N, n_torques, 2 n_speeds)``: on interval ``k``,
            ``tau = tau[k] - gains[k] @ state.diff(x_k, x)``.
        cost: the plan's total cost.  converged: whether the solver met its tolerance.
        iterations: solver iterations.  solve_time: wall time of the solve [s].
        robot: the robot.  state: the :class:`~krang_dyn.ocp.state.RollingState` of ``diff``.
    """

    t: np.ndarray
    q: np.ndarray
    u: np.ndarray
    tau: np.ndarray
    gains: np.ndarray
    cost: float
    converged: bool
    iterations: int
    solve_time: float
    robot: WheeledRobot = field(repr=False)
    state: RollingState = field(repr=False)

    @property
    def dt(self) -> float:
        """The knot interval [s]."""
        return float(self.t[1] - self.t[0])

    def save_npz(self, path: str | os.PathLike) -> Path:
        """Write the plan's arrays to ``path`` (``.npz`` appended if missing) and return the path written.

        Arrays ``t``, ``q``, ``u``, ``tau``, ``gains`` as in the class, scalars ``cost``,
        ``converged``, ``iterations``, ``solve_time``, and the robot's ``speed_names`` and
        ``torque_names``.  The file is replaced atomically (:func:`krang_dyn.files.atomic_write`).
        """
        path = result_path(path)
        if path.suffix != ".npz":
            path = result_path(path.with_name(path.name + ".npz"))
        path.parent.mkdir(parents=True, exist_ok=True)
        with atomic_write(path) as stream:
            np.savez_compressed(
                stream,
                t=self.t,
                q=self.q,
                u=self.u,
                tau=self.tau,
                gains=self.gains,
                cost=self.cost,
                converged=self.converged,
                iterations=self.iterations,
                solve_time=self.solve_time,
                speed_names=np.array(self.robot.speed_names, dtype=str),
                torque_names=np.array(self.robot.torque_names, dtype=str),
            )
        return path

    def controller(self, period: float = 1e-3) -> PlanTracker:
        """The plan as a :func:`~krang_dyn.simulate` controller (feedforward and Riccati feedback)."""
        return PlanTracker(self, period)

    def replay(
        self, dt: float = 1e-3, control_period: float | None = None, settle: float = 0.0, **options: Any
    ) -> SimulationResult:
        """The plan on the plant: :func:`~krang_dyn.simulate` from its first knot under :meth:`controller`.

        Args:
            dt: the simulator's step [s].  control_period: the controller's (default ``dt``).
            settle: time simulated past the horizon, the last knot held (:class:`PlanTracker`) [s];
                default none: the run is the plan's.  (On Krang the hand-over to the balance
                controller jolts the wheels: a 2 m drive's replay slipped at the switch.)
            options: passed on to :func:`~krang_dyn.simulate` (``stop_on``, ``mu``, ...).
        """
        settle = checks.real(settle, "settle")
        if settle < 0:
            raise InvalidInputError("settle", "a time >= 0 [s]", str(settle))
        period = control_period if control_period is not None else dt
        return simulate(
            self.robot,
            self.q[0],
            self.u[0],
            duration=float(self.t[-1]) + settle,
            dt=dt,
            controller=self.controller(period),
            control_period=period,
            progress=False,
            **options,
        )


class PlanTracker:
    """``(t, q, u) -> tau``: a :class:`Plan`'s torques with its Riccati feedback about the interpolated knots.

    Past the horizon it holds the last knot, on a balancing robot with a
    :class:`~krang_dyn.BalanceController` (LQR on the wheel states, PD on the joints) about the
    last knot's pose, position and heading, designed for ``period``; on a robot that does not
    balance with the first interval's gains about the last knot and its holding torques.

    Args:
        plan: the plan.  period: the hold's control period [s].
    """

    def __init__(self, plan: Plan, period: float = 1e-3) -> None:
        self.plan = plan
        self._xs = np.hstack([plan.q, plan.u])
        self.period = period
        self._hold: Any = None  # built when first needed: past the horizon

    def _holder(self) -> Any:
        """The hold of the last knot (see the class)."""
        if self._hold is None:
            plan, robot = self.plan, self.plan.robot
            if robot.layout.pitch is not None:
                c = robot.coordinates(plan.q[-1])
                pose = {robot.speed_names[k]: c[robot.speed_names[k]] for k in robot.layout.joints}
                x_name, y_name = robot.position_coordinates
                end = Reference(position=(c[x_name], c[y_name]), heading=c[robot.heading_coordinate], pose=pose)
                self._hold = BalanceController(robot, pose, reference=lambda t: end, period=self.period)
            else:
                hold = holding_torques(robot, plan.q[-1])
                self._hold = lambda t, q, u: (
                    hold - plan.gains[0] @ plan.state.diff(self._xs[-1], np.concatenate([q, u]))
                )
        return self._hold

    def reference(self, t: float) -> tuple[int, np.ndarray]:
        """``(k, x_ref(t))``: the interval and the state interpolated along the chart between knots."""
        plan, state = self.plan, self.plan.state
        n_intervals = len(plan.tau)
        position = t / plan.dt
        k = int(min(max(np.floor(position), 0), n_intervals - 1))
        s = min(max(position - k, 0.0), 1.0)
        x = state.integrate(self._xs[k], s * state.diff(self._xs[k], self._xs[k + 1]))
        if not np.isfinite(x).all():  # integrate's answer to Crocoddyl for a step off the ground
            raise RollingContactError(
                f"the plan's reference at t = {t:.4f} s, between knots {k} and {k + 1}, leaves the ground"
            )
        return k, x

    def __call__(self, t: float, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The torques at time ``t`` [s] in state ``(q, u)``, shape ``(n_torques,)`` [N m]."""
        if t >= self.plan.t[-1]:
            return self._holder()(t, q, u)
        k, reference = self.reference(t)
        return self.plan.tau[k] - self.plan.gains[k] @ self.plan.state.diff(reference, np.concatenate([q, u]))


@dataclass
class _Goal:
    term: RollingTerm
    knot: int | None  # None: the terminal knot


class Problem:
    """A motion of ``robot`` from ``q0`` over ``horizon`` seconds in knots of ``dt`` (see the module).

    Args:
        robot: the robot.  q0: start configuration, every wheel on the ground, shape ``(nq,)``.
        horizon: [s], > 0.  dt: knot interval [s], > 0, dividing ``horizon``.
        u0: start speeds (default rest), shape ``(n_speeds,)``.
        torque_limit: symmetric bounds on the torques [N m], a scalar or shape ``(n_torques,)``
            (``SolverBoxFDDP``'s box; under CSQP constraint rows of the running knots,
            :class:`~krang_dyn.ocp.constraints.TorqueLimits`); default none.
        integrator: of the knots, ``"rk4"`` (Crocoddyl's ``IntegratedActionModelRK``, four
            evaluations of the dynamics per knot) or ``"euler"`` (its semi-implicit Euler, one:
            at 20 ms on Krang the plan then drifts some centimetres from the plant).
        weights: overrides of the module's weights by name (``"posture"``, ``"pitch"``,
            ``"speed"``, ``"torque"``, ``"rest"``, ``"goal"``, ``"limit"``).
    """

    WEIGHTS = {
        "posture": POSTURE_WEIGHT,
        "pitch": PITCH_WEIGHT,
        "speed": SPEED_WEIGHT,
        "torque": TORQUE_WEIGHT,
        "rest": REST_WEIGHT,
        "goal": GOAL_WEIGHT,
        "limit": LIMIT_WEIGHT,
        "ground": GROUND_WEIGHT,
    }

    def __init__(
        self,
        robot: WheeledRobot,
        q0: np.ndarray,
        horizon: float = 3.0,
        dt: float = 0.02,
        u0: np.ndarray | None = None,
        *,
        torque_limit: float | np.ndarray | None = None,
        weights: Mapping[str, float] | None = None,
        integrator: str = "rk4",
    ) -> None:
        self.dynamics = RollingDynamics(robot)
        self.robot = robot
        self.q0 = robot.check_configuration(q0, "q0").copy()
        self.u0 = np.zeros(robot.n_speeds) if u0 is None else checks.vector(u0, robot.n_speeds, "u0").copy()
        self.horizon = checks.positive(horizon, "horizon")
        self.dt = checks.positive(dt, "dt")
        self.integrator = checks.choice(integrator, ("rk4", "euler"), "integrator")
        knots = self.horizon / self.dt
        if abs(knots - round(knots)) > 1e-9 * knots:
            raise InvalidInputError("dt", f"a knot interval dividing the horizon {self.horizon} s", str(self.dt))
        self.knots = int(round(knots))
        self.weights = dict(self.WEIGHTS)
        for name, value in checks.mapping(weights or {}, "weights").items():
            if name not in self.WEIGHTS:
                raise InvalidInputError("weights", f"names among {sorted(self.WEIGHTS)}", repr(name))
            self.weights[name] = checks.real(value, f"weights[{name!r}]")
        self.torque_limit = None
        if torque_limit is not None:
            limit = (
                np.broadcast_to(np.asarray(torque_limit, dtype=float), (robot.n_torques,))
                if np.ndim(torque_limit) == 0
                else checks.vector(torque_limit, robot.n_torques, "torque_limit")
            )
            if np.any(limit <= 0):
                raise InvalidInputError("torque_limit", "positive bounds [N m]", str(limit.tolist()))
            self.torque_limit = np.array(limit)
        self.state = RollingState(self.dynamics, self.q0)
        self.tau0 = holding_torques(robot, self.q0)
        self.goals: list[_Goal] = []
        self.ground: tuple[float, float] | None = None

    # -- goals --------------------------------------------------------------------------------

    def _knot(self, at: float | None) -> int | None:
        if at is None:
            return None
        at = checks.real(at, "at")
        if not 0 < at <= self.horizon + 1e-12:
            raise InvalidInputError("at", f"a time in (0, {self.horizon}] s", str(at))
        knot = int(round(at / self.dt))
        return None if knot >= self.knots else knot

    def drive_to(self, x: float | None = None, y: float | None = None, heading: float | None = None) -> Problem:
        """The base's final world position ``(x, y)`` [m] and heading [rad] (``None``: free)."""
        if x is None and y is None and heading is None:
            raise InvalidInputError("drive_to", "at least one of x, y, heading", "none")
        goal = self.weights["goal"]
        self.goals.append(_Goal(BasePose(self.dynamics, x, y, heading, weights=(goal, goal, goal)), None))
        return self

    def reach(self, frame: str, position: np.ndarray, at: float | None = None) -> Problem:
        """``frame``'s world position [m] (shape ``(3,)``) at the end, or at time ``at`` [s].

        ``frame`` is a frame of the model, or an end-effector side (``"left"``, ``"right"``).
        """
        frame = self.robot.end_effector_frames.get(frame, frame) if isinstance(frame, str) else frame
        knot = self._knot(at)
        term = FrameTranslation(
            self.robot.model, frame, position, weights=(self.weights["goal"],) * 3, running=knot is not None
        )
        self.goals.append(_Goal(term, knot))
        return self

    def base_height(self, height: float, at: float | None = None) -> Problem:
        """The root link's height above the ground [m] at the end, or at time ``at`` [s]."""
        height = checks.real(height, "height")
        knot = self._knot(at)
        model = self.robot.model
        root_frame = model.getFrameId(model.names[1])
        term = FrameTranslation(
            model, root_frame, [0.0, 0.0, height], weights=(0.0, 0.0, self.weights["goal"]), running=knot is not None
        )
        self.goals.append(_Goal(term, knot))
        return self

    def ground_margins(self, min_normal: float = 0.0, mu: float = 0.5) -> Problem:
        """On every running knot, each wheel's normal force at least ``min_normal`` [N], its force in ``mu``'s cone.

        Under ``solve(solver="fddp")`` a penalty (:class:`~krang_dyn.ocp.costs.GroundMargins`,
        weight ``weights["ground"]``, the smooth cone); under ``solve(solver="csqp")`` inequality
        constraints of the knots (:class:`~krang_dyn.ocp.constraints.GroundConstraints`, the
        pyramid inscribed in the cone).
        """
        self.ground = (checks.real(min_normal, "min_normal"), checks.positive(mu, "mu"))
        return self

    # -- solving ------------------------------------------------------------------------------

    def _regularization(self, at_rest: bool) -> RollingTerm:
        layout, n, w = self.robot.layout, self.robot.n_speeds, self.weights
        positions = np.zeros(n)
        positions[list(layout.joints)] = w["posture"]
        if layout.pitch is not None:
            positions[layout.pitch] = w["pitch"]
        speeds = np.full(n, w["rest"] if at_rest else w["speed"])
        reference = np.concatenate([self.q0, np.zeros(n)])
        return state_regularization(self.state, reference, np.concatenate([positions, speeds]))

    def _action(
        self, terms: list[RollingTerm], terminal: bool, at_rest: bool = False, solver: str = "fddp"
    ) -> crocoddyl.ActionModelAbstract:
        limits = joint_limits(self.state, list(self.robot.layout.joints), self.weights["limit"], LIMIT_MARGIN)
        regularization = self._regularization(at_rest or terminal)
        all_terms = [regularization, limits, *terms]
        # CSQP's rows on running knots only: the terminal knot has no torques, and SolverCSQP
        # reads the terminal model's ng and g as it does a running one's
        rows: list[KnotConstraints] = []
        if self.ground is not None and not terminal:
            min_normal, mu = self.ground
            if solver == "csqp":
                rows.append(GroundConstraints(self.dynamics, min_normal, mu))
            else:
                all_terms.append(GroundMargins(self.dynamics, self.weights["ground"], min_normal, mu))
        if solver == "csqp" and self.torque_limit is not None and not terminal:
            # SolverCSQP (mim-solvers 0.3.0) ignores u_lb / u_ub: the box as constraint rows
            rows.append(TorqueLimits(self.dynamics, self.torque_limit))
        constraints = rows[0] if len(rows) == 1 else ConstraintStack(rows) if rows else None
        model = DifferentialActionModelRolling(self.state, terms=all_terms, constraints=constraints)
        control = crocoddyl.ResidualModelControl(self.state, self.tau0)
        model.costs.addCost("torque", crocoddyl.CostModelResidual(self.state, control), self.weights["torque"])
        if terminal or self.integrator == "euler":
            step = crocoddyl.IntegratedActionModelEuler(model, 0.0 if terminal else self.dt)
        else:
            step = crocoddyl.IntegratedActionModelRK(model, crocoddyl.RKType.four, self.dt)
        if self.torque_limit is not None:
            step.u_lb, step.u_ub = -self.torque_limit, self.torque_limit
        return step

    def shooting_problem(self, solver: str = "fddp") -> crocoddyl.ShootingProblem:
        """Crocoddyl's shooting problem: ``knots`` knots and a terminal one (knots with the same goals shared).

        ``solver``: ``"fddp"`` (the ground margins as penalties) or ``"csqp"`` (as constraints).
        """
        solver = checks.choice(solver, ("fddp", "csqp"), "solver")
        by_knot: dict[int, list[RollingTerm]] = {}
        terminal_terms = []
        for goal in self.goals:
            if goal.knot is None:
                terminal_terms.append(goal.term)
            else:
                by_knot.setdefault(goal.knot, []).append(goal.term)
        plain, resting = self._action([], False, solver=solver), self._action([], False, True, solver)
        settle_from = self.knots - int(round(SETTLE_TIME / self.dt))
        running = [
            self._action(by_knot[k], False, k >= settle_from, solver)
            if k in by_knot
            else (resting if k >= settle_from else plain)
            for k in range(self.knots)
        ]
        x0 = np.concatenate([self.q0, self.u0])
        return crocoddyl.ShootingProblem(x0, running, self._action(terminal_terms, True))

    def solve(
        self, max_iterations: int = 100, verbose: bool = False, solver: str = "fddp", progress: bool = False
    ) -> Plan:
        """Solve from rest with the holding torques; see :class:`Plan`.

        ``progress``: a tqdm bar of the iterations and the cost on stderr (a solve can take minutes);
        ``verbose``: the solver's own table of each iteration.

        ``solver``: ``"fddp"`` (Crocoddyl's FDDP; box-FDDP with torque limits; the ground
        margins as penalties) or ``"csqp"`` (mim-solvers' ``SolverCSQP``: the ground margins
        and ``torque_limit`` as the running knots' inequality constraints
        (:class:`~krang_dyn.ocp.constraints.TorqueLimits`: CSQP does not read ``u_lb`` /
        ``u_ub``); termination tolerance :data:`CSQP_TOLERANCE`).
        """
        if isinstance(max_iterations, bool) or not isinstance(max_iterations, int) or max_iterations < 1:
            raise InvalidInputError("max_iterations", "a positive int", repr(max_iterations))
        kind = checks.choice(solver, ("fddp", "csqp"), "solver")
        problem = self.shooting_problem(kind)
        if kind == "csqp":
            engine = mim_solvers.SolverCSQP(problem)
            engine.termination_tolerance = CSQP_TOLERANCE
        elif self.torque_limit is not None:
            engine = crocoddyl.SolverBoxFDDP(problem)
        else:
            engine = crocoddyl.SolverFDDP(problem)
        callbacks = []
        if verbose:
            callbacks.append(mim_solvers.CallbackVerbose() if kind == "csqp" else crocoddyl.CallbackVerbose())
        bar = tqdm(total=max_iterations, desc=f"planning ({kind})", unit="iteration", disable=not progress, leave=False)
        if progress:
            callbacks.append(
                _progress(mim_solvers.CallbackAbstract if kind == "csqp" else crocoddyl.CallbackAbstract, bar)
            )
        if callbacks:
            engine.setCallbacks(callbacks)
        x0 = np.concatenate([self.q0, self.u0])
        start = time.perf_counter()
        with bar:
            converged = engine.solve([x0] * (self.knots + 1), [self.tau0] * self.knots, max_iterations, False)
        elapsed = time.perf_counter() - start
        xs = np.array(engine.xs)
        nq = self.robot.model.nq
        return Plan(
            t=self.dt * np.arange(self.knots + 1),
            q=xs[:, :nq],
            u=xs[:, nq:],
            tau=np.array(engine.us),
            gains=np.array(engine.K),
            cost=float(engine.cost),
            converged=bool(converged),
            iterations=int(engine.iter),
            solve_time=elapsed,
            robot=self.robot,
            state=self.state,
        )


def _progress(base: type, bar: tqdm) -> Any:
    """A solver callback (of Crocoddyl's or mim-solvers' ``base``) that advances ``bar`` by an iteration."""

    class Progress(base):
        def __init__(self) -> None:
            base.__init__(self)  # type: ignore[misc]

        def __call__(self, solver: Any, *args: Any) -> None:
            bar.set_postfix(cost=f"{solver.cost:.6g}", refresh=False)
            bar.update(1)

    return Progress()
