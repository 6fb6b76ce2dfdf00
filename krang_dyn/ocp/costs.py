"""The costs the rolling model adds to Crocoddyl's: the base's world pose, the ground forces' margins.

A :class:`RollingTerm` is a residual ``r(q, u, tau, udot)`` under a Crocoddyl activation
(``ActivationModelWeightedQuad`` for a goal, ``ActivationModelWeightedQuadraticBarrier`` for a
margin): cost ``a(r)``, gradient ``R^T a'(r)``, Gauss-Newton Hessian ``R^T a''(r) R``.

* :class:`FrameTranslation`: a frame's world position against a target [m]
  (``J = (frame Jacobian, world-aligned, linear rows) S``).
* :class:`CenterOfMass`: the centre of mass's world position against a target [m]
  (``J = Jcom S``).
* :class:`BasePose`: the root origin's world position ``(x, y)`` and the heading, against a goal
  (the chart cannot carry a sideways offset, so the goal is read on ``q`` itself).  Jacobian by
  central differences along the chart (:data:`CHART_STEP`).
* :class:`GroundMargins`: for every wheel, the normal force above ``min_normal`` (no lift-off)
  and ``mu f_n - |(f_forward, f_lateral)|`` above zero (inside the friction cone), from the ground
  forces' affine map of the core (``forces = D_udot udot + D_tau tau + d``,
  :meth:`~krang_dyn.ocp.dynamics.RollingDynamics.contact_force_map`).  Its derivatives are
  ``D_udot Fx`` and ``D_udot Fu + D_tau`` plus the map's own change with the state at fixed
  ``(udot, tau)``, by central differences along the chart and the speeds.

* :class:`StateResidual`: ``state.diff(x_reference, x)`` (regularization,
  :func:`state_regularization`; joint limits under a barrier, :func:`joint_limits`).

Torque limits are the control bounds of ``SolverBoxFDDP``.
"""

from __future__ import annotations

from typing import Any

import crocoddyl
import numpy as np
import pinocchio as pin

from krang_dyn import checks
from krang_dyn.errors import InvalidInputError, InvalidTypeError

CHART_STEP = 1e-6
"""Central-difference step along the chart [m or rad] and in the speeds [m/s or rad/s]."""
FRICTION_SMOOTHING = 1e-3
"""``|f_t|`` is taken as ``sqrt(f_forward^2 + f_lateral^2 + eps^2)`` [N], differentiable at zero."""


