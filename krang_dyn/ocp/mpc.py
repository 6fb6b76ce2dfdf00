r"""Model-predictive balance control: a receding-horizon optimal control problem re-solved as the robot moves.

:class:`MPC` is a controller of :func:`~krang_dyn.sim.simulate.simulate`'s interface,
``(t, q, u) -> tau``.  Every ``period`` seconds it re-solves, from the measured state, a
problem of ``knots`` steps over ``horizon`` seconds with Crocoddyl's box-FDDP
(``crocoddyl.SolverBoxFDDP``, the torques inside the motors' limits), warm-started from its
previous solution shifted by the time elapsed, for at most ``iterations`` iterations.  Between
solves it holds that solution's feed-forward torque plus its Riccati feedback,
:math:`\tau = \bar\tau_j - K_j (x - \bar x_j)` at the knot ``j`` the time falls in, clipped to the
limits; sample it faster than ``period`` (``simulate(..., control_period=...)``) to use the
feedback between solves.

The problem, in the full state of the linear models
(:func:`~krang_dyn.analysis.linearization.full_state_model`): :math:`x = (\delta, u)`, the chart
displacement :math:`\delta` from the equilibrium ``q_eq`` of ``pose``
(:meth:`~krang_dyn.ocp.dynamics.RollingDynamics.move`: ``q(delta) = q_eq (+) S delta``; on Krang
``(s, psi, the tree coordinates)``) and the speeds.  Each knot integrates the robot's exact
forward dynamics :math:`\dot u = f(q(\delta), u, \tau)` by semi-implicit Euler over
``dt = horizon / knots`` (:math:`u' = u + f\,dt`, :math:`\delta' = \delta + u'\,dt`), with
:meth:`~krang_dyn.ocp.dynamics.RollingDynamics.derivatives` for its Jacobians.  Taking
:math:`\dot\delta = u` is exact for the heading and every joint; for the forward entry it is
the distance rolled, which the dynamics do not depend on (level ground), so it is the cost's
reading of the position, as :class:`~krang_dyn.control.balance.BalanceController` reads it.
(On a robot whose speed map moves with its configuration, :math:`\dot\delta = u` is the chart's
first order; measured here on Krang only.)

The plan may be made on a lighter model of the same robot (``model``: the same URDF with some
joints locked at the pose, e.g. Krang's arms): its speeds and torques are the robot's of the same
names, and the robot's other joints are held by PD and gravity compensation
(:func:`~krang_dyn.control.gains.joint_gains`, as :class:`~krang_dyn.control.balance.BalanceController`
holds them).  Fewer speeds make each knot cheaper and the Riccati pass far cheaper (it grows with
the cube of the state's size).

Cost: :math:`\sum_k \tfrac12 (e_k^\top Q e_k + w_k^\top R w_k)\,dt + \tfrac12 e_N^\top P e_N`,
:math:`e = x - x_{eq}`, :math:`w = \tau - \tau_{eq}`, Bryson weights (:class:`Weights`), and
:math:`P` the discrete Riccati cost-to-go of the same weights on the linear model sampled at
``dt`` (:func:`~krang_dyn.control.lqr.discrete_lqr`): the LQR is the terminal model, so that
without active limits the MPC is that LQR, and with them it plans within them.
"""

from __future__ import annotations

import math
import operator
from collections.abc import Mapping
from dataclasses import dataclass

import crocoddyl
import numpy as np

from krang_dyn import checks
from krang_dyn.analysis.equilibrium import find_equilibrium
from krang_dyn.analysis.linearization import full_state_model, wheel_speeds
from krang_dyn.control.gains import DEFAULT_STATE_SCALES, joint_gains, joint_inertias, wheel_torque_scale
from krang_dyn.control.lqr import discrete_lqr
from krang_dyn.errors import InvalidInputError, InvalidTypeError
from krang_dyn.model.robot import WheeledRobot
from krang_dyn.ocp.dynamics import RollingDynamics
from krang_dyn.ocp.state import RollingState
from krang_dyn.sim import actuators

LIMIT_MARGIN = 0.02
"""How far inside its position limits the plan keeps a joint [rad or m] (the plant's limit events lie beyond)."""
LIMIT_WEIGHT = 1e5
"""Weight of the quadratic penalty past that margin [1 / rad^2 per s]: far above the joints' own (``1 / 0.05^2``)."""
BOX_INFINITY = 1e12
"""The box bound [N m] standing for a motor without a limit (Crocoddyl's boxes are finite)."""
MEMO_SIZE = 1024
"""How many of a knot model's latest points it keeps (a few per knot of a horizon)."""


