"""Time integration of the reduced dynamics, with controllers, pushes and records.

State: the configuration ``q`` (Pinocchio, shape ``(model.nq,)``) and the
speeds ``u`` (shape ``(n_speeds,)``); ``udot`` from the constrained forward
dynamics, positions by the rolling kinematics (eqs. 8-11, ``robot.integrate``
for constant speeds).

Integrators (both on a local chart, so the ``(cos, sin)`` pairs stay exact):

* ``"rk4"``: classical fixed-step Runge-Kutta on the chart
  ``q = q_n (+) xi`` (Pinocchio's ``integrate`` on the tangent ``xi``, ``nv``
  entries) centred at the step's start.  The chart's velocity is
  ``xidot = dDifference(q_n, q)  S u``; that factor is the identity except for
  the planar root while turning, and keeping it makes the scheme fourth order
  on the manifold (positions following plain stage speeds would be second
  order whenever the heading changes).
* ``"adaptive"``: ``scipy.integrate.solve_ivp`` (DOP853 by default) on the same
  chart, restarted at every sample interval (``dt``), which is also where the
  controller is sampled: a zero-order hold is a discontinuity the adaptive
  stepper must not straddle.

The actuator and external work are integrated with the state (same stages), so
``energy - energy[0] = work_actuators + work_external`` holds to integration
accuracy, and, with no inputs, energy is conserved.

Controllers are callables ``controller(t, q, u) -> tau`` (shape
``(n_torques,)``) sampled every ``control_period`` seconds and held in between
(zero-order hold).  External wrenches are ``{key: f(t) -> (6,)}`` with key an
end-effector side (``"left"``, ``"right"``) or any model frame (e.g.
``"torso"``): (force [N]; torque [N m]) in world axes at the frame origin.
Joint-limit crossings (``model.lowerPositionLimit/upperPositionLimit``; none
for continuous joints) are reported as events, not enforced.
"""

from __future__ import annotations

import csv
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin
import scipy.integrate

from krang_dyn import checks
from krang_dyn.analysis.ground_reactions import DEFAULT_FRICTION, ground_reactions
from krang_dyn.model.robot import WheeledRobot

Controller = Callable[[float, np.ndarray, np.ndarray], np.ndarray]
WrenchFunction = Callable[[float], np.ndarray]

PROGRESS_AFTER = 3.0
"""Wall time [s] a run must be expected to exceed for a progress bar to appear (``progress=None``)."""


@dataclass(frozen=True)
class JointLimitEvent:
    """A coordinate leaving (``"exit"``) or re-entering (``"return"``) its limits.

    Attributes:
        time: [s], linearly interpolated within the step.
        coordinate: coordinate name.  bound: ``"lower"`` or ``"upper"``.
        limit: the bound's value [rad or m].  kind: ``"exit"`` or ``"return"``.
    """

    time: float
    coordinate: str
    bound: str
    limit: float
    kind: str


