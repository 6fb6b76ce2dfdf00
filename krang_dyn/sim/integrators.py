"""The right-hand side of a run and the two integrators that step it.

State: the configuration ``q`` (Pinocchio, shape ``(model.nq,)``) and the
speeds ``u`` (shape ``(n_speeds,)``); ``udot`` from the constrained forward
dynamics, positions by the rolling kinematics (eqs. 8-11).

Both integrators work on a local chart, so the ``(cos, sin)`` pairs stay exact:

* :func:`rk4_step`: classical fixed-step Runge-Kutta on the chart
  ``q = q_n (+) xi`` (Pinocchio's ``integrate`` on the tangent ``xi``, ``nv``
  entries) centred at the step's start.  The chart's velocity is
  ``xidot = dDifference(q_n, q)  S u``; that factor is the identity except for
  the planar root while turning, and keeping it makes the scheme fourth order
  on the manifold (positions following plain stage speeds would be second
  order whenever the heading changes).
* :func:`adaptive_step`: ``scipy.integrate.solve_ivp`` (DOP853 by default) on
  the same chart over one sample interval, where the controller is also
  sampled: a zero-order hold is a discontinuity the adaptive stepper must not
  straddle.

The actuator and external work are integrated with the state (same stages), so
``energy - energy[0] = work_actuators + work_external`` holds to integration
accuracy.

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
from krang_dyn.errors import InvalidInputError, SimulationError
from krang_dyn.model.robot import WheeledRobot

WrenchFunction = Callable[[float], np.ndarray]


class Stage(NamedTuple):
    """What the right-hand side found at one ``(t, q, u)``.

    Attributes:
        udot: shape ``(n_speeds,)``.
        actuator_power, external_power: ``u^T B tau`` and ``u^T J^T w`` [W].
        wrenches: the nonzero wrenches applied, ``(frame id, (6,))`` pairs, world-aligned
            at the frame origin (time functions and environment together).
        environment: the environment's wrenches by frame name, summed over elements.
    """

    udot: np.ndarray
    actuator_power: float
    external_power: float
    wrenches: list[tuple[int, np.ndarray]]
    environment: dict[str, np.ndarray]


class Dynamics:
    """``udot(t, q, u)`` under the held torques, the wrench functions and the environment.

    Args:
        robot: the robot.
        wrench_functions: ``(frame id, key, f(t) -> (6,))``, keys already resolved to frames.
        environment: elements with ``wrenches(robot, t, q, u) -> {frame name: (6,)}``.
    """

    def __init__(self, robot: WheeledRobot, wrench_functions: Sequence[tuple[int, str, WrenchFunction]] = (),
                 environment: Sequence = ()) -> None:
        self.robot = robot
        self.model = robot.model
        self.root = _root_model(robot.model)
        self.core = robot.core  # the robot's unchecked terms: the speed model, or the projection
        rest = robot.configuration()
        self.speed_map = robot.speed_map(rest)
        self.speed_map_t = np.ascontiguousarray(self.speed_map.T)
        self.input_matrix = robot.input_matrix(rest)
        self.wrench_functions = list(wrench_functions)
        self.environment = list(environment)
        self._plain = not self.wrench_functions and not self.environment  # no wrench at any stage
        # The frame Jacobians of applied wrenches run in this data; a plain run never needs it.
        self.data = None if self._plain else robot.model.createData()
        self._frame_ids: dict[str, int] = {}
        self.tau = np.zeros(robot.n_torques)
        self.input_forces = self.input_matrix.dot(self.tau)

    def set_torques(self, tau: np.ndarray) -> None:
        """Hold ``tau`` (shape ``(n_torques,)``, checked by the caller) until the next call."""
        self.tau = tau
        self.input_forces = self.input_matrix.dot(tau)

    def __call__(self, t: float, q: np.ndarray, u: np.ndarray) -> Stage:
        """The right-hand side at ``(t, q, u)`` under the held torques (see :class:`Stage`)."""
        if self._plain:  # the common case, four times a step: nothing to add to the torques
            forces = self.input_forces
            udot = self.core.forward_dynamics(q, u, forces)
            return Stage(udot, float(u.dot(forces)), 0.0, [], {})
        wrenches: list[tuple[int, np.ndarray]] = []
        for frame_id, key, function in self.wrench_functions:
            w = function(t)
            if type(w) is not np.ndarray or w.shape != (6,) or not math.isfinite(w.dot(w)):
                w = self._checked(w, f"wrenches[{key!r}]({t})", t)
            if w.any():  # a zero wrench changes nothing: skip its Jacobian
                wrenches.append((frame_id, w))
        environment = self._environment(t, q, u) if self.environment else {}
        for frame, w in environment.items():
            if w.any():
                wrenches.append((self._frame_ids[frame], w))
        forces = self.input_forces
        external_power = 0.0
        if wrenches:
            full = np.zeros(self.model.nv)
            for frame_id, w in wrenches:
                full += pin.computeFrameJacobian(self.model, self.data, q, frame_id, pin.LOCAL_WORLD_ALIGNED).T.dot(w)
            generalized = self.speed_map_t.dot(full)  # J^T w once per stage: dynamics and power share it
            forces = forces + generalized
            external_power = float(generalized.dot(u))
        udot = self.core.forward_dynamics(q, u, forces)
        return Stage(udot, float(u.dot(self.input_forces)), external_power, wrenches, environment)

    def _environment(self, t: float, q: np.ndarray, u: np.ndarray) -> dict[str, np.ndarray]:
        total: dict[str, np.ndarray] = {}
        for k, element in enumerate(self.environment):
            given = element.wrenches(self.robot, t, q, u)
            checks.mapping(given, f"environment[{k}].wrenches(...)")
            for frame, w in given.items():
                if frame not in self._frame_ids:  # each frame name is resolved once per run
                    if not isinstance(frame, str) or not self.model.existFrame(frame):
                        raise InvalidInputError(f"environment[{k}].wrenches(...)",
                                                       "keys that are frame names of the model", repr(frame))
                    self._frame_ids[frame] = self.model.getFrameId(frame)
                if type(w) is not np.ndarray or w.shape != (6,) or not math.isfinite(w.dot(w)):
                    w = self._checked(w, f"environment[{k}].wrenches(...)[{frame!r}]", t)
                total[frame] = total[frame] + w if frame in total else w
        return total

    @staticmethod
    def _checked(value, name: str, t: float) -> np.ndarray:
        try:
            return checks.vector(value, 6, name)
        except InvalidInputError as error:  # the simulation's time helps find the bad sample
            raise type(error)(error.argument, error.expected, error.got, detail=f"at t = {t:.6g} s") from None


def _root_model(model: pin.Model) -> pin.Model:
    """A model of the planar root joint alone (``nq = 4``, ``nv = 3``)."""
    root = pin.Model()
    root.addJoint(0, model.joints[1], pin.SE3.Identity(), "root")
    return root


def _chart_velocity(root: pin.Model, base: np.ndarray, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``dDifference(base, q) v``, in place in ``v`` (a fresh array) and returned.

    ``base`` is the root's part of the chart's centre, shape ``(4,)``; ``q`` a full configuration.
    """
    # dDifference is block diagonal by joint and the identity for every joint but the planar root
    # (revolute, continuous and prismatic joints are flat), so only the root's 3 x 3 block is computed.
    v[:3] = pin.dDifference(root, base, q[:4], pin.ARG1).dot(v[:3])
    return v