@dataclass(frozen=True)
class Weights:
    """Bryson-rule scales of the MPC's cost: the acceptable excursion of each quantity.

    Attributes:
        wheel_states: of :data:`~krang_dyn.analysis.linearization.WHEEL_STATES` (m, rad, rad,
            m/s, rad/s, rad/s), the balance controller's (:data:`~krang_dyn.control.gains.DEFAULT_STATE_SCALES`).
        joint_angle: of every other joint's angle [rad].  joint_rate: of its rate [rad/s].
        wheel_torque: of a wheel torque [N m]; ``None``:
            :func:`~krang_dyn.control.gains.wheel_torque_scale` (the balance controller's).
        joint_bandwidth: [rad/s]; a joint's torque scale is its inertia times this squared times
            ``joint_angle`` (as :class:`~krang_dyn.control.balance.FullStateController`), so light
            joints get no gains faster than the knots can follow.
    """

    wheel_states: tuple[float, ...] = DEFAULT_STATE_SCALES
    joint_angle: float = 0.05
    joint_rate: float = 1.0
    wheel_torque: float | None = None
    joint_bandwidth: float = 10.0


class MPC:
    """Receding-horizon balance control on the exact rolling dynamics (see the module).

    Args:
        robot: a balancing robot (a passive pitch, a free heading).
        pose: joint coordinates to balance at (the pitch found by
            :func:`~krang_dyn.analysis.equilibrium.find_equilibrium`).
        horizon: [s], > 0.  knots: steps of the horizon, >= 2.
        period: re-solve interval [s], > 0 (at least one knot's ``dt``: the warm start shifts
            by whole knots).
        torque_limits: the limits the plan keeps to, shape ``(n_torques,)`` [N m] (``inf``:
            none); default :func:`~krang_dyn.sim.actuators.effort_limits` (the URDF's).
        iterations: largest number of box-FDDP iterations per re-solve, >= 1.
        weights: the cost's :class:`Weights`.
        model: the robot the plan is made on (default ``robot``): the same URDF loaded with some
            joints locked (at their ``pose`` values), every speed and torque name of it one of
            ``robot``'s; the rest of ``robot``'s joints are held by PD and gravity compensation.

    Attributes:
        period: the re-solve interval [s]; :func:`~krang_dyn.sim.simulate.simulate` holds the
            torques that long unless given a shorter ``control_period`` (the feedback's rate).
        model: the planning robot.  limits: the torque limits, shape ``(n_torques,)`` [N m].
        equilibrium: of ``pose``, on ``model``.  dt: knot interval [s].
        problem, solver: the ``crocoddyl.ShootingProblem`` and its ``crocoddyl.SolverBoxFDDP``.
        lqr: the terminal model's :class:`~krang_dyn.control.lqr.DiscreteLQR`.
        solves: re-solves so far.  last_solve: time of the last one [s].
    """

    def __init__(
        self,
        robot: WheeledRobot,
        pose: Mapping[str, float] | None = None,
        horizon: float = 1.0,
        knots: int = 50,
        period: float = 0.02,
        *,
        torque_limits: np.ndarray | None = None,
        iterations: int = 1,
        weights: Weights | None = None,
        model: WheeledRobot | None = None,
    ) -> None:
        if not isinstance(robot, WheeledRobot):
            raise InvalidTypeError("robot", "a WheeledRobot", type(robot).__name__)
        if robot.layout.pitch is None or robot.layout.heading is None:
            raise InvalidInputError("robot", "a balancing robot (a passive pitch and a free heading)", robot.name)
        horizon = checks.positive(horizon, "horizon")
        if isinstance(knots, bool) or not isinstance(knots, (int, np.integer)) or knots < 2:
            raise InvalidInputError("knots", "an integer >= 2", repr(knots))
        if isinstance(iterations, bool) or not isinstance(iterations, (int, np.integer)) or iterations < 1:
            raise InvalidInputError("iterations", "an integer >= 1", repr(iterations))
        self.dt = horizon / int(knots)
        self.period = checks.positive(period, "period")
        if self.period < self.dt * (1 - 1e-9):
            raise InvalidInputError("period", f"at least one knot's dt = horizon / knots = {self.dt:.6g} s", period)
        weights = Weights() if weights is None else weights
        if not isinstance(weights, Weights):
            raise InvalidTypeError("weights", "an ocp.mpc.Weights", type(weights).__name__)
        self.robot, self.horizon, self.knots, self.iterations = robot, horizon, int(knots), int(iterations)
        self.model = robot if model is None else model
        if not isinstance(self.model, WheeledRobot):
            raise InvalidTypeError("model", "a WheeledRobot (robot with some joints locked)", type(model).__name__)
        self.pose = dict(checks.mapping(pose, "pose") if pose is not None else {})
        self.limits = (
            actuators.effort_limits(robot)
            if torque_limits is None
            else actuators.torque_limits(robot, torque_limits, "torque_limits")
        )
        robot_equilibrium = find_equilibrium(robot, self.pose)  # the pose checked against the robot
        self._map = _ModelMap(robot, self.model, self.pose, robot_equilibrium.q)
        planned = self.model
        self.equilibrium = find_equilibrium(
            planned, {name: value for name, value in self.pose.items() if name in planned.coordinate_names}
        )
        n = planned.n_speeds
        self._n = n
        self._dynamics = RollingDynamics(planned)
        self._state = RollingState(self._dynamics, self.equilibrium.q)
        self._x_eq = np.concatenate([self.equilibrium.q, np.zeros(n)])
        Q, R = _weights(planned, self.equilibrium, weights)
        linear = full_state_model(planned, self.equilibrium)
        # the terminal model: the same weights' infinite-horizon cost-to-go, sampled at the knots
        self.lqr = discrete_lqr(linear.A, linear.B, np.diag(Q), np.diag(R), self.dt)
        tau_eq = self.equilibrium.torques.copy()
        q_eq = self.equilibrium.q
        box = self.limits[self._map.torques]
        joint_box = _joint_box(planned, q_eq)
        running = crocoddyl.IntegratedActionModelEuler(
            _Knot(self._dynamics, q_eq, Q, R, tau_eq, box, joint_box), self.dt
        )
        terminal = crocoddyl.IntegratedActionModelEuler(
            _Knot(self._dynamics, q_eq, Q, R, tau_eq, box, joint_box, self.lqr.cost), 0.0
        )
        z0 = np.zeros(2 * n)
        self.problem = crocoddyl.ShootingProblem(z0, [running] * self.knots, terminal)
        self.solver = crocoddyl.SolverBoxFDDP(self.problem)
        self._xs = [z0.copy() for _ in range(self.knots + 1)]
        self._us = [tau_eq.copy() for _ in range(self.knots)]
        self._gains = [np.zeros((planned.n_torques, 2 * n)) for _ in range(self.knots)]
        self._box = box
        self.solves = 0
        self.last_solve = -math.inf

    def state(self, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The problem's state ``(delta, u)`` of the robot's ``(q, u)``, shape ``(2 n_speeds,)`` (the model's)."""
        qm, um = self._map.q(q), u[self._map.speeds]
        return np.concatenate([self._state.diff(self._x_eq, np.concatenate([qm, um]))[: self._n], um])

    def solve(self, t: float, q: np.ndarray, u: np.ndarray) -> None:
        """Re-solve from ``(q, u)`` at time ``t`` [s]: the previous plan shifted, at most ``iterations``."""
        z = self.state(q, u)
        shift = 0 if self.solves == 0 else min(round((t - self.last_solve) / self.dt), self.knots)
        xs = self._xs[shift:] + [self._xs[-1]] * shift
        us = self._us[shift:] + [self._us[-1]] * shift
        xs[0] = z
        self.problem.x0 = z
        # no regularization: every cost is Gauss-Newton and R > 0, so Quu is positive definite
        self.solver.solve(xs, us, self.iterations, False, 0.0)
        self._xs = [np.array(x) for x in self.solver.xs]
        self._us = [np.array(w) for w in self.solver.us]
        self._gains = [np.array(K) for K in self.solver.K]
        self.solves += 1
        self.last_solve = t

    def __call__(self, t: float, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Torques at ``t`` [s], ``q`` ``(nq,)``, ``u`` ``(n_speeds,)``: shape ``(n_torques,)`` [N m]."""
        if t >= self.last_solve + self.period * (1 - 1e-9):
            self.solve(t, q, u)
            planned = self._us[0]
        else:
            j = min(int((t - self.last_solve) / self.dt + 1e-9), self.knots - 1)
            planned = self._us[j] - self._gains[j] @ (self.state(q, u) - self._xs[j])
        tau = self._map.held(q, u)
        tau[self._map.torques] = planned
        return np.clip(tau, -self.limits, self.limits)


class _ModelMap:
    """Where the planning model's coordinates, speeds and torques are in the robot's, and the held joints' PD."""

    def __init__(self, robot: WheeledRobot, model: WheeledRobot, pose: Mapping[str, float], q_pose: np.ndarray) -> None:
        def positions(names, within, what):
            missing = [name for name in names if name not in within]
            if missing:
                raise InvalidInputError("model", f"{what} among the robot's", missing)
            return np.array([within.index(name) for name in names], dtype=int)

        self.speeds = positions(model.speed_names, list(robot.speed_names), "speed names")
        self.torques = positions(model.torque_names, list(robot.torque_names), "torque names")
        q_from: list[int] = []
        for j in range(1, model.model.njoints):
            name = model.model.names[j]
            if not robot.model.existJointName(name):
                raise InvalidInputError("model", "joints of the robot's (the same URDF)", name)
            mine, theirs = model.model.joints[j], robot.model.joints[robot.model.getJointId(name)]
            if mine.nq != theirs.nq:
                raise InvalidInputError(
                    "model", f"joint {name!r} of the robot's kind", f"nq {mine.nq}, not {theirs.nq}"
                )
            q_from.extend(range(theirs.idx_q, theirs.idx_q + theirs.nq))
        self._q_from = np.asarray(q_from, dtype=np.intp)
        self._robot = robot
        held = [k for k, speed in enumerate(robot.layout.joints) if robot.speed_names[speed] not in model.speed_names]
        layout = robot.layout
        self._held_speeds = np.array([layout.joints[k] for k in held], dtype=int)
        self._held_torques = np.array([layout.joint_torques[k] for k in held], dtype=int)
        if len(held):
            gains = joint_gains(robot, q_pose)
            self._kp, self._kd = gains.kp[held], gains.kd[held]
            self._target = np.array([pose.get(robot.speed_names[k], 0.0) for k in self._held_speeds])
            self._held_q = np.array(
                [robot.model.joints[robot.joint_coordinate_ids[robot.speed_names[k]]].idx_q for k in self._held_speeds]
            )
            if any(
                robot.model.joints[robot.joint_coordinate_ids[robot.speed_names[k]]].nq != 1 for k in self._held_speeds
            ):
                raise InvalidInputError(
                    "model", "locked joints of one coordinate each (revolute or prismatic)", "a continuous joint"
                )

    def q(self, q: np.ndarray) -> np.ndarray:
        """The model's configuration of the robot's ``q``."""
        return q[self._q_from]

    def held(self, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The robot's torques with the held joints' PD and gravity compensation, zero elsewhere."""
        tau = np.zeros(self._robot.n_torques)
        if len(self._held_speeds):
            gravity = self._robot.core.gravity(q)[self._held_speeds]
            angles = q[self._held_q]
            tau[self._held_torques] = gravity + self._kp * (self._target - angles) - self._kd * u[self._held_speeds]
        return tau


def _weights(robot: WheeledRobot, equilibrium, weights: Weights) -> tuple[np.ndarray, np.ndarray]:
    """Diagonals of ``Q`` (``2 n_speeds``) and ``R`` (``n_torques``): inverse squared scales."""
    n, layout = robot.n_speeds, robot.layout
    positions = np.full(n, float(weights.joint_angle))
    rates = np.full(n, float(weights.joint_rate))
    scales = checks.vector(weights.wheel_states, 6, "weights.wheel_states")
    free = wheel_speeds(robot)  # forward, heading, pitch: the wheel states' speeds
    positions[free], rates[free] = scales[:3], scales[3:]
    torques = np.empty(robot.n_torques)
    wheel = wheel_torque_scale(robot) if weights.wheel_torque is None else weights.wheel_torque
    torques[list(layout.wheel_torques)] = checks.positive(wheel, "weights.wheel_torque")
    inertia = joint_inertias(robot, equilibrium.q)
    torques[list(layout.joint_torques)] = inertia * weights.joint_bandwidth**2 * weights.joint_angle
    return 1.0 / np.concatenate([positions, rates]) ** 2, 1.0 / torques**2


def _joint_box(robot: WheeledRobot, q_eq: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The joints with position limits: their state indices and bounds on ``delta``, :data:`LIMIT_MARGIN` inside."""
    model, indices, low, high = robot.model, [], [], []
    for k in robot.layout.joints:
        joint = model.joints[robot.joint_coordinate_ids[robot.speed_names[k]]]
        if joint.nq != 1:  # continuous: no limits
            continue
        lower, upper = model.lowerPositionLimit[joint.idx_q], model.upperPositionLimit[joint.idx_q]
        if np.isfinite(lower) and np.isfinite(upper) and upper - lower > 2 * LIMIT_MARGIN:
            indices.append(k)
            low.append(lower + LIMIT_MARGIN - q_eq[joint.idx_q])
            high.append(upper - LIMIT_MARGIN - q_eq[joint.idx_q])
    return np.array(indices, dtype=int), np.array(low), np.array(high)


class _Knot(crocoddyl.DifferentialActionModelAbstract):
    """The exact dynamics ``udot = f(q(delta), u, tau)`` on the vector state ``(delta, u)``, quadratic cost.

    Crocoddyl's ``IntegratedActionModelEuler`` integrates it (``u' = u + f dt``,
    ``delta' = delta + u' dt``) and weighs its cost by ``dt``.  The terminal one (``P`` given)
    has the LQR's cost-to-go ``e^T P e / 2`` and no dynamics.
    """

    def __init__(
        self,
        dynamics: RollingDynamics,
        q_eq: np.ndarray,
        Q: np.ndarray,
        R: np.ndarray,
        tau_eq: np.ndarray,
        limits: np.ndarray,
        joint_box: tuple[np.ndarray, np.ndarray, np.ndarray],
        P: np.ndarray | None = None,
    ) -> None:
        n, m = dynamics.n_speeds, len(tau_eq)
        crocoddyl.DifferentialActionModelAbstract.__init__(self, crocoddyl.StateVector(2 * n), m, 0)
        self.dynamics, self.q_eq, self.n = dynamics, q_eq, n
        self.Q, self.R, self.tau_eq, self.P = Q, R, tau_eq, P
        finite = np.where(np.isinf(limits), BOX_INFINITY, limits)  # Crocoddyl's boxes are finite
        self.u_lb, self.u_ub = -finite, finite
        self._Lxx = P if P is not None else np.diag(Q)
        self._Luu = np.diag(R)
        self._joints, self._low, self._high = joint_box
        self._joint_list = [int(k) for k in self._joints]
        self._low_list, self._high_list = self._low.tolist(), self._high.tolist()
        self._memo: dict[bytes, _Point] = {}  # the latest points evaluated, by their bytes

    def _point(self, data: _KnotData, x: np.ndarray, u: np.ndarray | None) -> _Point:
        """The evaluation at ``(x, u)`` that ``calc`` and ``calcDiff`` share (see :class:`_Point`).

        Keyed on a copy of the point's bytes, which tells a changed point (even one changed in
        place) from the same one: ``calcDiff`` follows ``calc`` at the same point in Crocoddyl's
        solvers, and a re-solve's warm start is the previous plan shifted by a knot, so every
        knot but the first starts where the previous solve's last rollout evaluated its
        neighbour (the knots share this model).
        """
        key = x.tobytes() if u is None else x.tobytes() + u.tobytes()
        if key == data.key and data.point is not None:
            return data.point
        point = self._memo.get(key)
        if point is None:
            point = self._evaluate(x, u)
            memo = self._memo
            memo[key] = point
            if len(memo) > MEMO_SIZE:
                del memo[next(iter(memo))]  # the oldest
        data.key, data.point = key, point
        return point

    def _evaluate(self, x: np.ndarray, u: np.ndarray | None) -> _Point:
        """A new :class:`_Point` at ``(x, u)``."""
        q = self.dynamics.move(self.q_eq, x[: self.n])
        # plain floats: on a few joints NumPy's per-call cost is most of the work; most points
        # have no joint past its margin, which two C-level passes (map) tell
        angles = x.take(self._joints).tolist()
        excess = []
        barrier = 0.0
        if any(map(operator.lt, angles, self._low_list)) or any(map(operator.gt, angles, self._high_list)):
            excess = [
                (joint, angle - low if angle < low else angle - high)
                for joint, angle, low, high in zip(
                    self._joint_list, angles, self._low_list, self._high_list, strict=True
                )
                if angle < low or angle > high
            ]
            for _, value in excess:
                barrier += value * value
            barrier *= 0.5 * LIMIT_WEIGHT
        if u is None or self.P is not None:
            Lx_state = self._Lxx @ x
            return _Point(q, excess, Lx_state, None, 0.5 * x.dot(Lx_state) + barrier)
        Lx_state = self.Q * x
        w = u - self.tau_eq
        Lu_control = self.R * w
        xout = self.dynamics.forward(q, x[self.n :], u)
        return _Point(q, excess, Lx_state, Lu_control, 0.5 * (x.dot(Lx_state) + w.dot(Lu_control)) + barrier, xout)

    def calc(self, data, x, u=None) -> None:
        point = self._point(data, np.asarray(x), None if u is None else np.asarray(u))
        data.q = point.q
        data.cost = point.cost
        if point.xout is not None:
            data.xout_[:] = point.xout

    def calcDiff(self, data, x, u=None) -> None:
        x = np.asarray(x)
        u = None if u is None else np.asarray(u)
        point = self._point(data, x, u)
        excess = point.excess
        if excess:
            Lx = point.Lx_state.copy()
            for joint, value in excess:
                Lx[joint] += LIMIT_WEIGHT * value
            data.Lx_[:] = Lx
        else:
            data.Lx_[:] = point.Lx_state
        active = [joint for joint, _ in excess]
        if active != data.active:  # Lxx holds the weights and the previous point's active limits
            Lxx = self._Lxx.copy()
            for joint in active:
                Lxx[joint, joint] += LIMIT_WEIGHT
            data.Lxx_[:, :] = Lxx
            data.active = active
        if u is None or self.P is not None:
            return
        self.dynamics.state_derivatives_into(point.q, x[self.n :], u, data.Fx_, data.Fu_)
        data.Lu_[:] = point.Lu_control

    def createData(self):
        return _KnotData(self)


class _Point:
    """What a knot's ``calc`` and ``calcDiff`` share at one ``(x, u)``.

    ``q = q(delta)``; ``excess``: (state index, signed excess) of the joints past their margins
    [rad or m]; ``Lx_state``, ``Lu_control``: the quadratic cost's gradients, the limits aside
    (``Lu_control`` None on the terminal knot); ``cost``; ``xout``: ``udot`` (None on the
    terminal knot).  Never written after it is made.
    """

    __slots__ = ("q", "excess", "Lx_state", "Lu_control", "cost", "xout")

    def __init__(
        self,
        q: np.ndarray,
        excess: list[tuple[int, float]],
        Lx_state: np.ndarray,
        Lu_control: np.ndarray | None,
        cost: float,
        xout: np.ndarray | None = None,
    ) -> None:
        self.q = q
        self.excess = excess
        self.Lx_state = Lx_state
        self.Lu_control = Lu_control
        self.cost = cost
        self.xout = xout


class _KnotData(crocoddyl.DifferentialActionDataAbstract):
    """A knot's data: the :class:`_Point` of its last ``calc`` (``calcDiff`` follows it) and views of its matrices."""

    def __init__(self, model: _Knot) -> None:
        crocoddyl.DifferentialActionDataAbstract.__init__(self, model)
        self.q = model.q_eq
        self.key: bytes | None = None  # the bytes of the (x, u) of point
        self.point: _Point | None = None
        # views of the C++ data's matrices, taken once: every attribute read costs microseconds
        self.xout_, self.Fx_, self.Fu_ = self.xout, self.Fx, self.Fu
        self.Lx_, self.Lu_, self.Lxx_ = self.Lx, self.Lu, self.Lxx
        # the Hessians are constant but for the active limits, which calcDiff updates (only
        # it writes them: Crocoddyl's integrators read them)
        self.Lxx_[:, :] = model._Lxx
        self.active: list[int] = []  # the joints whose limit weight Lxx holds
        if model.P is None:  # a running knot's (the terminal one has no control cost)
            self.Luu[:, :] = model._Luu
