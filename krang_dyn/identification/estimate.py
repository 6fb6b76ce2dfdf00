r"""Inertial parameters and friction from logged motion, on the rolling model.

For each sample ``(q, u, udot, tau)`` of a log the reduced equations of motion with friction,

    Y(q, u, udot) pi + Phi(q, u) phi = B(q) tau,

(on the general evaluator, both sides projected by ``I - V^T V`` to drop the set-aside rolling
rows' unknown force ``E^T lambda``, ``V`` the directions in which it acts: :func:`constraint_free`)
are linear in the inertial parameters ``pi``
(:meth:`~krang_dyn.model.robot.WheeledRobot.regressor`)
and the friction coefficients ``phi`` (:mod:`.friction`).  Every row counts, the passive
pitch's too (its ``B`` row holds the wheel motors' reaction).  Since ``Y pi = Y_b beta``
(:mod:`.base_parameters`), the estimate is in two steps:

1. **Least squares on the base parameters**: ``[Y_b, Phi] [beta; phi] = B tau`` stacked over the
   samples, each speed's rows weighted by the inverse of their residual's RMS (iteratively
   reweighted: from an unweighted pass, the weights from each pass's residual until they change
   by less than :data:`WEIGHT_TOLERANCE`, at most :data:`REWEIGHTINGS` times; one reweighting is
   not enough where a row's noise is far below the others', as on Krang's wrists, whose first
   residual is the other rows' noise leaking through the unweighted estimate); the covariance
   of ``(beta, phi)`` is ``sigma^2 (X^T W X)^{-1}``.
2. **Physical consistency**: the full ``pi`` nearest to the estimate in the data's own metric,
   over consistent bodies only (:mod:`.consistency`, log-Cholesky), with a weak pull towards
   the nominal ``pi_0`` for the directions the data cannot see::

       min_theta |R ([K pi(theta); phi] - [beta; phi]_hat)|^2 + lambda |D (pi(theta) - pi_0)|^2,

   ``R`` the triangular factor of the weighted data matrix, ``D`` each body's nominal scale
   (mass, mass times 0.1 m, mass times (0.1 m)^2), ``lambda`` :data:`PRIOR_WEIGHT` times the
   data's mean information; the prior term is restricted to the null space of ``K D^{-1}``, so
   it never trades against the data: where the estimate ``beta`` is physically realizable the
   consistent ``K pi`` reproduces it.  Massless bodies (a root frame) stay massless.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import scipy.linalg
import scipy.optimize

from krang_dyn.errors import InvalidInputError, InvalidTypeError
from krang_dyn.identification.base_parameters import BaseParameters, base_parameters
from krang_dyn.identification.consistency import (
    is_consistent,
    log_cholesky_jacobian,
    nearest_consistent,
    pseudo_inertia,
    to_log_cholesky,
)
from krang_dyn.identification.friction import FrictionModel
from krang_dyn.identification.log import Differentiation, Log, ZeroOrderHold, accelerations, read_log
from krang_dyn.model.robot import WheeledRobot

DEFAULT_FILTER = ZeroOrderHold()
"""Torques held from each sample to the next (:mod:`.log`): what a simulation and a digital controller log."""
REWEIGHTINGS = 10
"""Of the least squares' row weights, at most."""
WEIGHT_TOLERANCE = 1e-3
"""The largest relative change of a weight that ends the reweighting."""
DEFAULT_FRICTION = FrictionModel()
"""Joint friction and wheel rolling resistance."""
PRIOR_WEIGHT = 1e-6
"""``lambda`` of step 2, relative to the data's mean information per parameter."""
LENGTH_SCALE = 0.1
"""The length [m] that scales first moments and inertias in the prior's ``D``."""
MAX_EVALUATIONS = 400
"""Of the consistency step's trust-region iteration."""
THETA_RANGE = 5.0
"""How far each log-Cholesky coordinate may move from its start (e^5: about 150 times a moment)."""
PROJECTIONS = 500
"""Alternating projections tried before it."""
TORQUE_RCOND = 1e-9
"""Singular values of the input matrix (without the set-aside force directions) below this times its
largest count as zero: the torque combinations the motion does not determine (:func:`determined_torques`)."""


