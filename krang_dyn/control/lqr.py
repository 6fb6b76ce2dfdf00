"""Linear-quadratic regulators: continuous time, and sampled with a zero-order hold."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg

from krang_dyn import checks
from krang_dyn.errors import InvalidInputError, InvalidTypeError


@dataclass(frozen=True)
class LQR:
    """Infinite-horizon LQR for ``zdot = A z + B w``, cost ``int z^T Q z + w^T R w dt``.

    Attributes:
        gain: ``K``, shape ``(n_inputs, n_states)``; the control is ``w = -K z``.
        cost: ``P``, shape ``(n_states, n_states)``, the Riccati solution.
        closed_loop_eigenvalues: eigenvalues of ``A - B K``, shape ``(n_states,)`` [1/s].
    """

    gain: np.ndarray
    cost: np.ndarray
    closed_loop_eigenvalues: np.ndarray


def lqr(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray) -> LQR:
    """Solve the continuous algebraic Riccati equation (``scipy.linalg.solve_continuous_are``).

    Args:
        A: shape ``(n, n)``.  B: shape ``(n, m)``.  Q: shape ``(n, n)``, symmetric
        positive semi-definite.  R: shape ``(m, m)``, symmetric positive definite.

    Raises:
        InvalidTypeError: a matrix is not real (complex, text, ...).
        InvalidInputError: shapes disagree, an entry is not finite, ``Q`` is not symmetric
            positive semi-definite or ``R`` not symmetric positive definite, or no
            stabilizing solution exists (an unstable mode that ``B`` cannot reach, or that
            ``Q`` does not see).
    """
    A, B, Q, R = _system(A, B, Q, R)
    try:
        P = scipy.linalg.solve_continuous_are(A, B, Q, R)
    except (np.linalg.LinAlgError, ValueError) as error:
        raise InvalidInputError("A, B, Q, R", "a system with a stabilizing LQR solution", str(error)) from None
    K = np.linalg.solve(R, B.T @ P)
    _check_riccati(A.T @ P + P @ A - P @ B @ K + Q, P, Q)
    eigenvalues = np.linalg.eigvals(A - B @ K)
    if eigenvalues.real.max() >= 0:
        raise InvalidInputError(
            "A, B, Q, R",
            "a stable LQR closed loop (every unstable mode controllable and penalized)",
            f"largest real part {eigenvalues.real.max():.3g}",
        )
    return LQR(K, P, eigenvalues)


RICCATI_TOLERANCE = 1e-8
"""Largest Riccati residual, relative to ``max(1, |P|, |Q|)``, of an answer taken as a solution."""


def _check_riccati(residual: np.ndarray, P: np.ndarray, Q: np.ndarray) -> None:
    """Refuse SciPy's answer where it does not solve the Riccati equation.

    That happens at a mode on the stability boundary that no input reaches: no stabilizing solution
    exists, and the closed loop can look stable by round-off alone.
    """
    size = np.abs(residual).max() / max(1.0, np.abs(P).max(), np.abs(Q).max())
    if not size <= RICCATI_TOLERANCE:
        raise InvalidInputError(
            "A, B, Q, R",
            "a system with a stabilizing LQR solution (every mode on the stability boundary reached by an input)",
            f"a Riccati residual of {size:.3g} (relative) in the best answer",
        )


def _system(A: Any, B: Any, Q: Any, R: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(A, B, Q, R)`` as finite real matrices of agreeing shapes, ``Q`` PSD and ``R`` PD, or raise by name."""
    A = _real_matrix(A, "A")
    n = A.shape[0]
    if A.shape != (n, n) or n == 0:
        raise InvalidInputError("A", "a square matrix (n, n), n >= 1", f"shape {A.shape}")
    B = _real_matrix(B, "B")
    if B.shape[0] != n or B.shape[1] == 0:
        raise InvalidInputError("B", f"shape ({n}, m), m >= 1 (A is {A.shape})", f"shape {B.shape}")
    m = B.shape[1]
    Q, R = checks.matrix(Q, (n, n), "Q"), checks.matrix(R, (m, m), "R")
    for name, weight, definite in (("Q", Q, False), ("R", R, True)):
        if not np.allclose(weight, weight.T, rtol=1e-10, atol=1e-12 * np.abs(weight).max()):
            raise InvalidInputError(
                name, "a symmetric matrix", f"largest asymmetry {np.abs(weight - weight.T).max():.3g}"
            )
        eigenvalues = np.linalg.eigvalsh(weight)
        floor = 1e-12 * max(1.0, float(np.abs(eigenvalues).max()))
        if definite and not eigenvalues.min() > floor:
            raise InvalidInputError(
                name, "a positive definite matrix (every input weighted)", f"least eigenvalue {eigenvalues.min():.3g}"
            )
        if not definite and eigenvalues.min() < -floor:
            raise InvalidInputError(
                name, "a positive semi-definite matrix", f"least eigenvalue {eigenvalues.min():.3g}"
            )
    return A, B, Q, R


