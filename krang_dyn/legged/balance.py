"""Balancing a wheel-legged robot: equilibrium, linearization, discrete LQR, a sampled controller.

For a :class:`~krang_dyn.model.rolling_contacts.RollingContactRobot` at rest
(``u = 0``) the equations reduce to ``Q(q) = B(q) tau``.  With the legs held at
a posture, the root's pitch is the one free coordinate: it is found where
``Q`` lies in the range of ``B`` (the left null space ``w`` of ``B`` has
``w^T Q = 0``), and ``tau`` then holds the posture.

The linearization is in ``x = (delta, u)`` (shape ``(2 n_speeds,)``), where
``delta`` are the independent entries of ``pin.difference(q_eq, q)`` (the
independent rows of ``S`` are the identity, so ``q = q_eq (+) S delta`` to
first order, put back on the ground):

    xdot = A_c x + B_c (tau - tau_eq),   A_c = [[0, I], [df/ddelta, df/du]],   B_c = [[0], [df/dtau]],

by central differences of the forward dynamics ``f``.  The controller is
designed for the sampled system (zero-order hold at the control period):
``x_{k+1} = Ad x_k + Bd w_k``, ``scipy.linalg.solve_discrete_are``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
import scipy.linalg
import scipy.optimize

from krang_dyn import checks
from krang_dyn.errors import NoEquilibriumError, UnstableControllerError


@dataclass(frozen=True)
class LeggedEquilibrium:
    """A rest configuration and the torques that hold it.

    Attributes:
        q: configuration on the ground, shape ``(model.nq,)``.
        tau: holding torques [N m], shape ``(n_torques,)``; wheel torques are zero.
        residual: ``|Q - B tau|`` [N, N m].
    """

    q: np.ndarray
    tau: np.ndarray
    residual: float


def find_equilibrium(robot, posture: Mapping[str, float], pitch_bracket: tuple[float, float] = (-0.8, 0.8),
                     tolerance: float = 1e-9) -> LeggedEquilibrium:
    """The root pitch [rad] at which ``posture`` (joint name -> angle) balances with the wheels unpowered.

    Raises:
        NoEquilibriumError: no balancing pitch in ``pitch_bracket``.
    """
    posture = dict(checks.mapping(posture, "posture"))

    def configuration(pitch: float) -> np.ndarray:
        return robot.on_ground(robot.configuration({**posture, "pitch": pitch}))

    def unbalanced(pitch: float) -> float:
        q = configuration(pitch)
        B = robot.input_matrix(q)
        w = scipy.linalg.null_space(B.T)[:, 0]  # the direction no motor pushes
        w = w * np.sign(w[np.argmax(np.abs(w))])
        return float(w @ robot.gravity(q))

    low, high = pitch_bracket
    grid = np.linspace(low, high, 33)
    values = [unbalanced(p) for p in grid]
    brackets = [(a, b) for a, b, fa, fb in zip(grid[:-1], grid[1:], values[:-1], values[1:], strict=True)
                if fa * fb <= 0]
    if not brackets:
        raise NoEquilibriumError(f"no balancing pitch in {pitch_bracket} rad for posture {posture}",
                                 residual=float(min(np.abs(values))))
    # the root nearest upright
    a, b = min(brackets, key=lambda ab: abs(ab[0] + ab[1]))
    pitch = scipy.optimize.brentq(unbalanced, a, b, xtol=1e-14)
    q = configuration(pitch)
    B, Q = robot.input_matrix(q), robot.gravity(q)
    tau = np.linalg.lstsq(B, Q, rcond=None)[0]
    residual = float(np.abs(Q - B @ tau).max())
    if residual > tolerance * max(1.0, np.abs(Q).max()):
        raise NoEquilibriumError(f"posture {posture} does not balance: residual {residual:.3g}", residual)
    return LeggedEquilibrium(q, tau, residual)


@dataclass(frozen=True)
class LinearModel:
    """``xdot = A x + B w`` about an equilibrium, ``x = (delta, u)``, ``w = tau - tau_eq``.

    Attributes:
        A: shape ``(2 n, 2 n)``.  B: shape ``(2 n, n_torques)``.
        state_names: ``"d_<speed>"`` then the speed names.
    """

    A: np.ndarray
    B: np.ndarray
    state_names: tuple[str, ...]


def state_of(robot, equilibrium: LeggedEquilibrium, q: np.ndarray, u: np.ndarray) -> np.ndarray:
    """``x = (delta, u)``, shape ``(2 n_speeds,)``: ``delta`` the independent entries of ``pin.difference(q_eq, q)``."""
    delta = pin.difference(robot.model, equilibrium.q, q)[robot.core.independent_velocity]
    return np.concatenate((delta, u))


def linearize(robot, equilibrium: LeggedEquilibrium, step: float = 1e-6) -> LinearModel:
    """Central-difference linearization of the forward dynamics about ``equilibrium`` (see the module)."""
    n, m = robot.n_speeds, robot.n_torques
    S = robot.speed_map(equilibrium.q)
    zero = np.zeros(n)

    def accel(delta: np.ndarray, u: np.ndarray, w: np.ndarray) -> np.ndarray:
        q = robot.on_ground(pin.integrate(robot.model, equilibrium.q, S @ delta))
        return robot.forward_dynamics(q, u, equilibrium.tau + w)

    A = np.zeros((2 * n, 2 * n))
    B = np.zeros((2 * n, m))
    A[:n, n:] = np.eye(n)
    for k in range(n):
        e = np.zeros(n)
        e[k] = step
        A[n:, k] = (accel(e, zero, np.zeros(m)) - accel(-e, zero, np.zeros(m))) / (2 * step)
        A[n:, n + k] = (accel(zero, e, np.zeros(m)) - accel(zero, -e, np.zeros(m))) / (2 * step)
    for k in range(m):
        e = np.zeros(m)
        e[k] = step
        B[n:, k] = (accel(zero, zero, e) - accel(zero, zero, -e)) / (2 * step)
    names = tuple(f"d_{name}" for name in robot.speed_names) + robot.speed_names
    return LinearModel(A, B, names)


def sampled(linear: LinearModel, period: float) -> tuple[np.ndarray, np.ndarray]:
    """``(Ad, Bd)``: zero-order-hold discretization at ``period`` [s] (one matrix exponential)."""
    n, m = linear.B.shape
    block = np.zeros((n + m, n + m))
    block[:n, :n], block[:n, n:] = linear.A, linear.B
    exponential = scipy.linalg.expm(block * period)
    return exponential[:n, :n], exponential[:n, n:]


@dataclass
class LeggedBalanceController:
    """``tau = tau_eq - K (x - x_ref)``, recomputed every ``period`` and held in between.

    Attributes:
        gain: ``K``, shape ``(n_torques, 2 n_speeds)``, the discrete LQR gain.
        period: control period [s].
        spectral_radius: of the sampled closed loop ``Ad - Bd K`` (< 1).
        reference_speeds: speeds to track, shape ``(n_speeds,)`` (e.g. forward
            speed); the position reference moves with them.
    """

    robot: object
    equilibrium: LeggedEquilibrium
    gain: np.ndarray
    period: float
    spectral_radius: float
    reference_speeds: np.ndarray
    _next_time: float = 0.0
    _tau: np.ndarray | None = None

    def __call__(self, t: float, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Torques ``tau`` [N m], shape ``(n_torques,)``, at time ``t`` [s] and state ``q``, ``u``.

        Held over each ``period``: recomputed at the first call of each new period.
        """
        if self._tau is None or t >= self._next_time - 1e-12:
            x = state_of(self.robot, self.equilibrium, q, u)
            reference = np.concatenate((self.reference_speeds * t, self.reference_speeds))
            self._tau = self.equilibrium.tau - self.gain @ (x - reference)
            self._next_time = t + self.period
        return self._tau


