"""``simulate_batch``: many runs of one robot stepped together, on Pinocchio's parallel ABA.

For sweeps and sampling-based controllers: ``N`` initial states of one robot, the same
duration, step, controller and watches, each run ending at its own first event.  Every RK4
stage evaluates the forward dynamics of every running state in one call
(``robot.core.forward_dynamics_batch``: Pinocchio's ``abaInParallel`` on a two-wheeled
base's batch model, :mod:`krang_dyn.model.batch`); the stage sums are vectorised over the
states, the chart and Pinocchio's ``integrate`` are evaluated per state.  What each run
records and which events end it are exactly as in :func:`~krang_dyn.sim.simulate.simulate`
(one :class:`~krang_dyn.sim.recording.Recorder` and its watches per run), and the results
are those of ``N`` calls of it, to round-off (the batch model's ABA agrees with the per-state
one to about 1e-15 relative; ``tests/sim/test_batch.py``).

A robot whose speed map varies with ``q`` (wheels anywhere) has no batch model: its runs are
``N`` calls of :func:`~krang_dyn.sim.simulate.simulate`, one after the other.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Collection, Sequence

import numpy as np
import pinocchio as pin

from krang_dyn import checks
from krang_dyn.analysis.ground_reactions import DEFAULT_FRICTION
from krang_dyn.errors import InvalidInputError, InvalidTypeError
from krang_dyn.model.robot import WheeledRobot
from krang_dyn.sim.events import DEFAULT_STOP, divergence
from krang_dyn.sim.integrators import Stage, constant_speed_map
from krang_dyn.sim.recording import Recorder
from krang_dyn.sim.result import SimulationResult
from krang_dyn.sim.simulate import (
    DEFAULT_MAX_PITCH,
    DEFAULT_MAX_SPEED,
    checked_torques,
    run_options,
    simulate,
    start_configuration,
    watched_recorder,
)

Controller = Callable[[float, np.ndarray, np.ndarray], np.ndarray]


def simulate_batch(
    robot: WheeledRobot,
    q0: np.ndarray,
    u0: np.ndarray | None = None,
    duration: float = 1.0,
    dt: float | None = 1e-3,
    controller: Controller | Sequence[Controller] | None = None,
    control_period: float | None = None,
    mu: float = DEFAULT_FRICTION,
    limit_tolerance: float = 1e-3,
    *,
    stop_on: Collection[str] = DEFAULT_STOP,
    max_pitch: float = DEFAULT_MAX_PITCH,
    max_speed: float = DEFAULT_MAX_SPEED,
    num_threads: int = 1,
) -> list[SimulationResult]:
    """RK4 runs of ``robot`` from each row of ``q0`` (and ``u0``), stepped together.

    Args:
        q0: initial configurations, shape ``(N, model.nq)``, every wheel on the ground.
        u0: initial speeds, shape ``(N, n_speeds)`` (default zero).
        controller: one ``(t, q, u) -> tau`` for every run, or a sequence of ``N`` (one per
            run, e.g. with their own references); default no torques.
        num_threads: OpenMP threads of Pinocchio's parallel ABA (>= 1).
        duration, dt, control_period, mu, limit_tolerance, stop_on, max_pitch, max_speed:
            as :func:`~krang_dyn.sim.simulate.simulate` (RK4, no wrenches, no environment).

    Returns:
        One :class:`~krang_dyn.sim.result.SimulationResult` per row of ``q0``, in order; each
        is :func:`~krang_dyn.sim.simulate.simulate`'s of that start, to round-off.

    Raises:
        InvalidInputError, InvalidTypeError: as :func:`~krang_dyn.sim.simulate.simulate`, the
            row named (``q0[k]``); ``controller`` a sequence of the wrong length.
    """
    if not isinstance(robot, WheeledRobot):
        raise InvalidTypeError("robot", "a WheeledRobot", type(robot).__name__)
    shape = np.shape(q0) if isinstance(q0, np.ndarray) or isinstance(q0, (list, tuple)) else ()
    if len(shape) != 2 or shape[0] < 1:
        raise InvalidInputError("q0", f"shape (N, {robot.model.nq}) with N >= 1", f"shape {shape}")
    n = shape[0]
    if u0 is None:
        speeds = np.zeros((n, robot.n_speeds))
    else:
        speeds = np.array([checks.vector(row, robot.n_speeds, f"u0[{k}]") for k, row in enumerate(u0)], dtype=float)
        if speeds.shape != (n, robot.n_speeds):
            raise InvalidInputError("u0", f"shape ({n}, {robot.n_speeds})", f"shape {np.shape(u0)}")
    controllers = _controllers(controller, n)
    if isinstance(num_threads, bool) or not isinstance(num_threads, (int, np.integer)) or num_threads < 1:
        raise InvalidInputError("num_threads", "an integer >= 1", repr(num_threads))
    S = constant_speed_map(robot)
    if S is None:  # S(q): no batch model; the runs one after the other
        return [
            simulate(
                robot,
                q,
                u,
                duration,
                dt,
                ctl,
                control_period,
                mu=mu,
                limit_tolerance=limit_tolerance,
                progress=False,
                stop_on=stop_on,
                max_pitch=max_pitch,
                max_speed=max_speed,
            )
            for q, u, ctl in zip(q0, speeds, controllers, strict=True)
        ]
    periods = {getattr(ctl, "period", None) for ctl in controllers}
    if len(periods) > 1 and control_period is None:
        raise InvalidInputError(
            "control_period", "given, for controllers of different periods", sorted(map(str, periods))
        )
    options = run_options(
        robot, duration, dt, periods.pop(), control_period, mu, limit_tolerance, stop_on, max_pitch, max_speed
    )
    starts = np.array([start_configuration(robot, row, f"q0[{k}]") for k, row in enumerate(q0)])
    return _BatchRun(robot, S, options, controllers, int(num_threads)).run(starts, speeds)


def _controllers(controller, n: int) -> list:
    if controller is None or callable(controller):
        return [controller] * n
    if isinstance(controller, (str, bytes)) or not isinstance(controller, Sequence):
        raise InvalidTypeError(
            "controller", "a callable (t, q, u) -> tau or a sequence of them", type(controller).__name__
        )
    if len(controller) != n:
        raise InvalidInputError("controller", f"{n} controllers, one per row of q0", f"{len(controller)}")
    for k, ctl in enumerate(controller):
        if ctl is not None and not callable(ctl):
            raise InvalidTypeError(f"controller[{k}]", "a callable (t, q, u) -> tau", type(ctl).__name__)
    return list(controller)


class _BatchRun:
    """The stepping of :func:`simulate_batch` on a constant speed map ``S``."""

    def __init__(self, robot: WheeledRobot, S: np.ndarray, options, controllers: list, num_threads: int) -> None:
        self.robot, self.options, self.controllers, self.num_threads = robot, options, controllers, num_threads
        self.model = robot.model
        self.core = robot.core
        self.S_t = np.ascontiguousarray(S.T)
        self.input_matrix_t = np.ascontiguousarray(robot.core.input_matrix(robot.reference_configuration).T)
        self.root = pin.Model()
        self.root.addJoint(0, robot.model.joints[1], pin.SE3.Identity(), "root")
        self.chart = _Chart.of(robot.model)

    def run(self, q: np.ndarray, u: np.ndarray) -> list[SimulationResult]:
        robot, options = self.robot, self.options
        n = len(q)
        recorders: list[Recorder] = [watched_recorder(robot, options) for _ in range(n)]
        times = options.times.tolist()
        steps, hold = len(times) - 1, options.hold
        limit = options.max_speed * options.max_speed
        running = list(range(n))  # the runs in the batch's rows, in order
        work = np.zeros(n)
        tau = np.zeros((n, robot.n_torques))
        start = time.perf_counter()
        for i in range(steps + 1):
            t = times[i]
            if i < steps and i % hold == 0:
                tau = np.array([self._torques(k, t, q[row], u[row]) for row, k in enumerate(running)])
            forces = tau.dot(self.input_matrix_t)  # B tau, one row per run
            udot = self.core.forward_dynamics_batch(q, u, forces, self.num_threads)
            velocity = u.dot(self.S_t)
            power = np.einsum("ij,ij->i", u, forces).tolist()
            keep = []
            for row, k in enumerate(running):
                stage = Stage(udot[row], velocity[row], power[row], 0.0, [], {})
                if not recorders[k].push(t, q[row], u[row], tau[row], stage, float(work[row]), 0.0, 0.0):
                    keep.append(row)
            if i == steps:
                break
            if len(keep) < len(running):
                running = [running[row] for row in keep]
                q, u, tau, forces, udot, velocity, work = (a[keep] for a in (q, u, tau, forces, udot, velocity, work))
                power = [power[row] for row in keep]
                if not running:
                    break
            q_next, u_next, dw = self._step(q, u, times[i + 1] - t, forces, udot, velocity, np.array(power))
            speed_squared = np.einsum("ij,ij->i", u_next, u_next)
            finite = np.isfinite(np.einsum("ij,ij->i", q_next, q_next))
            if not ((speed_squared <= limit) & finite).all():
                keep = []
                for row, k in enumerate(running):
                    diverged = divergence(times[i + 1], q_next[row], u_next[row], options.max_speed)
                    if diverged is None:
                        keep.append(row)
                    elif not recorders[k].flush():  # unless a sample before it already ended the run
                        recorders[k].events.append(diverged)
                running = [running[row] for row in keep]
                q_next, u_next, dw, work, tau = (a[keep] for a in (q_next, u_next, dw, work, tau))
                if not running:
                    break
            q, u = q_next, u_next
            work = work + dw
        wall = time.perf_counter() - start
        results = []
        for recorder in recorders:
            results.append(recorder.result(recorder.events, options.duration, wall / n, "rk4"))
        return results

    def _torques(self, k: int, t: float, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        controller = self.controllers[k]
        if controller is None:
            return np.zeros(self.robot.n_torques)
        return checked_torques(controller(t, q.copy(), u.copy()), self.robot.n_torques, t)

    def _step(
        self,
        q: np.ndarray,
        u: np.ndarray,
        dt: float,
        forces: np.ndarray,
        k1: np.ndarray,
        x1: np.ndarray,
        p1: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One RK4 step of every row, as :func:`~krang_dyn.sim.integrators.rk4_step` of each."""
        half = 0.5 * dt
        forward = self.core.forward_dynamics_batch
        u2, xi2 = u + half * k1, half * x1
        q2 = self._integrate(q, xi2)
        k2 = forward(q2, u2, forces, self.num_threads)
        x2 = self._chart(q, q2, u2.dot(self.S_t))
        u3, xi3 = u + half * k2, half * x2
        q3 = self._integrate(q, xi3)
        k3 = forward(q3, u3, forces, self.num_threads)
        x3 = self._chart(q, q3, u3.dot(self.S_t))
        u4, xi4 = u + dt * k3, dt * x3
        q4 = self._integrate(q, xi4)
        k4 = forward(q4, u4, forces, self.num_threads)
        x4 = self._chart(q, q4, u4.dot(self.S_t))
        sixth = dt / 6
        p2, p3, p4 = (np.einsum("ij,ij->i", s, forces) for s in (u2, u3, u4))
        work = sixth * (p1 + 2 * p2 + 2 * p3 + p4)
        q_next = self._integrate(q, sixth * (x1 + 2.0 * x2 + 2.0 * x3 + x4))
        return q_next, u + sixth * (k1 + 2.0 * k2 + 2.0 * k3 + k4), work

    def _integrate(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """``pin.integrate`` of every row (:class:`_Chart`, vectorised, where it knows the joints)."""
        if self.chart is not None:
            return self.chart.integrate(q, dq)
        model, integrate = self.model, pin.integrate
        return np.array([integrate(model, a, b) for a, b in zip(q, dq, strict=True)])

    def _chart(self, base: np.ndarray, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The chart velocities ``dDifference(base, q) v`` of every row, in place in ``v``.

        Pinocchio's, per row, as :func:`~krang_dyn.sim.integrators.chart_velocity`: its SE(2)
        Jacobian loses some 1e-12 relative at heading changes of 1e-3 rad (the closed form's
        cancellation), and a batch must repeat the sequential runs to round-off.
        """
        root, nq, nv = self.root, self.root.nq, self.root.nv
        d_difference, arg1 = pin.dDifference, pin.ARG1
        for row in range(len(v)):
            v[row, :nv] = d_difference(root, base[row, :nq], q[row, :nq], arg1).dot(v[row, :nv])
        return v


class _Chart:
    """Pinocchio's ``integrate`` over rows, for a planar root and joints of one coordinate or a (cos, sin) pair.

    A two-wheeled base (Krang, TIAGo, Stretch).  The same formulas as Pinocchio's (SE(2)'s
    exponential, a rotation of each (cos, sin) pair, a sum for the others), vectorised; they agree
    with its per-state calls to round-off.
    """

    def __init__(self, single: tuple[np.ndarray, np.ndarray], pair_q: np.ndarray, pair_v: np.ndarray) -> None:
        self.single_q, self.single_v = single
        self.pair_q, self.pair_v = pair_q, pair_v

    @classmethod
    def of(cls, model: pin.Model) -> _Chart | None:
        """The rows' ``integrate`` of ``model``, or None if a joint is of another kind."""
        if model.joints[1].shortname() != "JointModelPlanar":
            return None
        single_q, single_v, pair_q, pair_v = [], [], [], []
        for j in range(2, model.njoints):
            joint = model.joints[j]
            if joint.nq == 1 and joint.nv == 1:
                single_q.append(joint.idx_q)
                single_v.append(joint.idx_v)
            elif joint.nq == 2 and joint.nv == 1:
                pair_q.append(joint.idx_q)
                pair_v.append(joint.idx_v)
            else:
                return None
        as_index = lambda values: np.array(values, dtype=int)  # noqa: E731
        return cls((as_index(single_q), as_index(single_v)), as_index(pair_q), as_index(pair_v))

    def integrate(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """``q (+) dq`` per row: ``q`` ``(N, nq)``, ``dq`` ``(N, nv)``."""
        out = np.empty_like(q)
        x, y, c, s = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
        vx, vy, w = dq[:, 0], dq[:, 1], dq[:, 2]
        cw, sw = np.cos(w), np.sin(w)
        small = np.abs(w) < 1e-8
        safe = np.where(small, 1.0, w)
        a = np.where(small, 1.0 - w * w / 6.0, sw / safe)
        b = np.where(small, 0.5 * w, (1.0 - cw) / safe)
        tx, ty = a * vx - b * vy, b * vx + a * vy
        out[:, 0], out[:, 1] = x + c * tx - s * ty, y + s * tx + c * ty
        out[:, 2], out[:, 3] = c * cw - s * sw, s * cw + c * sw
        out[:, self.single_q] = q[:, self.single_q] + dq[:, self.single_v]
        if len(self.pair_q):
            cos, sin = q[:, self.pair_q], q[:, self.pair_q + 1]
            angle = dq[:, self.pair_v]
            ca, sa = np.cos(angle), np.sin(angle)
            out[:, self.pair_q], out[:, self.pair_q + 1] = cos * ca - sin * sa, sin * ca + cos * sa
        return out
