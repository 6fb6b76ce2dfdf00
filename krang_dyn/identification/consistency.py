r"""Physically consistent inertial parameters by the log-Cholesky parameterization (Rucker and Wensing, 2022).

A body's ten parameters are physically consistent (a positive mass with a density of mass
somewhere) exactly when its *pseudo-inertia*

    J = [[Sigma, h], [h^T, m]],   Sigma = tr(I)/2 * 1 - I,   h = m c,

(``I`` the rotational inertia about the body frame's origin) is positive definite.  Every such
``J`` is ``U U^T`` for exactly one upper-triangular ``U`` with a positive diagonal, and

    U = e^alpha [[e^d1, s12, s13, t1], [0, e^d2, s23, t2], [0, 0, e^d3, t3], [0, 0, 0, 1]]

maps the ten unconstrained numbers ``theta = (alpha, d1, d2, d3, s12, s23, s13, t1, t2, t3)``
onto every consistent body, smoothly and one to one.  Least squares over ``theta`` therefore
stays consistent without constraints.
"""

from __future__ import annotations

import numpy as np


def pseudo_inertia(parameters: np.ndarray) -> np.ndarray:
    """``J``, shape ``(4, 4)``, of one body's ten parameters (Pinocchio's order)."""
    m, hx, hy, hz, ixx, ixy, iyy, ixz, iyz, izz = parameters
    inertia = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    J = np.empty((4, 4))
    J[:3, :3] = 0.5 * np.trace(inertia) * np.eye(3) - inertia
    J[:3, 3] = J[3, :3] = (hx, hy, hz)
    J[3, 3] = m
    return J


def parameters_of(J: np.ndarray) -> np.ndarray:
    """The ten parameters of a pseudo-inertia ``J`` (shape ``(4, 4)``)."""
    sigma = J[:3, :3]
    inertia = np.trace(sigma) * np.eye(3) - sigma
    return np.array(
        [
            J[3, 3],
            J[0, 3],
            J[1, 3],
            J[2, 3],
            inertia[0, 0],
            inertia[0, 1],
            inertia[1, 1],
            inertia[0, 2],
            inertia[1, 2],
            inertia[2, 2],
        ]
    )


def is_consistent(parameters: np.ndarray, tolerance: float = 0.0) -> bool:
    """Whether the body's pseudo-inertia is positive definite (smallest eigenvalue above ``tolerance``)."""
    return bool(np.linalg.eigvalsh(pseudo_inertia(parameters)).min() > tolerance)


def nearest_consistent(parameters: np.ndarray, size: float, floor: float = 1e-6) -> np.ndarray:
    """The body nearest to ``parameters`` (Frobenius norm of ``J``), consistent with a margin.

    Its pseudo-inertia's eigenvalues are at least ``floor`` times ``size`` or its largest one.

    ``size``: the trace of a typical pseudo-inertia of this body (e.g. the nominal one's) [kg].
    """
    J = pseudo_inertia(parameters)
    values, vectors = np.linalg.eigh(J)
    bound = floor * max(size, float(values.max()))
    return parameters_of((vectors * np.maximum(values, bound)) @ vectors.T)


def _upper(theta: np.ndarray) -> np.ndarray:
    alpha, d1, d2, d3, s12, s23, s13, t1, t2, t3 = theta
    U = np.array(
        [
            [np.exp(d1), s12, s13, t1],
            [0.0, np.exp(d2), s23, t2],
            [0.0, 0.0, np.exp(d3), t3],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )
    return np.exp(alpha) * U


def from_log_cholesky(theta: np.ndarray) -> np.ndarray:
    """The ten parameters of ``theta`` (shape ``(10,)``): always a consistent body."""
    U = _upper(theta)
    return parameters_of(U @ U.T)


def to_log_cholesky(parameters: np.ndarray) -> np.ndarray:
    """``theta`` of a consistent body's ten parameters (the inverse of :func:`from_log_cholesky`).

    Raises:
        ValueError: the body is not consistent (its pseudo-inertia is not positive definite).
    """
    J = pseudo_inertia(parameters)
    flip = np.eye(4)[::-1]
    L = np.linalg.cholesky(flip @ J @ flip)  # raises LinAlgError (a ValueError) if not positive definite
    U = flip @ L @ flip  # upper triangular, J = U U^T
    scale = U[3, 3]
    V = U / scale
    return np.array(
        [
            np.log(scale),
            np.log(V[0, 0]),
            np.log(V[1, 1]),
            np.log(V[2, 2]),
            V[0, 1],
            V[1, 2],
            V[0, 2],
            V[0, 3],
            V[1, 3],
            V[2, 3],
        ]
    )


def _parameter_map() -> np.ndarray:
    """``P``, shape ``(10, 16)``: ``parameters_of(J) = P @ J.ravel()`` (the map is linear)."""
    P = np.empty((10, 16))
    for k in range(16):
        E = np.zeros(16)
        E[k] = 1.0
        P[:, k] = parameters_of(E.reshape(4, 4))
    return P


_P = _parameter_map()
_DIAGONAL = ((0, 0), (1, 1), (2, 2))
_OFF = ((0, 1), (1, 2), (0, 2), (0, 3), (1, 3), (2, 3))  # s12, s23, s13, t1, t2, t3


def log_cholesky_jacobian(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(pi, d pi / d theta)`` of one body, shapes ``(10,)`` and ``(10, 10)``, in closed form."""
    U = _upper(theta)
    scale = np.exp(theta[0])
    J = U @ U.T
    D = np.empty((10, 10))
    dU = np.zeros((10, 4, 4))
    dU[0] = U  # d/d alpha
    for k, (i, j) in enumerate(_DIAGONAL, start=1):
        dU[k, i, j] = U[i, j]
    for k, (i, j) in enumerate(_OFF, start=4):
        dU[k, i, j] = scale
    for k in range(10):
        dJ = dU[k] @ U.T
        D[:, k] = _P @ (dJ + dJ.T).ravel()
    return _P @ J.ravel(), D
