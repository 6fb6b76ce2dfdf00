r"""The centre of mass from balanced poses (Zafar et al., ICRA 2019), on the rolling model.

A robot standing still and balanced on its wheels has no torque to spare on its passive
direction: the gravity's generalized force ``Q(q)`` lies in the range of ``B(q)``, i.e.

    N(q)^T Q(q) = N(q)^T Y_g(q) pi = 0,     N(q) spanning the left null space of B(q),

with ``Y_g(q) = Y(q, 0, 0)`` the gravity part of the regressor
(:meth:`~krang_dyn.model.robot.WheeledRobot.regressor`).  On a two-wheeled base that is "the
total centre of mass over the axle".  ``Q`` holds the masses and first mass moments only,
and a mass is seen there exactly as a first moment of the bodies it hangs from, so the
unknowns are the first moments ``h_j = m_j c_j`` (joint frames), the masses kept nominal.
Each balanced pose (its joint angles and the measured pitch) gives one linear equation per
passive direction,

    g_k^T delta = -N^T Y_g(q_k) pi_0,    g_k = N^T Y_g(q_k)[:, h columns],

weighted by ``1 / (sigma s_k)``, ``s_k = d(N^T Q)/d pitch`` (how much the pitch noise
``sigma`` moves it).  The poses tell only some combinations of the ``h_j``: the estimate is
the least change ``delta`` (in ``(mass times 0.1 m)`` units) that fits them, by least squares
on the weighted equations with a prior (``prior`` times its mass: the standard deviation of each moment),
the same as the recursive form (:class:`RecursiveCom`) that takes the poses as they come.
The covariance of ``delta`` is the posterior's.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from krang_dyn.errors import InvalidInputError, InvalidTypeError
from krang_dyn.model.robot import WheeledRobot

PRIOR = 0.03
"""Prior standard deviation of each first moment, in units of its body's mass times 1 m [kg m]
divided by the mass: 3 cm of centre-of-mass uncertainty per body, a CAD model's."""


@dataclass(frozen=True)
class ComEstimate:
    """The first mass moments that balanced poses tell.

    Attributes:
        robot: a :class:`~krang_dyn.model.robot.WheeledRobot` carrying them (masses and
            rotational inertias about each centre of mass nominal).
        moments: ``h_j = m_j c_j`` [kg m], shape ``(n_bodies, 3)``, joint frames, joints 1 ... njoints - 1.
        covariance: of ``moments.ravel()``, shape ``(3 n_bodies, 3 n_bodies)`` [kg^2 m^2].
        poses: how many poses it used.
    """

    robot: WheeledRobot
    moments: np.ndarray
    covariance: np.ndarray
    poses: int

    def center_of_mass(self, q: np.ndarray) -> np.ndarray:
        """The estimated total centre of mass at ``q``, world frame, shape ``(3,)`` [m]."""
        return self.robot.center_of_mass(q)

    def center_of_mass_std(self, q: np.ndarray) -> np.ndarray:
        """Standard deviation of :meth:`center_of_mass` at ``q`` from the moments' covariance, shape ``(3,)`` [m]."""
        J = _com_moment_map(self.robot, q)
        return np.sqrt(np.maximum(np.diag(J @ self.covariance @ J.T), 0.0))