@dataclass
class SimulationResult:
    """Time series of a run; ``N`` samples, one every ``dt`` (times ``t``).

    Attributes:
        t: shape ``(N,)`` [s].
        q: configurations, shape ``(N, model.nq)``.
        coordinates: shape ``(N, n_coordinates)``, columns ``coordinate_names``
            (angles unwrapped in time, so wheel angles and heading accumulate).
        u: speeds, shape ``(N, n_speeds)``.
        tau: torques applied from each sample on, shape ``(N, n_torques)`` [N m].
        kinetic, potential: ``0.5 u^T A u`` and Pinocchio's potential energy [J], shape ``(N,)``.
        work_actuators: ``int u^T B tau dt`` since the start [J], shape ``(N,)``.
        work_external: work of the external wrenches since the start [J], shape ``(N,)``.
        com: total centre of mass, world, shape ``(N, 3)`` [m].
        normal, longitudinal, lateral: ground forces on (left, right) wheel,
            shape ``(N, 2)`` [N]; see :mod:`krang_dyn.analysis.ground_reactions`.
        friction_ratio: ``|tangential| / normal``, shape ``(N, 2)``.
        external_force: sum of the external forces, world, shape ``(N, 3)`` [N].
        events: joint-limit crossings.
        coordinate_names, speed_names, torque_names: column names.
        wall_time: seconds of computing; ``method``: the integrator.
    """

    t: np.ndarray
    q: np.ndarray
    coordinates: np.ndarray
    u: np.ndarray
    tau: np.ndarray
    kinetic: np.ndarray
    potential: np.ndarray
    work_actuators: np.ndarray
    work_external: np.ndarray
    com: np.ndarray
    normal: np.ndarray
    longitudinal: np.ndarray
    lateral: np.ndarray
    friction_ratio: np.ndarray
    external_force: np.ndarray
    coordinate_names: tuple[str, ...]
    speed_names: tuple[str, ...]
    torque_names: tuple[str, ...]
    events: list[JointLimitEvent] = field(default_factory=list)
    wall_time: float = 0.0
    # -- environment hook (issue 11; i9 owns the final form) --
    environment_wrenches: dict[str, np.ndarray] = field(default_factory=dict)
    """Frame -> (N, 6) wrenches of the ``environment`` elements on the robot, summed, world-aligned."""
    method: str = "rk4"

    @property
    def energy(self) -> np.ndarray:
        """Total mechanical energy [J], shape ``(N,)``."""
        return self.kinetic + self.potential

    @property
    def energy_balance_error(self) -> np.ndarray:
        """``E - E_0 - W_actuators - W_external`` [J], shape ``(N,)``: zero for exact integration."""
        return self.energy - self.energy[0] - self.work_actuators - self.work_external

    def coordinate(self, name: str) -> np.ndarray:
        """One coordinate's time series, shape ``(N,)``."""
        checks.choice(name, self.coordinate_names, "name")
        return self.coordinates[:, self.coordinate_names.index(name)]

    def speed(self, name: str) -> np.ndarray:
        """One speed's time series, shape ``(N,)``."""
        checks.choice(name, self.speed_names, "name")
        return self.u[:, self.speed_names.index(name)]

    def _columns(self) -> dict[str, np.ndarray]:
        columns = {"t": self.t}
        columns.update({name: self.coordinates[:, i] for i, name in enumerate(self.coordinate_names)})
        columns.update({f"u_{name}": self.u[:, i] for i, name in enumerate(self.speed_names)})
        columns.update({name: self.tau[:, i] for i, name in enumerate(self.torque_names)})
        columns.update({"kinetic": self.kinetic, "potential": self.potential, "energy": self.energy,
                        "work_actuators": self.work_actuators, "work_external": self.work_external})
        for i, axis in enumerate("xyz"):
            columns[f"com_{axis}"] = self.com[:, i]
            columns[f"external_force_{axis}"] = self.external_force[:, i]
        for i, side in enumerate(("left", "right")):
            columns[f"normal_{side}"] = self.normal[:, i]
            columns[f"longitudinal_{side}"] = self.longitudinal[:, i]
            columns[f"lateral_{side}"] = self.lateral[:, i]
            columns[f"friction_ratio_{side}"] = self.friction_ratio[:, i]
        return columns

    def save_npz(self, path: str | Path) -> Path:
        """Write every array (and the names, the events as a structured array) to ``path`` (.npz)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        events = np.array([(e.time, e.coordinate, e.bound, e.limit, e.kind) for e in self.events],
                          dtype=[("time", float), ("coordinate", "U32"), ("bound", "U8"), ("limit", float),
                                 ("kind", "U8")])
        np.savez_compressed(path, t=self.t, q=self.q, coordinates=self.coordinates, u=self.u, tau=self.tau,
                            kinetic=self.kinetic, potential=self.potential, work_actuators=self.work_actuators,
                            work_external=self.work_external, com=self.com, normal=self.normal,
                            longitudinal=self.longitudinal, lateral=self.lateral,
                            friction_ratio=self.friction_ratio, external_force=self.external_force,
                            coordinate_names=np.array(self.coordinate_names),
                            speed_names=np.array(self.speed_names), torque_names=np.array(self.torque_names),
                            events=events, wall_time=self.wall_time, method=self.method)
        return path

    def save_csv(self, path: str | Path) -> Path:
        """Write one row per sample, named columns (speeds prefixed ``u_``), to ``path``."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        columns = self._columns()
        with path.open("w", newline="") as stream:
            writer = csv.writer(stream)
            writer.writerow(columns)
            writer.writerows(np.column_stack(list(columns.values())).tolist())
        return path


# -- the simulator ---------------------------------------------------------------------------------

