"""The right-hand side of a run and the two integrators that step it.

State: the configuration ``q`` (Pinocchio, shape ``(model.nq,)``) and the
speeds ``u`` (shape ``(n_speeds,)``); ``udot`` from the constrained forward
dynamics (``robot.core.forward_dynamics``), positions by the rolling
kinematics ``v = S(q) u`` (``robot.core.velocity``).  On a two-wheeled base
``S`` and the input matrix ``B = S^T B_full`` are constant and read once; on
the general path (wheels anywhere, :mod:`krang_dyn.model.rolling_contacts`)
``S(q)`` is evaluated at every stage, and after every step
``robot.core.constrain`` puts the wheels back on the ground and the speeds
back on the set-aside rolling rows (:class:`Step` keeps the height drift it
removed).

Both integrators work on a local chart, so the unit quaternion and the
``(cos, sin)`` pairs stay exact:

* :func:`rk4_step`: classical fixed-step Runge-Kutta on the chart
  ``q = q_n (+) xi`` (Pinocchio's ``integrate`` on the tangent ``xi``, ``nv``
  entries) centred at the step's start.  The chart's velocity is
  ``xidot = dDifference(q_n, q) S(q) u``; that factor is block diagonal by joint
  and the identity for every joint but the root (planar: its 3 x 3 block, the
  identity unless the heading changes; free flyer: its 6 x 6 block), and keeping
  it makes the scheme fourth order on the manifold (positions following plain
  stage speeds would be second order whenever the root turns).
* :func:`adaptive_step`: ``scipy.integrate.solve_ivp`` (DOP853 by default) on
  the same chart over one sample interval, where the controller is also
  sampled: a zero-order hold is a discontinuity the adaptive stepper must not
  straddle.

The actuator and external work are integrated with the state (same stages), so
``energy - energy[0] = work_actuators + work_external`` holds to integration
accuracy (the rolling constraints do no work).

Where ideal rolling cannot go on (a wheel lying flat; after a step, wheels that
cannot be put back on the ground or speeds that only an impulse would put back on
the rolling rows) the model raises :class:`~krang_dyn.errors.RollingContactError`;
:class:`Dynamics` and :func:`constrain` pass it on as :class:`ContactLoss`, with the
time of the evaluation, which the simulator turns into a ``slip`` event.  Where a
wrench function or an environment element raises or returns what the run cannot use, :class:`Dynamics` raises
:class:`CallFailure`, which the simulator turns into a
:class:`~krang_dyn.errors.SimulationError` carrying the samples before it.

Nothing here checks its inputs: :func:`krang_dyn.sim.simulate.simulate`
validates everything once before the first step.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import NamedTuple

import numpy as np
import pinocchio as pin
import scipy.integrate

from krang_dyn import checks
from krang_dyn.errors import InvalidInputError, RollingContactError, SimulationError
from krang_dyn.model.robot import WheeledRobot

WrenchFunction = Callable[[float], np.ndarray]


class ContactLoss(Exception):  # noqa: N818 -- not an error of the caller's: the run's end, as an event
    """The rolling contacts could not hold at time ``t`` [s]; ``error`` says why."""

    def __init__(self, t: float, error: RollingContactError) -> None:
        super().__init__(str(error))
        self.t = t
        self.error = error


class CallFailure(Exception):  # noqa: N818 -- the run's end, not an error of its own: simulate turns it into one
    """Code the run calls (``source``, e.g. ``"controller"``, ``"wrenches['left']"``) failed at ``t`` [s].

    ``error`` is the cause: the exception it raised, or the named error about what it returned.
    """

    def __init__(self, t: float, source: str, error: Exception) -> None:
        message = (
            str(error) if isinstance(error, InvalidInputError) else f"{source} raised {type(error).__name__}: {error}"
        )
        super().__init__(message)
        self.t = t
        self.source = source
        self.error = error
        self.message = message


_FLOAT64 = np.dtype(np.float64)


class Stage(NamedTuple):
    """What the right-hand side found at one ``(t, q, u)``.

    Attributes:
        udot: shape ``(n_speeds,)``.
        velocity: Pinocchio's velocity ``v = S(q) u``, shape ``(model.nv,)``.
        actuator_power, external_power: ``u^T B tau`` and ``u^T J^T w`` [W].
        wrenches: the nonzero wrenches applied, ``(frame id, (6,))`` pairs, world-aligned
            at the frame origin (time functions and environment together).
        environment: the environment's wrenches by frame name, summed over elements.
    """

    udot: np.ndarray
    velocity: np.ndarray
    actuator_power: float
    external_power: float
    wrenches: list[tuple[int, np.ndarray]]
    environment: dict[str, np.ndarray]


def constant_speed_map(robot: WheeledRobot) -> np.ndarray | None:
    """``S`` if the robot's speed map is constant (a two-wheeled base), else None (``S(q)``).

    The model hands out its constant speed map read-only and a configuration's ``S(q)`` as a
    fresh array.
    """
    S = robot.core.speed_map(robot.reference_configuration)
    return None if S.flags.writeable else S


class Dynamics:
    """``udot(t, q, u)`` under the held torques, the wrench functions and the environment.

    Args:
        robot: the robot.
        wrench_functions: ``(frame id, key, f(t) -> (6,))``, keys already resolved to frames.
        environment: elements with ``wrenches(robot, t, q, u) -> {frame name: (6,)}``.

    Attributes:
        speed_map: the constant ``S`` (two-wheeled base), or None where ``S(q)`` varies.
        root: a model of the root joint alone, for the chart (:func:`chart_velocity`).
    """

    def __init__(
        self,
        robot: WheeledRobot,
        wrench_functions: Sequence[tuple[int, str, WrenchFunction]] = (),
        environment: Sequence = (),
    ) -> None:
        self.robot = robot
        self.model = robot.model
        self.root = _root_model(robot.model)
        self.root_nq, self.root_nv = self.root.nq, self.root.nv
        self.core = robot.core  # the robot's unchecked terms: one of its evaluators
        self.speed_map = constant_speed_map(robot)
        if self.speed_map is not None:
            self.speed_map_t = np.ascontiguousarray(self.speed_map.T)
            self.input_matrix = robot.core.input_matrix(robot.reference_configuration)
        self.full_input_matrix = robot.full_input_matrix
        self.wrench_functions = list(wrench_functions)
        self.environment = list(environment)
        self._plain = not self.wrench_functions and not self.environment  # no wrench at any stage
        self._constant_plain = self._plain and self.speed_map is not None
        self._S: np.ndarray = self.speed_map if self.speed_map is not None else np.zeros((0, 0))  # for that case
        # The frame Jacobians of applied wrenches run in this data; a plain run never needs it.
        self.data = None if self._plain else robot.model.createData()
        self._frame_ids: dict[str, int] = {}
        self.tau = np.zeros(robot.n_torques)
        self._set_forces()
        self.rk4_weights: dict[float, np.ndarray] = {}  # by step length (a run has one or two)
        self.plain = self._constant_plain
        """A constant ``S`` and no wrench at any stage: :func:`plain_rk4_step` steps it."""
        self.chart = np.empty((4, self.model.nv))  # plain_rk4_step's four chart velocities
        # what the compiled edge's rk4_step calls and reads (_edge.pyi)
        self.rk4_context = (
            self.model,
            self.root,
            pin.integrate,
            pin.dDifference,
            pin.ARG1,
            np.ascontiguousarray(self._S),
            self.root_nq,
            self.root_nv,
        )

    def set_torques(self, tau: np.ndarray) -> None:
        """Hold ``tau`` (shape ``(n_torques,)``, checked by the caller) until the next call."""
        self.tau = tau
        self._set_forces()

    def _set_forces(self) -> None:
        if self.speed_map is not None:  # B tau once per hold
            self.input_forces = self.input_matrix.dot(self.tau)
        else:  # B_full tau once per hold; B(q) tau = S(q)^T B_full tau at each stage
            self.full_forces = self.full_input_matrix.dot(self.tau)

    def __call__(self, t: float, q: np.ndarray, u: np.ndarray) -> Stage:
        """The right-hand side at ``(t, q, u)`` under the held torques (see :class:`Stage`).

        Raises:
            ContactLoss: ideal rolling cannot describe this state (a wheel lying flat).
        CallFailure: a wrench function or an environment element raised, or returned what
            :func:`krang_dyn.checks.vector` refuses.
        """
        if self._constant_plain:  # the common case, four times a step: S constant, nothing to add to the torques
            forces = self.input_forces
            return Stage(self.core.forward_dynamics(q, u, forces), self._S.dot(u), float(u.dot(forces)), 0.0, [], {})
        try:
            S = self.speed_map
            if S is not None:
                S_t = self.speed_map_t
                input_forces = self.input_forces
            else:
                S = self.core.speed_map(q)
                S_t = S.T
                input_forces = S_t.dot(self.full_forces)
            v = S.dot(u)
            if self._plain:
                return Stage(self.core.forward_dynamics(q, u, input_forces), v, float(u.dot(input_forces)), 0.0, [], {})
            wrenches: list[tuple[int, np.ndarray]] = []
            for frame_id, key, function in self.wrench_functions:
                try:
                    w = function(t)
                except Exception as error:  # the user's code: the run ends, its samples kept
                    raise CallFailure(t, f"wrenches[{key!r}]", error) from error
                # the dtype first: a complex dot product is no float for isfinite, a boolean one is
                if (
                    type(w) is not np.ndarray
                    or w.dtype is not _FLOAT64
                    or w.shape != (6,)
                    or not math.isfinite(w.dot(w))
                ):
                    w = self._checked(w, f"wrenches[{key!r}]({t})", t)
                if w.any():  # a zero wrench changes nothing: skip its Jacobian
                    wrenches.append((frame_id, w))
            environment = self._environment(t, q, u) if self.environment else {}
            for frame, w in environment.items():
                if w.any():
                    wrenches.append((self._frame_ids[frame], w))
            forces = input_forces
            external_power = 0.0
            if wrenches:
                full = np.zeros(self.model.nv)
                for frame_id, w in wrenches:
                    full += pin.computeFrameJacobian(self.model, self.data, q, frame_id, pin.LOCAL_WORLD_ALIGNED).T.dot(
                        w
                    )
                generalized = S_t.dot(full)  # J^T w once per stage: dynamics and power share it
                forces = forces + generalized
                external_power = float(generalized.dot(u))
            udot = self.core.forward_dynamics(q, u, forces)
            return Stage(udot, v, float(u.dot(input_forces)), external_power, wrenches, environment)
        except RollingContactError as error:
            raise ContactLoss(t, error) from error

    def _environment(self, t: float, q: np.ndarray, u: np.ndarray) -> dict[str, np.ndarray]:
        total: dict[str, np.ndarray] = {}
        for k, element in enumerate(self.environment):
            source = f"environment[{k}].wrenches(...)"
            try:
                given = element.wrenches(self.robot, t, q, u)
                checks.mapping(given, source)
            except Exception as error:  # the user's code, or what it returned
                raise CallFailure(t, source, error) from error
            for frame, w in given.items():
                if frame not in self._frame_ids:  # each frame name is resolved once per run
                    if not isinstance(frame, str) or not self.model.existFrame(frame):
                        unknown = InvalidInputError(source, "keys that are frame names of the model", repr(frame))
                        raise CallFailure(t, source, unknown) from unknown
                    self._frame_ids[frame] = self.model.getFrameId(frame)
                if (
                    type(w) is not np.ndarray
                    or w.dtype is not _FLOAT64
                    or w.shape != (6,)
                    or not math.isfinite(w.dot(w))
                ):
                    w = self._checked(w, f"environment[{k}].wrenches(...)[{frame!r}]", t)
                total[frame] = total[frame] + w if frame in total else w
        return total

    @staticmethod
    def _checked(value, name: str, t: float) -> np.ndarray:
        try:
            return checks.vector(value, 6, name)
        except InvalidInputError as error:  # the simulation's time helps find the bad sample
            timed = type(error)(error.argument, error.expected, error.got, detail=f"at t = {t:.6g} s")
            raise CallFailure(t, name, timed) from timed


def _root_model(model: pin.Model) -> pin.Model:
    """A model of the root joint alone (planar: ``nq = 4``, ``nv = 3``; free flyer: 7, 6)."""
    root = pin.Model()
    root.addJoint(0, model.joints[1], pin.SE3.Identity(), "root")
    return root


def chart_velocity(dynamics: Dynamics, base: np.ndarray, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``dDifference(base, q) v``, in place in ``v`` (a fresh array) and returned.

    ``base`` is the root's part of the chart's centre, shape ``(root_nq,)``; ``q`` a full configuration.
    """
    # dDifference is block diagonal by joint and the identity for every joint but the root
    # (revolute, continuous and prismatic joints are flat), so only the root's block is computed.
    nq, nv = dynamics.root_nq, dynamics.root_nv
    v[:nv] = pin.dDifference(dynamics.root, base, q[:nq], pin.ARG1).dot(v[:nv])
    return v