class RecursiveCom:
    """The estimate of :func:`com_from_balance`, updated one balanced pose at a time (recursive least squares).

    Args:
        robot: the nominal robot.
        pitch_noise: standard deviation of the measured pitch [rad].
        prior: :data:`PRIOR` [m].
    """

    def __init__(self, robot: WheeledRobot, pitch_noise: float = 1e-3, prior: float = PRIOR) -> None:
        if not isinstance(robot, WheeledRobot):
            raise InvalidTypeError("robot", "a WheeledRobot", type(robot).__name__)
        if robot.layout.pitch is None:
            raise InvalidInputError("robot", "a balancing robot (a passive pitch)", "a rigid chassis")
        if not pitch_noise > 0 or not prior > 0:
            raise InvalidInputError("pitch_noise, prior", "positive numbers", f"{pitch_noise}, {prior}")
        self.nominal = robot
        self.pitch_noise = float(pitch_noise)
        self._pi0 = robot.dynamic_parameters()
        n_bodies = robot.model.njoints - 1
        self._columns = np.array([10 * k + i for k in range(n_bodies) for i in (1, 2, 3)])
        masses = self._pi0[10 * np.arange(n_bodies)]
        prior_std = np.repeat(np.maximum(masses, 0.0) * prior, 3)
        self._live = prior_std > 0  # massless bodies keep no moment
        self.delta = np.zeros(3 * n_bodies)
        self.covariance = np.diag(prior_std**2)
        self.poses = 0

    def update(self, q: np.ndarray) -> None:
        """Take one balanced configuration ``q`` (shape ``(nq,)``, the measured pitch in it)."""
        robot = self.nominal
        q = robot.check_configuration(q)
        rows, values, slopes = _balance_rows(robot, q, self._pi0, self._columns)
        for g, value, slope in zip(rows, values, slopes, strict=True):
            variance = (self.pitch_noise * slope) ** 2
            residual = -(value + g @ self.delta)  # g^T (delta + gain) = -value
            Pg = self.covariance @ g
            gain = Pg / (variance + g @ Pg)
            self.delta = self.delta + gain * residual
            self.covariance = self.covariance - np.outer(gain, Pg)
            self.covariance = 0.5 * (self.covariance + self.covariance.T)
        self.poses += 1

    def estimate(self) -> ComEstimate:
        """The current estimate."""
        pi = self._pi0.copy()
        pi[self._columns] += self.delta
        robot = _with_moments(self.nominal, pi)
        return ComEstimate(robot, pi[self._columns].reshape(-1, 3), self.covariance.copy(), self.poses)


def com_from_balance(
    robot: WheeledRobot, configurations: Iterable[np.ndarray], pitch_noise: float = 1e-3, prior: float = PRIOR
) -> ComEstimate:
    """The first mass moments from balanced ``configurations`` (each ``(nq,)``, pitch as measured); see the module.

    Raises:
        InvalidInputError: a robot without a passive pitch, no configurations, a bad configuration.
    """
    estimator = RecursiveCom(robot, pitch_noise, prior)
    for q in configurations:
        estimator.update(q)
    if estimator.poses == 0:
        raise InvalidInputError("configurations", "at least one balanced configuration", "none")
    return estimator.estimate()


def _balance_rows(
    robot: WheeledRobot, q: np.ndarray, pi0: np.ndarray, columns: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(g_k, N^T Q_0, s_k)`` of one pose.

    Shapes: rows ``(n_passive, 3 n_bodies)``, values and pitch slopes ``(n_passive,)``.
    """
    zero = np.zeros(robot.n_speeds)
    N = scipy.linalg.null_space(robot.input_matrix(q).T)  # (n_speeds, n_passive)
    Yg = robot.regressor(q, zero, zero)
    step = 1e-6
    e = np.zeros(robot.n_speeds)
    e[robot.layout.pitch] = step
    tilted = robot.integrate(q, e, 1.0)
    slope = (N.T @ (robot.regressor(tilted, zero, zero) - Yg) @ pi0) / step
    return N.T @ Yg[:, columns], N.T @ Yg @ pi0, np.abs(slope)


def _with_moments(robot: WheeledRobot, pi: np.ndarray) -> WheeledRobot:
    """``robot`` with the first moments of ``pi``, masses and inertias about each centre of mass nominal."""
    import pinocchio as pin

    out = pi.copy()
    for j in range(1, robot.model.njoints):
        nominal = robot.model.inertias[j]
        if nominal.mass <= 0:
            continue
        h = pi[10 * (j - 1) + 1 : 10 * (j - 1) + 4]
        out[10 * (j - 1) : 10 * j] = pin.Inertia(nominal.mass, h / nominal.mass, nominal.inertia).toDynamicParameters()
    return robot.with_dynamic_parameters(out)


def _com_moment_map(robot: WheeledRobot, q: np.ndarray) -> np.ndarray:
    """``d com / d h``, shape ``(3, 3 n_bodies)``: the total centre of mass per first moment (joint frames)."""
    import pinocchio as pin

    model, data = robot.model, robot.core.data
    pin.forwardKinematics(model, data, q)
    total = sum(model.inertias[j].mass for j in range(1, model.njoints))
    J = np.zeros((3, 3 * (model.njoints - 1)))
    for j in range(1, model.njoints):
        J[:, 3 * (j - 1) : 3 * j] = data.oMi[j].rotation / total
    return J