class _System:
    """Right-hand side on a chart, with the inputs of the current hold interval."""

    def __init__(self, robot: WheeledRobot, wrenches: Mapping[str, WrenchFunction],
                 environment: Sequence = ()) -> None:
        self.robot = robot
        self.wrench_functions = dict(wrenches)
        self.environment = tuple(environment)
        self.tau = np.zeros(robot.n_torques)
        self.power_input = robot.input_matrix() @ self.tau

    def set_torques(self, tau: np.ndarray) -> None:
        self.tau = tau
        self.power_input = self.robot.input_matrix() @ tau

    def wrenches(self, t: float) -> dict[str, np.ndarray]:
        active = {}
        for key, function in self.wrench_functions.items():
            w = checks.vector(function(t), 6, f"wrenches[{key!r}]({t})")
            if w.any():
                active[key] = w
        return active

    # -- environment hook (issue 11; i9 owns the final form) --
    def environment_wrenches(self, t: float, q: np.ndarray, u: np.ndarray) -> dict[str, np.ndarray]:
        """Frame -> (6,) wrench of every environment element at ``(t, q, u)``, summed."""
        total: dict[str, np.ndarray] = {}
        for element in self.environment:
            for frame, wrench in element.wrenches(self.robot, t, q, u).items():
                total[frame] = total.get(frame, 0.0) + checks.vector(wrench, 6, f"environment wrench on {frame!r}")
        return total

    def all_wrenches(self, t: float, q: np.ndarray, u: np.ndarray) -> dict[str, np.ndarray]:
        wrenches = self.wrenches(t) if self.wrench_functions else {}
        if self.environment:
            for frame, wrench in self.environment_wrenches(t, q, u).items():
                wrenches[frame] = wrenches.get(frame, 0.0) + wrench
        return wrenches

    def derivative(self, t: float, q: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, float, float]:
        """(udot, actuator power [W], external power [W]) at ``(t, q, u)``."""
        robot = self.robot
        wrenches = self.all_wrenches(t, q, u)
        udot = robot.forward_dynamics(q, u, self.tau, wrenches)
        external = 0.0
        if wrenches:
            external = float(robot.wrench_forces(q, wrenches) @ u)
        return udot, float(u @ self.power_input), external