def rk4_step(
    dynamics: Dynamics, t: float, q: np.ndarray, u: np.ndarray, dt: float, first: Stage | None = None
) -> tuple[np.ndarray, np.ndarray, float, float, Stage]:
    """One RK4 step of ``dt`` from ``(t, q, u)`` (before :meth:`constrain`).

    Returns:
        ``(q_next, u_next, actuator work [J], external work [J], first stage)``; the
        first stage (at ``(t, q, u)``) is what the recorder stores for the sample.

    Raises:
        ContactLoss: at a stage where ideal rolling cannot describe the state.
    """
    # This runs once a step on vectors of ~20 entries, where a numpy call costs more than its
    # arithmetic: hence .dot rather than @ (half the cost here) and each weighted sum as one product.
    model = dynamics.model
    integrate = pin.integrate
    half = 0.5 * dt
    base = q[: dynamics.root_nq]
    s1 = dynamics(t, q, u) if first is None else first
    x1 = s1.velocity  # chart velocity at the chart's centre is v itself
    u2 = u + half * s1.udot
    q2 = integrate(model, q, half * x1)
    s2 = dynamics(t + half, q2, u2)
    x2 = chart_velocity(dynamics, base, q2, s2.velocity)
    u3 = u + half * s2.udot
    q3 = integrate(model, q, half * x2)
    s3 = dynamics(t + half, q3, u3)
    x3 = chart_velocity(dynamics, base, q3, s3.velocity)
    u4 = u + dt * s3.udot
    q4 = integrate(model, q, dt * x3)
    s4 = dynamics(t + dt, q4, u4)
    x4 = chart_velocity(dynamics, base, q4, s4.velocity)
    sixth = dt / 6
    weights = dynamics.rk4_weights.get(dt)
    if weights is None:  # once per step length: dt/6 (k1 + 2 k2 + 2 k3 + k4)
        weights = dynamics.rk4_weights[dt] = np.array((sixth, 2.0 * sixth, 2.0 * sixth, sixth))
    q_next = integrate(model, q, weights.dot(np.array((x1, x2, x3, x4))))
    u_next = u + weights.dot(np.array((s1.udot, s2.udot, s3.udot, s4.udot)))
    work = sixth * (s1.actuator_power + 2 * s2.actuator_power + 2 * s3.actuator_power + s4.actuator_power)
    external = sixth * (s1.external_power + 2 * s2.external_power + 2 * s3.external_power + s4.external_power)
    return q_next, u_next, work, external, s1