@dataclass(frozen=True)
class Identification:
    """What :func:`identify` found.

    Attributes:
        robot: a :class:`~krang_dyn.model.robot.WheeledRobot` whose bodies carry ``parameters``.
        parameters: the consistent ``pi``, shape ``(10 (njoints - 1),)`` (Pinocchio's order).
        base: the base parameters (:class:`~.base_parameters.BaseParameters`).
        beta: the least-squares base parameters (before the consistency step), shape ``(r,)``.
        beta_consistent: ``K @ parameters``, shape ``(r,)``.
        friction: the friction coefficients ``phi`` (after the consistency step), shape ``(n_f,)``.
        friction_names: their names (:meth:`.friction.FrictionModel.names`).
        friction_model: the friction terms fitted.
        covariance: of ``(beta, phi)`` from the least squares, shape ``(r + n_f, r + n_f)``.
        residual_rms: RMS of the least squares' residual per speed row, shape ``(n_speeds,)`` [N or N m].
        filter: the accelerations' differentiation (None where the log gave ``udot``).
    """

    robot: WheeledRobot
    parameters: np.ndarray
    base: BaseParameters
    beta: np.ndarray
    beta_consistent: np.ndarray
    friction: np.ndarray
    friction_names: tuple[str, ...]
    friction_model: FrictionModel
    covariance: np.ndarray
    residual_rms: np.ndarray
    filter: Differentiation | None

    @property
    def beta_std(self) -> np.ndarray:
        """Standard deviations of ``beta``, shape ``(r,)``."""
        return np.sqrt(np.diag(self.covariance)[: self.base.rank])

    def generalized_forces(self, q: np.ndarray, u: np.ndarray, udot: np.ndarray) -> np.ndarray:
        """``Y pi + Phi phi``, shape ``(n_speeds,)``: what the motors must supply, friction included."""
        robot = self.robot
        return (
            robot.regressor(q, u, udot) @ self.parameters + self.friction_model.regressor(robot, q, u) @ self.friction
        )

    def predict_torques(self, log: Any, filter: Differentiation | None = None) -> np.ndarray:
        """The motor torques the identified model needs for the motion of ``log``, shape ``(N', n_torques)``.

        At the samples of :func:`~.log.accelerations` (``filter``: this estimate's by default;
        ``N' = N - 1`` interval midpoints for :class:`~.log.ZeroOrderHold`); see
        :func:`model_torques`.
        """
        return self.compare(log, filter).predicted

    def compare(self, log: Any, filter: Differentiation | None = None) -> TorqueComparison:
        """The torques of ``log`` against what the identified model needs for its motion (:func:`compare_torques`)."""
        friction = None if self.friction_model is None else self.friction  # identified without friction: none
        return compare_torques(self.robot, log, filter or self.filter or DEFAULT_FILTER, self.friction_model, friction)

    def to_urdf(self, path: str | os.PathLike) -> Path:
        """Write the robot's URDF with the identified bodies to ``path``; returns it (:mod:`.urdf_export`)."""
        from krang_dyn.identification.urdf_export import write_urdf

        return write_urdf(self.robot, path)

    def save(self, path: str | os.PathLike) -> Path:
        """Write the parameters, base parameters and friction to an ``.npz``; returns the path."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savez(
            path,
            parameters=self.parameters,
            parameter_names=np.array(self.robot.parameter_names()),
            beta=self.beta,
            beta_consistent=self.beta_consistent,
            beta_std=self.beta_std,
            base_names=np.array(self.base.names),
            K=self.base.K,
            friction=self.friction,
            friction_names=np.array(self.friction_names, dtype=str),
            residual_rms=self.residual_rms,
        )
        return path


@dataclass(frozen=True)
class TorqueComparison:
    """A log's torques against a model's, at the samples of :func:`~.log.accelerations`.

    Attributes:
        t: the samples' times [s], shape ``(N',)``.
        measured: the log's torques there, the part its motion determines (:func:`determined_torques`),
            shape ``(N', n_torques)`` [N m].
        predicted: the model's (:func:`model_torques`), shape ``(N', n_torques)`` [N m].
    """

    t: np.ndarray
    measured: np.ndarray
    predicted: np.ndarray

    @property
    def residual_rms(self) -> np.ndarray:
        """RMS of ``predicted - measured`` per motor, shape ``(n_torques,)`` [N m]."""
        return np.sqrt(np.mean((self.predicted - self.measured) ** 2, axis=0))


def model_torques(
    robot: WheeledRobot,
    data: Log,
    friction_model: FrictionModel | None = None,
    friction: np.ndarray | None = None,
) -> np.ndarray:
    """The motor torques ``robot`` (with friction ``friction_model``, ``friction``) needs for ``data``'s motion.

    The least-squares ``tau`` with ``B tau = Y pi + Phi phi`` at each sample (on a robot with a
    passive pitch its row is one more equation of the wheel torques; on the general evaluator
    both sides without the set-aside rows' force directions, where a combination of the motors
    may move nothing: of those the least-norm, :func:`determined_torques`).

    Args:
        data: a log with ``udot`` (:func:`~.log.accelerations`).

    Returns:
        shape ``(len(data), n_torques)`` [N m].

    Raises:
        InvalidInputError: ``data`` without ``udot``; one of ``friction_model`` and ``friction`` without the other.
    """
    if data.udot is None:
        raise InvalidInputError("data.udot", "accelerations (krang_dyn.identification.accelerations)", "None")
    if (friction_model is None) != (friction is None):
        given, missing = ("friction_model", "friction") if friction is None else ("friction", "friction_model")
        raise InvalidInputError(missing, f"given with {given} (both or neither)", "None")
    out = np.empty((len(data), robot.n_torques))
    parameters = robot.dynamic_parameters()
    for i in range(len(data)):
        q, u = data.q[i], data.u[i]
        F = robot.regressor(q, u, data.udot[i]) @ parameters
        if friction_model is not None:
            F = F + friction_model.regressor(robot, q, u) @ friction
        B = robot.input_matrix(q)
        P = constraint_free(robot, q, u)
        if P is not None:
            F, B = P @ F, P @ B
        out[i] = np.linalg.lstsq(B, F, rcond=TORQUE_RCOND)[0]
    return out


def compare_torques(
    robot: WheeledRobot,
    log: Any,
    filter: Differentiation = DEFAULT_FILTER,
    friction_model: FrictionModel | None = None,
    friction: np.ndarray | None = None,
) -> TorqueComparison:
    """``log``'s torques against what ``robot`` needs for its motion, both through ``filter``.

    With the true robot's parameters the residual is what the log's noise alone leaves through
    that differentiation: the floor an estimate's residual is measured against.  The measured
    side is the part of the torques the motion determines (:func:`determined_torques`; all of
    them but on the general evaluator with force-carrying set-aside rows).
    """
    data = accelerations(read_log(robot, log), filter, robot)
    return TorqueComparison(
        data.t, determined_torques(robot, data), model_torques(robot, data, friction_model, friction)
    )


def identify(
    robot: WheeledRobot,
    log: Any,
    *,
    filter: Differentiation = DEFAULT_FILTER,
    friction: FrictionModel | None = DEFAULT_FRICTION,
    base: BaseParameters | None = None,
    stride: int = 1,
) -> Identification:
    """Identify ``robot``'s inertial parameters and friction from ``log``.

    Args:
        robot: the nominal robot: its kinematics are trusted, its inertias are the prior.
        log: ``t``, ``q``, ``u``, ``tau`` (and optionally ``udot``): a ``SimulationResult``, an
            ``.npz`` or ``.csv`` path, a :class:`~.log.Log` or a dict of arrays (:func:`~.log.read_log`).
        filter: how the accelerations are estimated where the log has no ``udot`` (:mod:`.log`):
            :class:`~.log.ZeroOrderHold` (torques held from each sample to the next) or a
            Savitzky-Golay :class:`~.log.Filter`.
        friction: the friction terms to fit, or None for none.
        base: the base parameters (default :func:`~.base_parameters.base_parameters` of ``robot``).
        stride: use every ``stride``-th sample (after filtering).

    Returns:
        an :class:`Identification`.

    Raises:
        InvalidInputError: a bad log (see :func:`~.log.read_log`), too few samples for the
            parameters, torques all zero, a bad ``stride``.
    """
    if not isinstance(robot, WheeledRobot):
        raise InvalidTypeError("robot", "a WheeledRobot", type(robot).__name__)
    if not isinstance(stride, int) or stride < 1:
        raise InvalidInputError("stride", "a positive int", repr(stride))
    friction_model = friction if friction is not None else FrictionModel(joints=False, wheels=False)
    base = base if base is not None else base_parameters(robot)
    given = read_log(robot, log)
    data = accelerations(given, filter, robot).select(slice(None, None, stride))
    assert data.udot is not None
    n, m = len(data), robot.n_speeds
    names = friction_model.names(robot)
    columns = base.rank + len(names)
    if n * m < 2 * columns:
        raise InvalidInputError("log", f"at least {int(np.ceil(2 * columns / m))} samples", f"{n}")
    X = np.empty((n, m, columns))
    b = np.empty((n, m))
    for i in range(n):
        q, u = data.q[i], data.u[i]
        X[i, :, : base.rank] = base.regressor(robot.regressor(q, u, data.udot[i]))
        X[i, :, base.rank :] = friction_model.regressor(robot, q, u)
        b[i] = robot.input_matrix(q) @ data.tau[i]
        P = constraint_free(robot, q, u)
        if P is not None:  # the set-aside rolling rows' unknown force E^T lambda: only what it cannot reach
            X[i], b[i] = P @ X[i], P @ b[i]
    # iteratively reweighted least squares: each speed's rows by their residual's RMS (only the
    # weights' ratios matter, so they are compared normalized)
    scale = np.sqrt(np.mean(b**2, axis=0)).max()
    if not scale > 0.0:  # Y pi = 0 at every sample: pi only up to a factor
        raise InvalidInputError("log['tau']", "torques not all zero (without any, only ratios of parameters)", "0")
    estimate = _lstsq(X.reshape(n * m, columns), b.ravel())
    weights = np.ones(m)
    for _ in range(REWEIGHTINGS):
        rms = np.sqrt(np.mean((b - X @ estimate) ** 2, axis=0))
        new_weights = 1.0 / np.maximum(rms, 1e-9 * scale)
        new_weights /= new_weights.max()
        change = float(np.abs(new_weights / weights - 1.0).max())
        weights = new_weights
        estimate = _lstsq((X * weights[None, :, None]).reshape(n * m, columns), (b * weights[None, :]).ravel())
        if change < WEIGHT_TOLERANCE:
            break
    Xw = (X * weights[None, :, None]).reshape(n * m, columns)
    bw = (b * weights[None, :]).ravel()
    residual = bw - Xw @ estimate
    Rfull = scipy.linalg.qr(Xw, mode="r")[0][:columns]
    sigma2 = float(residual @ residual) / max(n * m - columns, 1)
    information_inverse = (
        scipy.linalg.cho_solve((Rfull.T, True), np.eye(columns))
        if _full_rank(Rfull)
        else np.full((columns, columns), np.inf)
    )
    covariance = sigma2 * information_inverse
    beta_hat, phi_hat = estimate[: base.rank], estimate[base.rank :]
    parameters, phi = _consistent(robot, base, Rfull, beta_hat, phi_hat)
    identified = robot.with_dynamic_parameters(parameters)
    return Identification(
        robot=identified,
        parameters=parameters,
        base=base,
        beta=beta_hat,
        beta_consistent=base.of(parameters),
        friction=phi,
        friction_names=names,
        friction_model=friction_model,
        covariance=covariance,
        residual_rms=np.sqrt(np.mean((b - X @ estimate) ** 2, axis=0)),
        filter=None if given.udot is not None else filter,
    )


def constraint_free(robot: WheeledRobot, q: np.ndarray, u: np.ndarray) -> np.ndarray | None:
    """``I - V^T V``, shape ``(n_speeds, n_speeds)``, or None where no set-aside row carries force.

    ``V``: the unit directions (right singular vectors) of the general evaluator's set-aside
    rolling rows ``E`` whose singular value is above the core's ``rank_tolerance``
    (:data:`~krang_dyn.model.speed_choice.SET_ASIDE_TOLERANCE`): the directions of the unknown force
    ``E^T lambda``.  Below it the model holds no force (Upkie's wheels within 1 mm of coaxial), every
    row of the equations holds as it is, and none is dropped.  None on a two-wheeled base.
    """
    E = robot.core.set_aside_constraints(q, u)[0]
    if not E.size:
        return None
    _, sigma, Vt = np.linalg.svd(E, full_matrices=False)
    V = Vt[sigma > robot.core.rank_tolerance]
    if not len(V):
        return None
    return np.eye(robot.n_speeds) - V.T @ V


def determined_torques(robot: WheeledRobot, data: Log) -> np.ndarray:
    """The part of ``data``'s torques that its motion determines, shape ``(len(data), n_torques)`` [N m].

    ``pinv(B') B' tau`` at each sample, ``B' = P B`` (``P`` :func:`constraint_free`, where there is
    one): a combination of the motors whose generalized force lies wholly in the set-aside rows' force
    directions moves nothing (Upkie with its contacts apart: opposite wheel torques, with the legs'
    share of their reaction, only squeeze the wheels against the ground), and no model of the motion
    can tell it; it is dropped (the same ``rcond`` as :func:`model_torques`).  ``tau`` itself where
    ``B'`` has full column rank (every robot without a force-carrying set-aside row).
    """
    out = np.array(data.tau, dtype=float)
    for i in range(len(data)):
        P = constraint_free(robot, data.q[i], data.u[i])
        if P is None:
            continue
        B = P @ robot.input_matrix(data.q[i])
        out[i] = np.linalg.pinv(B, rcond=TORQUE_RCOND) @ (B @ out[i])
    return out


def _lstsq(X: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Least squares by one QR of ``[X, b]`` (many rows, few columns), columns scaled to unit norm."""
    # column scaling: the parameters span many orders of magnitude (kg to kg m^2 of a wrist)
    norms = np.linalg.norm(X, axis=0)
    norms[norms == 0] = 1.0
    R = scipy.linalg.qr(np.column_stack([X / norms, b]), mode="r")[0]
    n = X.shape[1]
    return np.linalg.lstsq(R[:n, :n], R[:n, n], rcond=None)[0] / norms


def _full_rank(R: np.ndarray) -> bool:
    d = np.abs(np.diag(R))
    return bool(d.min() > 1e-12 * d.max())


def _pseudo_inertia_metric_inverse_root() -> np.ndarray:
    """``G^{-1/2}``, shape ``(10, 10)``, where ``|J(pi)|_F^2 = pi^T G pi`` (``J``: the pseudo-inertia)."""
    J_map = np.column_stack([pseudo_inertia(e).ravel() for e in np.eye(10)])
    values, vectors = np.linalg.eigh(J_map.T @ J_map)
    return (vectors / np.sqrt(values)) @ vectors.T


_PSEUDO_INERTIA_METRIC_INVERSE_ROOT = _pseudo_inertia_metric_inverse_root()


def _alternating_projections(
    start: np.ndarray, K: np.ndarray, goal: np.ndarray, metric_root: np.ndarray, sizes: list[float]
) -> np.ndarray | None:
    """Bodies ``pi`` (shape ``(10 n,)``) with ``K pi = goal``, each consistent, or None if not found.

    Alternating between the least change (``|metric_root^{-1} d pi|``) onto ``K pi = goal`` and
    each body's nearest consistent one (:func:`~.consistency.nearest_consistent`), from ``start``,
    at most :data:`PROJECTIONS` times; None also where the iterates stop being finite.
    """
    K_pinv = np.linalg.pinv(K @ metric_root, rcond=1e-10)

    def onto_data(pi: np.ndarray) -> np.ndarray:
        return pi + metric_root @ (K_pinv @ (goal - K @ pi))

    current = onto_data(start.copy())
    for _ in range(PROJECTIONS):
        if not np.isfinite(current).all():
            return None
        blocks = [current[10 * i : 10 * i + 10] for i in range(len(sizes))]
        if all(is_consistent(block, 1e-9 * block[0]) for block in blocks):
            return current
        current = onto_data(
            np.concatenate([nearest_consistent(block, size) for block, size in zip(blocks, sizes, strict=True)])
        )
    return None


def _consistent(
    robot: WheeledRobot, base: BaseParameters, R: np.ndarray, beta_hat: np.ndarray, phi_hat: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Step 2 of the module: the consistent ``pi`` and the ``phi`` nearest to the estimate."""
    pi0 = robot.dynamic_parameters()
    n_bodies = len(pi0) // 10
    free = [k for k in range(n_bodies) if pi0[10 * k] > 0.0]
    scale = np.concatenate([pi0[10 * k] * np.array([1.0, *[LENGTH_SCALE] * 3, *[LENGTH_SCALE**2] * 6]) for k in free])
    free_index = np.concatenate([np.arange(10 * k, 10 * k + 10) for k in free])
    K_free = base.K[:, free_index]
    fixed_beta = base.K @ pi0 - K_free @ pi0[free_index]  # what the massless bodies contribute
    target = np.concatenate([beta_hat, phi_hat])
    information = float(np.sum(R**2)) / R.shape[1]
    prior = np.sqrt(PRIOR_WEIGHT * information)
    # the prior acts only where the data cannot: on the null space of K (in D's scaled coordinates)
    _, singular, Vt = np.linalg.svd(K_free * scale[None, :])
    rank = int(np.sum(singular > 1e-10 * singular[0]))
    null = Vt[rank:]  # (n_free - rank, n_free), orthonormal rows
    n_phi = len(phi_hat)

    n_free = 10 * len(free)

    def bodies(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        values, blocks = zip(
            *(log_cholesky_jacobian(theta[10 * i : 10 * i + 10]) for i in range(len(free))), strict=True
        )
        return np.concatenate(values), scipy.linalg.block_diag(*blocks)

    def residual(x: np.ndarray) -> np.ndarray:
        pi_free = bodies(x[:n_free])[0]
        estimate = np.concatenate([K_free @ pi_free + fixed_beta, x[n_free:]])
        return np.concatenate([R @ (estimate - target), prior * null @ ((pi_free - pi0[free_index]) / scale)])

    def jacobian(x: np.ndarray) -> np.ndarray:
        d_pi = bodies(x[:n_free])[1]
        d_estimate = np.zeros((len(target), len(x)))
        d_estimate[: base.rank, :n_free] = K_free @ d_pi
        d_estimate[base.rank :, n_free:] = np.eye(n_phi)
        return np.vstack(
            [R @ d_estimate, np.hstack([prior * null @ (d_pi / scale[:, None]), np.zeros((len(null), n_phi))])]
        )

    # start: the least change of pi that gives beta exactly, then alternating projections between that
    # affine set and the consistent bodies; where they meet, that is the answer (the data fitted
    # exactly, every body consistent).  The change is measured in D's scale first: on Krang the two
    # meet at once there.  But the bodies' nearest consistent J (eigenvalues clipped) is the Frobenius
    # one, another metric, so that iteration is no pair of projections and need not converge (on Upkie
    # it diverged).  Then in the metric where both are orthogonal projections, each body's
    # |J(pi_k)|_F / size_k (J the pseudo-inertia, linear in pi_k; size_k its nominal trace; the
    # clipping is that metric's projection whatever the bodies' weights), which converges where the
    # two sets meet (on Krang slowly: 630 iterations against 1, in an experiment).
    sizes = [float(np.trace(pseudo_inertia(pi0[10 * k : 10 * k + 10]))) for k in free]
    metrics = (
        np.diag(scale),
        scipy.linalg.block_diag(*(size * _PSEUDO_INERTIA_METRIC_INVERSE_ROOT for size in sizes)),
    )
    goal = beta_hat - fixed_beta
    for metric_root in metrics:
        met = _alternating_projections(pi0[free_index], K_free, goal, metric_root, sizes)
        if met is not None:
            parameters = pi0.copy()
            parameters[free_index] = met
            return parameters, phi_hat
    # they did not meet (the estimate is no physical robot's): from the nominal bodies, which are
    theta0 = np.concatenate([to_log_cholesky(pi0[10 * k : 10 * k + 10]) for k in free])
    x0 = np.concatenate([theta0, phi_hat])
    # trust-region reflective within +-THETA_RANGE of the start: the exponentials cannot overflow
    lower = np.concatenate([theta0 - THETA_RANGE, np.full(n_phi, -np.inf)])
    upper = np.concatenate([theta0 + THETA_RANGE, np.full(n_phi, np.inf)])
    solution = scipy.optimize.least_squares(
        residual,
        x0,
        jac=jacobian,
        bounds=(lower, upper),
        method="trf",
        x_scale="jac",
        xtol=1e-15,
        ftol=1e-15,
        gtol=1e-15,
        max_nfev=MAX_EVALUATIONS,
    )
    parameters = pi0.copy()
    parameters[free_index] = bodies(solution.x[:n_free])[0]
    return parameters, solution.x[n_free:]