def _chart_velocity(model: pin.Model, base: np.ndarray, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    return pin.dDifference(model, base, q, pin.ARG1) @ v


def _rk4_step(system: _System, t: float, q: np.ndarray, u: np.ndarray, dt: float):
    robot = system.robot
    model, S = robot.model, robot.speed_map
    a1, p1, e1 = system.derivative(t, q, u)
    x1 = S @ u  # chart velocity at the chart's centre is v itself
    u2 = u + 0.5 * dt * a1
    q2 = pin.integrate(model, q, 0.5 * dt * x1)
    x2 = _chart_velocity(model, q, q2, S @ u2)
    a2, p2, e2 = system.derivative(t + 0.5 * dt, q2, u2)
    u3 = u + 0.5 * dt * a2
    q3 = pin.integrate(model, q, 0.5 * dt * x2)
    x3 = _chart_velocity(model, q, q3, S @ u3)
    a3, p3, e3 = system.derivative(t + 0.5 * dt, q3, u3)
    u4 = u + dt * a3
    q4 = pin.integrate(model, q, dt * x3)
    x4 = _chart_velocity(model, q, q4, S @ u4)
    a4, p4, e4 = system.derivative(t + dt, q4, u4)
    q_next = pin.integrate(model, q, dt / 6 * (x1 + 2 * x2 + 2 * x3 + x4))
    u_next = u + dt / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
    work = dt / 6 * (p1 + 2 * p2 + 2 * p3 + p4)
    external = dt / 6 * (e1 + 2 * e2 + 2 * e3 + e4)
    return q_next, u_next, work, external


def _adaptive_step(system: _System, t: float, q: np.ndarray, u: np.ndarray, dt: float,
                   method: str, rtol: float, atol: float):
    robot = system.robot
    model, S, nv, n = robot.model, robot.speed_map, robot.model.nv, robot.n_speeds

    def rhs(time_: float, y: np.ndarray) -> np.ndarray:
        qi = pin.integrate(model, q, y[:nv])
        ui = y[nv:nv + n]
        udot, power, external = system.derivative(time_, qi, ui)
        return np.concatenate((_chart_velocity(model, q, qi, S @ ui), udot, (power, external)))

    y0 = np.concatenate((np.zeros(nv), u, (0.0, 0.0)))
    solution = scipy.integrate.solve_ivp(rhs, (t, t + dt), y0, method=method, rtol=rtol, atol=atol)
    if not solution.success:
        raise RuntimeError(f"solve_ivp failed at t = {t}: {solution.message}")
    y = solution.y[:, -1]
    return pin.integrate(model, q, y[:nv]), y[nv:nv + n].copy(), float(y[-2]), float(y[-1])


class _LimitWatch:
    """Joint-limit crossings of the one-``q`` tree joints with a finite bound."""

    def __init__(self, robot: WheeledRobot, tolerance: float) -> None:
        model = robot.model
        names, index, low, high = [], [], [], []
        for k, name in enumerate(robot.coordinate_names[5:]):
            joint = model.joints[robot.tree_joint_ids[k]]
            lo, hi = model.lowerPositionLimit[joint.idx_q], model.upperPositionLimit[joint.idx_q]
            if joint.nq == 1 and (np.isfinite(lo) or np.isfinite(hi)):
                names.append(name)
                index.append(joint.idx_q)
                low.append(lo)
                high.append(hi)
        self.names, self.index = names, np.array(index, dtype=int)
        self.low, self.high = np.array(low), np.array(high)
        self.tolerance = tolerance
        self.events: list[JointLimitEvent] = []

    def check(self, t0: float, q0: np.ndarray, t1: float, q1: np.ndarray) -> None:
        if not self.names:
            return
        a, b = q0[self.index], q1[self.index]
        for bound, limits, sign in (("lower", self.low, -1.0), ("upper", self.high, 1.0)):
            threshold = limits + sign * self.tolerance
            was, now = sign * (a - threshold) > 0, sign * (b - threshold) > 0
            for k in np.flatnonzero(was != now):
                fraction = (threshold[k] - a[k]) / (b[k] - a[k])
                self.events.append(JointLimitEvent(t0 + fraction * (t1 - t0), self.names[k], bound,
                                                   float(limits[k]), "exit" if now[k] else "return"))


def simulate(robot: WheeledRobot, q0: np.ndarray, u0: np.ndarray | None = None, duration: float = 1.0,
             dt: float = 1e-3, controller: Controller | None = None, control_period: float | None = None,
             wrenches: Mapping[str, WrenchFunction] | None = None, method: str = "rk4",
             rtol: float = 1e-9, atol: float = 1e-11, adaptive_method: str = "DOP853",
             mu: float = DEFAULT_FRICTION, limit_tolerance: float = 1e-3,
             progress: bool | None = None, environment: Sequence = ()) -> SimulationResult:
    """Simulate from ``(q0, u0)`` for ``duration`` seconds.

    Args:
        q0: initial configuration, shape ``(model.nq,)``.  u0: initial speeds,
            shape ``(n_speeds,)`` (default zero).
        duration: simulated time [s], > 0.  dt: step (``"rk4"``) or sample
            interval (``"adaptive"``) [s], > 0; also the recording interval.
        controller: ``(t, q, u) -> tau``; default: no torques.
        control_period: hold interval of the controller [s], a multiple of
            ``dt`` (default ``dt``).
        wrenches: ``{side or frame: f(t) -> (6,)}``, world-aligned at the frame origin.
        method: ``"rk4"`` or ``"adaptive"``; ``rtol``, ``atol``, ``adaptive_method``
            configure the latter (``solve_ivp``).
        mu: friction coefficient of the recorded slip ratios.
        limit_tolerance: how far past a joint limit a coordinate must go to be
            reported [rad or m] (a joint held exactly at its limit does not chatter).
        progress: tqdm bar; ``None``: only if the run is expected to take more
            than :data:`PROGRESS_AFTER` seconds of wall time.
        environment: elements with ``wrenches(robot, t, q, u) -> {frame: (6,)}``
            (:mod:`krang_dyn.sim.environment`), evaluated at every stage and
            recorded in ``result.environment_wrenches``.
    """
    q = robot.check_configuration(q0, "q0").copy()
    u = np.zeros(robot.n_speeds) if u0 is None else checks.vector(u0, robot.n_speeds, "u0").copy()
    duration = checks.positive(duration, "duration")
    dt = checks.positive(dt, "dt")
    checks.choice(method, ("rk4", "adaptive"), "method")
    control_period = dt if control_period is None else checks.positive(control_period, "control_period")
    hold = round(control_period / dt)
    if hold < 1 or abs(hold * dt - control_period) > 1e-9 * control_period:
        raise ValueError(f"control_period must be a positive multiple of dt = {dt}, got {control_period}")
    if wrenches is not None:
        checks.mapping(wrenches, "wrenches")
        robot.check_wrenches({key: np.zeros(6) for key in wrenches})
        for key, function in wrenches.items():
            if not callable(function):
                raise TypeError(f"wrenches[{key!r}] must be a function of time returning shape (6,), "
                                f"got {type(function).__name__}")
    if controller is not None and not callable(controller):
        raise TypeError(f"controller must be callable (t, q, u) -> tau, got {type(controller).__name__}")
    mu = checks.positive(mu, "mu")

    steps = int(round(duration / dt))
    for element in environment:
        if not callable(getattr(element, "wrenches", None)):
            raise TypeError(f"environment elements need a wrenches(robot, t, q, u) method, got {type(element).__name__}")
    system = _System(robot, wrenches or {}, environment)
    environment_record: dict[str, np.ndarray] = {}
    watch = _LimitWatch(robot, checks.real(limit_tolerance, "limit_tolerance"))
    n_samples = steps + 1
    nc = len(robot.coordinate_names)
    rec = {name: np.zeros(shape) for name, shape in (
        ("q", (n_samples, robot.model.nq)), ("coordinates", (n_samples, nc)), ("u", (n_samples, robot.n_speeds)),
        ("tau", (n_samples, robot.n_torques)), ("kinetic", n_samples), ("potential", n_samples),
        ("work_actuators", n_samples), ("work_external", n_samples), ("com", (n_samples, 3)),
        ("normal", (n_samples, 2)), ("longitudinal", (n_samples, 2)), ("lateral", (n_samples, 2)),
        ("friction_ratio", (n_samples, 2)), ("external_force", (n_samples, 3)))}
    names = robot.coordinate_names
    work = external_work = 0.0
    bar = None
    start = time.perf_counter()
    previous_coordinates = None

    def record(i: int, t: float) -> None:
        nonlocal previous_coordinates
        values = robot.coordinates(q)
        row = np.array([values[name] for name in names])
        if previous_coordinates is not None:  # unwrap angles in time
            row = previous_coordinates + _wrap(row - previous_coordinates, names)
        previous_coordinates = row
        active = system.all_wrenches(t, q, u)
        if system.environment:
            for frame, wrench in system.environment_wrenches(t, q, u).items():
                environment_record.setdefault(frame, np.zeros((n_samples, 6)))[i] = wrench
        udot = robot.forward_dynamics(q, u, system.tau, active)
        reactions = ground_reactions(robot, q, u, udot, system.tau, active, mu)
        rec["q"][i], rec["coordinates"][i], rec["u"][i], rec["tau"][i] = q, row, u, system.tau
        rec["kinetic"][i] = 0.5 * u @ robot.mass_matrix(q) @ u
        rec["potential"][i] = pin.computePotentialEnergy(robot.model, robot.data, q)
        rec["com"][i] = pin.centerOfMass(robot.model, robot.data, q)
        rec["work_actuators"][i], rec["work_external"][i] = work, external_work
        rec["normal"][i], rec["longitudinal"][i] = reactions.normal, reactions.longitudinal
        rec["lateral"][i], rec["friction_ratio"][i] = reactions.lateral, reactions.friction_ratio
        rec["external_force"][i] = sum((w[:3] for w in active.values()), np.zeros(3))

    try:
        for i in range(steps):
            t = i * dt
            if i % hold == 0:
                tau = np.zeros(robot.n_torques) if controller is None else controller(t, q.copy(), u.copy())
                system.set_torques(checks.vector(tau, robot.n_torques, f"controller output at t = {t}").copy())
            record(i, t)
            if method == "rk4":
                q_next, u_next, dw, de = _rk4_step(system, t, q, u, dt)
            else:
                q_next, u_next, dw, de = _adaptive_step(system, t, q, u, dt, adaptive_method, rtol, atol)
            watch.check(t, q, t + dt, q_next)
            q, u = q_next, u_next
            work += dw
            external_work += de
            if not (np.isfinite(u).all() and np.isfinite(q).all()):
                raise RuntimeError(f"the simulation diverged at t = {t + dt:.4f} s")
            if bar is None and progress is not False and i == 49:
                expected = (time.perf_counter() - start) / 50 * steps
                if progress or expected > PROGRESS_AFTER:
                    from tqdm import tqdm
                    bar = tqdm(total=steps, initial=50, unit="step", desc="simulating", leave=False)
            elif bar is not None:
                bar.update(1)
        record(steps, steps * dt)
    finally:
        if bar is not None:
            bar.close()
    result = SimulationResult(t=np.arange(n_samples) * dt, coordinate_names=tuple(names),
                              speed_names=robot.speed_names, torque_names=robot.torque_names,
                              events=watch.events, wall_time=time.perf_counter() - start, method=method,
                              environment_wrenches=environment_record, **rec)
    return result


def _wrap(delta: np.ndarray, names: tuple[str, ...]) -> np.ndarray:
    # Positions x0, y0 are not angles; every other coordinate is.
    wrapped = np.remainder(delta + math.pi, 2 * math.pi) - math.pi
    wrapped[:2] = delta[:2]
    return wrapped