def rk4_step(dynamics: Dynamics, t: float, q: np.ndarray, u: np.ndarray, dt: float, first: Stage | None = None
             ) -> tuple[np.ndarray, np.ndarray, float, float, Stage]:
    """One RK4 step of ``dt`` from ``(t, q, u)``.

    Returns:
        ``(q_next, u_next, actuator work [J], external work [J], first stage)``; the
        first stage (at ``(t, q, u)``) is what the recorder stores for the sample.
    """
    # This runs once a step on vectors of ~20 entries, where a numpy call costs more than its
    # arithmetic: hence .dot rather than @ (half the cost here) and each weighted sum as one product.
    model, root, S = dynamics.model, dynamics.root, dynamics.speed_map
    integrate = pin.integrate
    half = 0.5 * dt
    base = q[:4]
    s1 = dynamics(t, q, u) if first is None else first
    x1 = S.dot(u)  # chart velocity at the chart's centre is v itself
    u2 = u + half * s1.udot
    q2 = integrate(model, q, half * x1)
    x2 = _chart_velocity(root, base, q2, S.dot(u2))
    s2 = dynamics(t + half, q2, u2)
    u3 = u + half * s2.udot
    q3 = integrate(model, q, half * x2)
    x3 = _chart_velocity(root, base, q3, S.dot(u3))
    s3 = dynamics(t + half, q3, u3)
    u4 = u + dt * s3.udot
    q4 = integrate(model, q, dt * x3)
    x4 = _chart_velocity(root, base, q4, S.dot(u4))
    s4 = dynamics(t + dt, q4, u4)
    sixth = dt / 6
    weights = np.array((sixth, 2.0 * sixth, 2.0 * sixth, sixth))  # dt/6 (k1 + 2 k2 + 2 k3 + k4)
    q_next = integrate(model, q, weights.dot(np.array((x1, x2, x3, x4))))
    u_next = u + weights.dot(np.array((s1.udot, s2.udot, s3.udot, s4.udot)))
    work = sixth * (s1.actuator_power + 2 * s2.actuator_power + 2 * s3.actuator_power + s4.actuator_power)
    external = sixth * (s1.external_power + 2 * s2.external_power + 2 * s3.external_power + s4.external_power)
    return q_next, u_next, work, external, s1


def adaptive_step(dynamics: Dynamics, t: float, q: np.ndarray, u: np.ndarray, dt: float, method: str,
                  rtol: float, atol: float) -> tuple[np.ndarray, np.ndarray, float, float]:
    """``solve_ivp`` over ``[t, t + dt]`` on the chart at ``q``: ``(q_next, u_next, works)``.

    Raises:
        SimulationError: ``solve_ivp`` failed.
    """
    model, root, S, nv, n = dynamics.model, dynamics.root, dynamics.speed_map, dynamics.model.nv, len(u)

    def rhs(time_: float, y: np.ndarray) -> np.ndarray:
        qi = pin.integrate(model, q, y[:nv])
        ui = y[nv:nv + n]
        stage = dynamics(time_, qi, ui)
        return np.concatenate((_chart_velocity(root, q[:4], qi, S.dot(ui)), stage.udot,
                               (stage.actuator_power, stage.external_power)))

    y0 = np.concatenate((np.zeros(nv), u, (0.0, 0.0)))
    solution = scipy.integrate.solve_ivp(rhs, (t, t + dt), y0, method=method, rtol=rtol, atol=atol)
    if not solution.success:
        raise SimulationError(f"solve_ivp failed: {solution.message}", t)
    y = solution.y[:, -1]
    return pin.integrate(model, q, y[:nv]), y[nv:nv + n].copy(), float(y[-2]), float(y[-1])