def _real_matrix(value: Any, name: str) -> np.ndarray:
    """``value`` as a finite real 2-d array (any shape), or raise by name."""
    if value is None or isinstance(value, (str, bytes, Mapping)):
        raise InvalidTypeError(name, "a real matrix", type(value).__name__)
    try:
        shape = np.shape(value)
    except ValueError as error:  # a ragged nested sequence
        raise InvalidTypeError(name, "a real matrix", f"a ragged sequence ({error})") from None
    if len(shape) != 2:
        raise InvalidInputError(name, "a 2-d matrix", f"shape {shape}")
    return checks.matrix(value, shape, name)


def zero_order_hold(A: np.ndarray, B: np.ndarray, period: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact sampling of ``zdot = A z + B w`` with ``w`` held over each ``period`` [s].

    ``z_{k+1} = Ad z_k + Bd w_k``, from one matrix exponential of ``[[A, B], [0, 0]] period``.
    """
    n, m = B.shape
    block = np.zeros((n + m, n + m))
    block[:n, :n], block[:n, n:] = A, B
    sampled = scipy.linalg.expm(block * period)
    return sampled[:n, :n], sampled[:n, n:]


@dataclass(frozen=True)
class DiscreteLQR:
    """Infinite-horizon LQR of the sampled system ``z_{k+1} = Ad z_k + Bd w_k``.

    Attributes:
        gain: ``K``, shape ``(n_inputs, n_states)``; the control held over each period is ``w_k = -K z_k``.
        cost: ``P``, the discrete Riccati solution, shape ``(n_states, n_states)``.
        closed_loop_eigenvalues: eigenvalues of ``Ad - Bd K``, shape ``(n_states,)`` (inside the unit circle).
        period: the sampling period [s].
    """

    gain: np.ndarray
    cost: np.ndarray
    closed_loop_eigenvalues: np.ndarray
    period: float


def discrete_lqr(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray, period: float) -> DiscreteLQR:
    """LQR for the continuous system ``(A, B)`` sampled with a zero-order hold at ``period``.

    The continuous weights become ``Q period`` and ``R period`` per sample (the cost
    ``int z^T Q z + w^T R w dt`` by the rectangle rule); the gain comes from
    ``scipy.linalg.solve_discrete_are``, so it is designed for the held input, not
    sampled after the fact.

    Args:
        A: shape ``(n, n)``.  B: shape ``(n, m)``.  Q: shape ``(n, n)``, symmetric positive
            semi-definite.  R: shape ``(m, m)``, symmetric positive definite.  period: [s], > 0.

    Raises:
        InvalidTypeError: a matrix is not real.
        InvalidInputError: as :func:`lqr`, or the period is not > 0.
    """
    period = checks.positive(period, "period")
    A, B, Q, R = _system(A, B, Q, R)
    Ad, Bd = zero_order_hold(A, B, period)
    Qd, Rd = Q * period, R * period
    try:
        P = scipy.linalg.solve_discrete_are(Ad, Bd, Qd, Rd)
    except (np.linalg.LinAlgError, ValueError) as error:
        raise InvalidInputError("A, B", "a system with a stabilizing LQR solution", str(error)) from None
    K = np.linalg.solve(Rd + Bd.T @ P @ Bd, Bd.T @ P @ Ad)
    _check_riccati(Ad.T @ P @ Ad - P - Ad.T @ P @ Bd @ K + Qd, P, Qd)
    eigenvalues = np.linalg.eigvals(Ad - Bd @ K)
    if np.abs(eigenvalues).max() >= 1.0:
        raise InvalidInputError(
            "A, B", "a sampled closed loop inside the unit circle", f"spectral radius {np.abs(eigenvalues).max():.6g}"
        )
    return DiscreteLQR(K, P, eigenvalues, period)