def balance_controller(robot, equilibrium: LeggedEquilibrium, period: float = 0.005,
                       state_weights: np.ndarray | None = None, torque_weights: np.ndarray | None = None,
                       reference_speeds: np.ndarray | None = None) -> LeggedBalanceController:
    """A discrete LQR balance controller designed for the sampled linearization.

    Args:
        period: control period [s].
        state_weights: diagonal of the state cost, shape ``(2 n_speeds,)``; default 1.
        torque_weights: diagonal of the torque cost, shape ``(n_torques,)``; default 1.
        reference_speeds: speeds to track, shape ``(n_speeds,)``; default 0.

    Raises:
        UnstableControllerError: the sampled closed loop is not stable.
    """
    n, m = robot.n_speeds, robot.n_torques
    period = checks.positive(period, "period")
    Qw = np.ones(2 * n) if state_weights is None else checks.vector(state_weights, 2 * n, "state_weights")
    Rw = np.ones(m) if torque_weights is None else checks.vector(torque_weights, m, "torque_weights")
    reference = np.zeros(n) if reference_speeds is None else checks.vector(reference_speeds, n, "reference_speeds")
    Ad, Bd = sampled(linearize(robot, equilibrium), period)
    Q, R = np.diag(Qw), np.diag(Rw)
    P = scipy.linalg.solve_discrete_are(Ad, Bd, Q, R)
    K = np.linalg.solve(R + Bd.T @ P @ Bd, Bd.T @ P @ Ad)
    radius = float(np.abs(np.linalg.eigvals(Ad - Bd @ K)).max())
    if radius >= 1.0:
        raise UnstableControllerError(f"sampled closed loop unstable (spectral radius {radius:.6g})", period, radius)
    return LeggedBalanceController(robot, equilibrium, K, period, radius, reference)