class RollingTerm:
    """A residual under a Crocoddyl activation (see the module); subclasses give ``residual`` and ``jacobians``.

    Args:
        activation: a ``crocoddyl.ActivationModelAbstract`` of the residual's size.
        running, terminal: on which nodes the term counts.
    """

    needs_kinematics = True
    """Whether :meth:`residual` reads the frame placements and :meth:`jacobians` the joint Jacobians.

    True unless a term says otherwise (the built-in terms that read neither do), so that a
    new term finds them in ``data.pinocchio``."""
    needs_com = False
    """Whether the action model must compute the centre of mass before :meth:`residual`."""
    depends_on_torque = False
    """Whether the residual depends on the torques (else ``Ru`` is zero and skipped)."""

    def __init__(self, activation: crocoddyl.ActivationModelAbstract, running: bool = True, terminal: bool = True):
        self.activation = activation
        self.running = running
        self.terminal = terminal

    def create_data(self) -> Any:
        """The activation's data (and whatever the term keeps between ``calc`` and ``calc_diff``)."""
        return self.activation.createData()

    def active(self, terminal: bool) -> bool:
        """Whether the term counts on this node."""
        return self.terminal if terminal else self.running

    def residual(self, model: Any, data: Any, q: np.ndarray, u: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """The residual, shape ``(activation.nr,)`` (``data.pinocchio`` has the placements, ``data.xout`` udot)."""
        raise NotImplementedError

    def jacobians(
        self,
        model: Any,
        data: Any,
        q: np.ndarray,
        u: np.ndarray,
        tau: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        """``(d r / d x, d r / d tau)`` on the chart, shapes ``(nr, 2 n_speeds)``, ``(nr, n_torques)``.

        After :meth:`residual`, with ``data.Fx``, ``data.Fu`` and the joint Jacobians in ``data.pinocchio``.
        """
        raise NotImplementedError

    def calc(self, term_data: Any, model, data, q, u, tau, terminal: bool) -> float:
        """The term's cost at one node."""
        if not self.active(terminal):
            return 0.0
        r = self.residual(model, data, q, u, tau)
        term_data.r = r
        self.activation.calc(term_data, r)
        return float(term_data.a_value)

    def activation_derivatives(self, term_data: Any, terminal: bool) -> tuple[np.ndarray, np.ndarray] | None:
        """The activation's gradient ``Ar`` and the diagonal of ``Arr`` at :meth:`calc`'s residual.

        None where the term adds nothing to ``calcDiff``: inactive at this node, or a margin not
        reached (both zero).
        """
        if not self.active(terminal):
            return None
        self.activation.calcDiff(term_data, term_data.r)
        Ar, curvature = term_data.Ar, np.diagonal(term_data.Arr)
        if not (Ar.any() or curvature.any()):
            return None
        return Ar, curvature

    def calc_diff(self, term_data: Any, model, data, q, u, tau, terminal: bool, out) -> None:
        """Add the term's ``(Lx, Lu, Lxx, Lxu, Luu)`` at one node to ``out`` (after :meth:`calc`).

        The activations used here (Crocoddyl's weighted quadratic and quadratic barrier) have a
        diagonal ``Arr``: the Hessian is ``(Rx^T * diag) Rx``.
        """
        derivatives = self.activation_derivatives(term_data, terminal)
        if derivatives is None:
            return
        Ar, curvature = derivatives
        Lx, Lu, Lxx, Lxu, Luu = out
        Rx, Ru = self.jacobians(model, data, q, u, tau)
        weighted = Rx.T * curvature
        Lx += Rx.T @ Ar
        Lxx += weighted @ Rx
        if self.depends_on_torque and not terminal:
            Lu += Ru.T @ Ar
            Lxu += weighted @ Ru
            Luu += (Ru.T * curvature) @ Ru


class FrameTranslation(RollingTerm):
    """A frame's world position against ``target`` [m], weighted per axis.

    Args:
        model: the robot's full Pinocchio model.  frame: a frame name or id.
        target: world position, shape ``(3,)`` [m].
        weights: of ``(x, y, z)``.  running, terminal: on which nodes it counts.
    """

    needs_kinematics = True

    def __init__(
        self, model: pin.Model, frame: str | int, target, weights=(1.0, 1.0, 1.0), running=False, terminal=True
    ):
        self.frame_id = _frame_id(model, frame)
        self.target = checks.vector(target, 3, "target")
        super().__init__(crocoddyl.ActivationModelWeightedQuad(checks.vector(weights, 3, "weights")), running, terminal)

    def residual(self, model, data, q, u, tau) -> np.ndarray:
        """The residual (see the class)."""
        return data.pinocchio.oMf[self.frame_id].translation - self.target

    def jacobians(self, model, data, q, u, tau):
        """``(d r / d x, d r / d tau)`` on the chart (see the class)."""
        J = pin.getFrameJacobian(model.rolling_state.model, data.pinocchio, self.frame_id, pin.LOCAL_WORLD_ALIGNED)
        n = model.dynamics.n_speeds
        Rx = np.zeros((3, 2 * n))
        Rx[:, :n] = J[:3] @ model.dynamics.speed_map(q)
        return Rx, np.zeros((3, model.nu))


class CenterOfMass(RollingTerm):
    """The centre of mass's world position against ``target`` [m], weighted per axis."""

    needs_kinematics = True
    needs_com = True

    def __init__(self, target, weights=(1.0, 1.0, 1.0), running=False, terminal=True):
        self.target = checks.vector(target, 3, "target")
        super().__init__(crocoddyl.ActivationModelWeightedQuad(checks.vector(weights, 3, "weights")), running, terminal)

    def residual(self, model, data, q, u, tau) -> np.ndarray:
        """The residual (see the class)."""
        return data.pinocchio.com[0] - self.target

    def jacobians(self, model, data, q, u, tau):
        """``(d r / d x, d r / d tau)`` on the chart (see the class)."""
        Jcom = pin.jacobianCenterOfMass(model.rolling_state.model, data.pinocchio, q, False)
        n = model.dynamics.n_speeds
        Rx = np.zeros((3, 2 * n))
        Rx[:, :n] = Jcom @ model.dynamics.speed_map(q)
        return Rx, np.zeros((3, model.nu))


def _frame_id(model: pin.Model, frame: str | int) -> int:
    if isinstance(frame, str):
        if not model.existFrame(frame):
            raise InvalidInputError("frame", "a frame of the robot's model", repr(frame))
        return int(model.getFrameId(frame))
    if isinstance(frame, bool) or not isinstance(frame, int | np.integer):
        raise InvalidTypeError("frame", "a frame name or id", type(frame).__name__)
    index = int(frame)
    if not 0 <= index < model.nframes:
        raise InvalidInputError("frame", f"a frame id in [0, {model.nframes})", str(index))
    return index


class BasePose(RollingTerm):
    """The root origin's world ``(x, y)`` [m] and the heading [rad] against a goal (heading error wrapped).

    Args:
        robot_dynamics: the :class:`~krang_dyn.ocp.dynamics.RollingDynamics`.
        x, y, heading: the goal; ``None`` leaves that entry out (weight 0).
        weights: of ``(x, y, heading)`` in the activation ``0.5 sum w_i r_i^2``.
    """

    needs_kinematics = False

    def __init__(
        self,
        robot_dynamics,
        x: float | None,
        y: float | None,
        heading: float | None,
        weights: tuple[float, float, float] = (1.0, 1.0, 1.0),
        running: bool = False,
        terminal: bool = True,
    ) -> None:
        robot = robot_dynamics.robot
        if robot is None:
            raise InvalidInputError("robot_dynamics", "a rolling robot's dynamics (a base to move)", "a fixed base")
        goal = [
            None if g is None else checks.real(g, name)
            for g, name in zip((x, y, heading), ("x", "y", "heading"), strict=True)
        ]
        self.goal = np.array([0.0 if g is None else g for g in goal])
        w = np.array([0.0 if g is None else float(wi) for g, wi in zip(goal, weights, strict=True)])
        super().__init__(crocoddyl.ActivationModelWeightedQuad(w), running, terminal)
        self.robot = robot
        self.dynamics = robot_dynamics
        self.names = (*robot.position_coordinates, robot.heading_coordinate)

    def pose(self, q: np.ndarray) -> np.ndarray:
        """``(x, y, heading)`` of ``q``."""
        return np.array([self.robot.coordinate(q, name) for name in self.names])

    def residual(self, model, data, q, u, tau) -> np.ndarray:
        """The residual (see the class)."""
        r = self.pose(q) - self.goal
        r[2] = (r[2] + np.pi) % (2 * np.pi) - np.pi
        return r

    def jacobians(self, model, data, q, u, tau):
        """``(d r / d x, d r / d tau)`` on the chart (see the class)."""
        n = self.dynamics.n_speeds
        Rx = np.zeros((3, 2 * n))
        for k in range(n):
            e = np.zeros(n)
            e[k] = CHART_STEP
            change = self.pose(self.dynamics.move(q, e)) - self.pose(self.dynamics.move(q, -e))
            change[2] = (change[2] + np.pi) % (2 * np.pi) - np.pi
            Rx[:, k] = change / (2 * CHART_STEP)
        return Rx, np.zeros((3, self.dynamics.n_torques))


def ground_margin_arguments(robot_dynamics, min_normal: float, mu: float) -> tuple[int, float, float]:
    """``(n_wheels, min_normal, mu)`` checked for the ground margins, as a penalty or as constraints.

    Raises:
        InvalidInputError: a robot without wheels, a non-real ``min_normal``, a ``mu`` not positive.
    """
    n_wheels = robot_dynamics.robot.n_wheels if robot_dynamics.robot is not None else 0
    if n_wheels == 0:
        raise InvalidInputError("robot_dynamics", "a robot on wheels", "a fixed base")
    return n_wheels, checks.real(min_normal, "min_normal"), checks.positive(mu, "mu")


class GroundMargins(RollingTerm):
    """No lift-off and no slip, as margins under a barrier (see the module).

    Residual per wheel ``(f_n - min_normal, mu f_n - |f_t|)`` [N], bounded below by 0.

    Args:
        robot_dynamics: the :class:`~krang_dyn.ocp.dynamics.RollingDynamics`.
        weight: of both margins [1 / N^2].
        min_normal: the smallest normal force wanted [N].
        mu: the friction coefficient the cone is drawn with.
    """

    needs_kinematics = False

    depends_on_torque = True

    def __init__(self, robot_dynamics, weight: float = 1.0, min_normal: float = 0.0, mu: float = 0.5) -> None:
        self.dynamics = robot_dynamics
        self.n_wheels, self.min_normal, self.mu = ground_margin_arguments(robot_dynamics, min_normal, mu)
        n_wheels = self.n_wheels
        bounds = crocoddyl.ActivationBounds(np.zeros(2 * n_wheels), np.full(2 * n_wheels, np.inf))
        super().__init__(
            crocoddyl.ActivationModelWeightedQuadraticBarrier(bounds, np.full(2 * n_wheels, float(weight))),
            running=True,
            terminal=False,
        )

    def forces(self, q: np.ndarray, u: np.ndarray, tau: np.ndarray, udot: np.ndarray) -> np.ndarray:
        """The ground forces, shape ``(3 n_wheels,)``, wheel-major (forward, lateral, normal) [N]."""
        D_udot, D_tau, d = self.dynamics.contact_force_map(q, u)
        return D_udot @ udot + D_tau @ tau + d

    def margins(self, f: np.ndarray) -> np.ndarray:
        """``(f_n - min_normal, mu f_n - |f_t|)`` per wheel, from the forces ``f``."""
        f = f.reshape(self.n_wheels, 3)
        tangential = np.sqrt(f[:, 0] ** 2 + f[:, 1] ** 2 + FRICTION_SMOOTHING**2)
        return np.column_stack([f[:, 2] - self.min_normal, self.mu * f[:, 2] - tangential]).ravel()

    def margins_jacobian(self, f: np.ndarray) -> np.ndarray:
        """``d margins / d f``, shape ``(2 n_wheels, 3 n_wheels)``."""
        f = f.reshape(self.n_wheels, 3)
        J = np.zeros((2 * self.n_wheels, 3 * self.n_wheels))
        for w, (ff, fl, _) in enumerate(f):
            norm = np.sqrt(ff**2 + fl**2 + FRICTION_SMOOTHING**2)
            J[2 * w, 3 * w + 2] = 1.0
            J[2 * w + 1, 3 * w : 3 * w + 3] = (-ff / norm, -fl / norm, self.mu)
        return J

    def residual(self, model, data, q, u, tau) -> np.ndarray:
        """The residual (see the class)."""
        return self.margins(self.forces(q, u, tau, data.xout))

    def jacobians(self, model, data, q, u, tau):
        """``(d r / d x, d r / d tau)`` on the chart (see the class)."""
        f, Fx, Fu = force_jacobians(self.dynamics, data, q, u, tau)
        J = self.margins_jacobian(f)
        return J @ Fx, J @ Fu


def force_jacobians(dynamics, data, q, u, tau) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The ground forces of a knot and their derivatives on the chart (see :class:`GroundMargins`).

    Args:
        dynamics: the :class:`~krang_dyn.ocp.dynamics.RollingDynamics`.
        data: the knot's action data after ``calc`` and the dynamics' derivatives (``xout``,
            ``Fx``, ``Fu``).
        q, u, tau: the knot's configuration, speeds and torques.

    Returns:
        ``(f, d f / d x, d f / d tau)``, shapes ``(3 n_wheels,)``, ``(3 n_wheels, 2 n_speeds)``,
        ``(3 n_wheels, n_torques)``, rows wheel-major (forward, lateral, normal) [N].
    """
    n = dynamics.n_speeds
    udot = data.xout
    D_udot, D_tau, d = dynamics.contact_force_map(q, u)
    f = D_udot @ udot + D_tau @ tau + d

    def forces(q_, u_):
        D_udot_, D_tau_, d_ = dynamics.contact_force_map(q_, u_)
        return D_udot_ @ udot + D_tau_ @ tau + d_

    Fx = D_udot @ data.Fx
    for k in range(n):  # the map's own change, at fixed (udot, tau)
        e = np.zeros(n)
        e[k] = CHART_STEP
        Fx[:, k] += (forces(dynamics.move(q, e), u) - forces(dynamics.move(q, -e), u)) / (2 * CHART_STEP)
        Fx[:, n + k] += (forces(q, u + e) - forces(q, u - e)) / (2 * CHART_STEP)
    Fu = D_udot @ data.Fu + D_tau
    return f, Fx, Fu


class StateResidual(RollingTerm):
    """``state.diff(x_reference, x)`` (chart displacement, speeds' change) under an activation.

    Crocoddyl's ``ResidualModelState`` takes any state other than its multibody one for a
    vector space (its cost gradient is the activation's, ``Jdiff`` unused), so the rolling
    state's residual is computed here: ``Rx = state.Jdiff(x_reference, x, second)``.

    Args:
        state: the :class:`~krang_dyn.ocp.state.RollingState`.
        reference: ``x_reference``, shape ``(nq + n_speeds,)``.
        activation: a Crocoddyl activation of ``2 n_speeds`` entries.
    """

    needs_kinematics = False

    def __init__(self, state, reference, activation: crocoddyl.ActivationModelAbstract, running=True, terminal=True):
        self.state = state
        self.reference = checks.vector(reference, state.nx, "reference")
        self._q_reference = self.reference[: state.model.nq]
        if activation.nr != state.ndx:
            raise InvalidInputError("activation", f"an activation of {state.ndx} entries", f"{activation.nr}")
        super().__init__(activation, running, terminal)

    def residual(self, model, data, q, u, tau) -> np.ndarray:
        """The residual (see the class)."""
        return self.state.diff(self.reference, np.concatenate([q, u]))

    def jacobians(self, model, data, q, u, tau):
        """``(d r / d x, d r / d tau)`` on the chart (see the class)."""
        Rx = self.state.Jdiff(self.reference, np.concatenate([q, u]), crocoddyl.Jcomponent.second)
        return Rx, np.zeros((self.state.ndx, model.nu))

    def calc_diff(self, term_data: Any, model, data, q, u, tau, terminal: bool, out) -> None:
        """:meth:`RollingTerm.calc_diff` on the residual's blocks: ``Rx = [[D, 0], [0, I]]``.

        ``D`` the chart block of ``Jdiff`` (:meth:`~krang_dyn.ocp.state.RollingState.Jdiff_configuration`):
        the gradient is ``(D^T Ar_delta, Ar_u)`` and the Gauss-Newton Hessian
        ``diag(D^T C_delta D, C_u)``, the dense products' numbers without their zero blocks.
        """
        derivatives = self.activation_derivatives(term_data, terminal)
        if derivatives is None:
            return
        Ar, curvature = derivatives
        Lx, _, Lxx, _, _ = out
        n = self.state.n_speeds
        D = self.state.Jdiff_configuration(self._q_reference, q, pin.ARG1)
        Lx[:n] += D.T @ Ar[:n]
        Lx[n:] += Ar[n:]
        Lxx[:n, :n] += (D.T * curvature[:n]) @ D
        speeds = np.arange(n, 2 * n)
        Lxx[speeds, speeds] += curvature[n:]


def state_regularization(state, reference, weights, running=True, terminal=True) -> StateResidual:
    """:class:`StateResidual` under ``0.5 sum w_i r_i^2`` (``weights``, shape ``(2 n_speeds,)``)."""
    weights = checks.vector(weights, state.ndx, "weights")
    return StateResidual(state, reference, crocoddyl.ActivationModelWeightedQuad(weights), running, terminal)


def joint_limits(state, speeds, weight: float = 1.0, margin: float = 0.0) -> StateResidual:
    """The joints' position limits: :class:`StateResidual` from the neutral under a weighted quadratic barrier.

    The residual is ``state.diff(x_neutral, x)``: on the speeds' own rows, each joint's angle
    (or travel) from Pinocchio's neutral configuration; the bounds are the model's limits on
    the given speeds (continuous joints have none), unbounded elsewhere.

    Args:
        state: the :class:`~krang_dyn.ocp.state.RollingState`.
        speeds: speed indices of the limited joints.
        weight: of every bounded row.
        margin: how far inside each limit the barrier starts [rad or m] (a barrier is a
            penalty: the plan may go slightly past where it starts).
    """
    margin = checks.real(margin, "margin")
    model = state.model
    n = state.n_speeds
    reader = state.reader(state.q_reference)
    lower, upper, weights = np.full(2 * n, -np.inf), np.full(2 * n, np.inf), np.zeros(2 * n)
    for k in speeds:
        row = int(np.flatnonzero(reader[k])[0])
        joint = next(j for j in range(1, model.njoints) if model.idx_vs[j] <= row < model.idx_vs[j] + model.nvs[j])
        if model.nqs[joint] != model.nvs[joint]:  # a continuous joint: no limit
            continue
        qi = model.idx_qs[joint] + row - model.idx_vs[joint]
        lower[k], upper[k] = model.lowerPositionLimit[qi] + margin, model.upperPositionLimit[qi] - margin
        weights[k] = weight
    neutral = np.concatenate([pin.neutral(model), np.zeros(n)])
    activation = crocoddyl.ActivationModelWeightedQuadraticBarrier(crocoddyl.ActivationBounds(lower, upper), weights)
    return StateResidual(state, neutral, activation)
