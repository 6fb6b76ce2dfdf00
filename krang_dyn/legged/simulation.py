"""A fixed-step RK4 simulation of a :class:`~krang_dyn.model.rolling_contacts.RollingContactRobot`.

Kept to the robot-method interface (``speed_map``, ``forward_dynamics``,
``on_ground``), so that a general simulator can take the robot later.  Each
step integrates ``qdot = S(q) u`` on Pinocchio's configuration manifold and
``udot`` from the forward dynamics, then removes the holonomic drift: the
contact heights (``O(dt^5)`` per step) are put back to zero by moving the root
(:meth:`on_ground`), and the speeds are projected back onto the set-aside
rolling rows.  Both corrections are recorded.  Where ideal rolling has no
finite-force solution the run stops with a ``"slip"`` event.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from krang_dyn import checks
from krang_dyn.errors import RollingContactError

Controller = Callable[[float, np.ndarray, np.ndarray], np.ndarray]
"""``tau = controller(t, q, u)``: joint torques, shape ``(n_torques,)`` [N m]."""
Disturbance = Callable[[float], Mapping[str, np.ndarray]]
"""``wrenches = disturbance(t)``: frame name -> (6,) wrench, world-aligned, at the frame origin."""


@dataclass(frozen=True)
class Event:
    """Something that happened during a run.

    Attributes:
        kind: what happened (``"slip"``: the rolling contacts cannot hold).
        t: when [s].
        detail: the error's message.
    """

    kind: str
    t: float
    detail: str = ""


@dataclass
class RollingSimulation:
    """What :func:`simulate_rolling` returns.

    Attributes:
        t: times [s], shape ``(N,)``.
        q: configurations, shape ``(N, model.nq)``.
        u: speeds, shape ``(N, n_speeds)``.
        tau: torques applied during each step, shape ``(N, n_torques)`` (last row repeats).
        ok: True if the run reached its end.
        events: :class:`Event` list (``"slip"``: rolling cannot hold).
        height_drift: largest contact height before each correction [m], shape ``(N,)``.
        contact_speed: largest material contact-point speed ``|G S u|`` [m/s], shape ``(N,)``.
    """

    t: np.ndarray
    q: np.ndarray
    u: np.ndarray
    tau: np.ndarray
    ok: bool
    events: list[Event] = field(default_factory=list)
    height_drift: np.ndarray = field(default_factory=lambda: np.zeros(0))
    contact_speed: np.ndarray = field(default_factory=lambda: np.zeros(0))


def simulate_rolling(robot, q0: np.ndarray, u0: np.ndarray, duration: float, dt: float = 1e-3,
                     controller: Controller | None = None, disturbance: Disturbance | None = None,
                     correct_drift: bool = True) -> RollingSimulation:
    """Simulate ``duration`` seconds from ``(q0, u0)`` with RK4 steps of ``dt``.

    ``tau`` is held over each step (a zero-order hold at ``dt``);
    ``disturbance`` is evaluated at every stage.
    """
    q = robot.check_configuration(q0, "q0").copy()
    u = checks.vector(u0, robot.n_speeds, "u0").copy()
    duration, dt = checks.positive(duration, "duration"), checks.positive(dt, "dt")
    steps = round(duration / dt)
    model = robot.model
    zero_tau = np.zeros(robot.n_torques)
    ts, qs, us, taus, drifts, speeds = [0.0], [q.copy()], [u.copy()], [], [0.0], [_contact_speed(robot, q, u)]
    events: list[Event] = []

    def derivative(t, q_stage, u_stage, tau):
        wrenches = disturbance(t) if disturbance is not None else None
        return robot.velocity(q_stage, u_stage), robot.forward_dynamics(q_stage, u_stage, tau, wrenches)

    ok = True
    for step in range(steps):
        t = step * dt
        tau = zero_tau if controller is None else checks.vector(controller(t, q, u), robot.n_torques, "tau")
        try:
            v1, a1 = derivative(t, q, u, tau)
            v2, a2 = derivative(t + dt / 2, pin.integrate(model, q, v1 * dt / 2), u + a1 * dt / 2, tau)
            v3, a3 = derivative(t + dt / 2, pin.integrate(model, q, v2 * dt / 2), u + a2 * dt / 2, tau)
            v4, a4 = derivative(t + dt, pin.integrate(model, q, v3 * dt), u + a3 * dt, tau)
            q_next = pin.integrate(model, q, (v1 + 2 * v2 + 2 * v3 + v4) * dt / 6)
            u_next = u + (a1 + 2 * a2 + 2 * a3 + a4) * dt / 6
            drift = float(np.abs(robot.contact_heights(q_next)).max())
            if correct_drift:
                q_next = robot.on_ground(q_next)
                u_next = robot.admissible_speeds(q_next, u_next)
        except RollingContactError as error:
            events.append(Event("slip", t, str(error)))
            ok = False
            break
        q, u = q_next, u_next
        taus.append(tau)
        ts.append(t + dt)
        qs.append(q.copy())
        us.append(u.copy())
        drifts.append(drift)
        speeds.append(_contact_speed(robot, q, u))
    taus.append(taus[-1] if taus else zero_tau)
    return RollingSimulation(np.array(ts), np.array(qs), np.array(us), np.array(taus), ok, events,
                             np.array(drifts), np.array(speeds))


def _contact_speed(robot, q, u) -> float:
    return float(np.abs(robot.core.contact_velocities(q, u)).max())