def plain_rk4_step(
    dynamics: Dynamics, q: np.ndarray, u: np.ndarray, dt: float, first: Stage
) -> tuple[np.ndarray, np.ndarray, float]:
    """:func:`rk4_step` where ``dynamics.plain``: a constant ``S`` and no wrench at any stage.

    The same scheme and stages with fewer numpy calls: no :class:`Stage` per stage, the chart
    velocities written into one preallocated ``(4, nv)`` array, the stage powers ``u_k . B tau``
    from one product of the stage accelerations with ``B tau`` (``u_k = u + c_k udot_{k-1}``).

    Returns:
        ``(q_next, u_next, actuator work [J])`` (nothing to constrain on a two-wheeled base).
    """
    model, root, forces = dynamics.model, dynamics.root, dynamics.input_forces
    stepped = dynamics.core.edge.rk4_step(q, u, forces, dt, first.udot, first.velocity, dynamics.rk4_context)
    if stepped is not None:  # the same stages and sums in C (the quasi-velocity path's compiled edge)
        return stepped
    integrate, forward, S, X = pin.integrate, dynamics.core.forward_dynamics, dynamics._S, dynamics.chart
    nq, nv = dynamics.root_nq, dynamics.root_nv
    base = q[:nq]
    half = 0.5 * dt
    k1 = first.udot
    X[0] = first.velocity  # chart velocity at the chart's centre is v itself
    u2 = u + half * k1
    q2 = integrate(model, q, half * first.velocity)
    k2 = forward(q2, u2, forces)
    x = X[1]
    S.dot(u2, out=x)
    x[:nv] = pin.dDifference(root, base, q2[:nq], pin.ARG1).dot(x[:nv])
    u3 = u + half * k2
    q3 = integrate(model, q, half * x)
    k3 = forward(q3, u3, forces)
    x = X[2]
    S.dot(u3, out=x)
    x[:nv] = pin.dDifference(root, base, q3[:nq], pin.ARG1).dot(x[:nv])
    u4 = u + dt * k3
    q4 = integrate(model, q, dt * x)
    k4 = forward(q4, u4, forces)
    x = X[3]
    S.dot(u4, out=x)
    x[:nv] = pin.dDifference(root, base, q4[:nq], pin.ARG1).dot(x[:nv])
    weights = dynamics.rk4_weights.get(dt)
    if weights is None:
        sixth = dt / 6
        weights = dynamics.rk4_weights[dt] = np.array((sixth, 2.0 * sixth, 2.0 * sixth, sixth))
    K = np.array((k1, k2, k3, k4))
    p1 = first.actuator_power
    a1, a2, a3, _ = K.dot(forces).tolist()
    work = dt / 6 * (p1 + 2 * (p1 + half * a1) + 2 * (p1 + half * a2) + (p1 + dt * a3))
    return integrate(model, q, weights.dot(X)), u + weights.dot(K), work


def adaptive_step(
    dynamics: Dynamics, t: float, q: np.ndarray, u: np.ndarray, dt: float, method: str, rtol: float, atol: float
) -> tuple[np.ndarray, np.ndarray, float, float]:
    """``solve_ivp`` over ``[t, t + dt]`` on the chart at ``q``: ``(q_next, u_next, works)`` (before constrain).

    Raises:
        SimulationError: ``solve_ivp`` failed.
        ContactLoss: at an evaluation where ideal rolling cannot describe the state.
    """
    model, nv, n = dynamics.model, dynamics.model.nv, len(u)
    base = q[: dynamics.root_nq]

    def rhs(time_: float, y: np.ndarray) -> np.ndarray:
        qi = pin.integrate(model, q, y[:nv])
        ui = y[nv : nv + n]
        stage = dynamics(time_, qi, ui)
        return np.concatenate(
            (
                chart_velocity(dynamics, base, qi, stage.velocity),
                stage.udot,
                (stage.actuator_power, stage.external_power),
            )
        )

    y0 = np.concatenate((np.zeros(nv), u, (0.0, 0.0)))
    solution = scipy.integrate.solve_ivp(rhs, (t, t + dt), y0, method=method, rtol=rtol, atol=atol)
    if not solution.success:
        raise SimulationError(f"solve_ivp failed: {solution.message}", t)
    y = solution.y[:, -1]
    return pin.integrate(model, q, y[:nv]), y[nv : nv + n].copy(), float(y[-2]), float(y[-1])


def constrain(dynamics: Dynamics, t: float, q: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """``(q, u, drift)`` after a step ending at ``t``: ``robot.core.constrain`` (identity on a two-wheeled base).

    ``drift`` is the largest contact height removed [m].

    Raises:
        ContactLoss: the wheels cannot be put back on the ground, or putting the speeds back on the
            rolling rows would take an impulse (``robot.core.constrain``).
    """
    try:
        return dynamics.core.constrain(q, u)
    except RollingContactError as error:
        raise ContactLoss(t, error) from error
