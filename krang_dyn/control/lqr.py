"""Linear-quadratic regulators: continuous time, and sampled with a zero-order hold."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from krang_dyn import checks
from krang_dyn.errors import InvalidInputError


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
        ValueError: shapes disagree, or no stabilizing solution exists (an
            unstable mode that ``B`` cannot reach, or that ``Q`` does not see).
    """
    A, B, Q, R = (np.asarray(x, dtype=float) for x in (A, B, Q, R))
    n = A.shape[0]
    if A.shape != (n, n) or B.ndim != 2 or B.shape[0] != n:
        raise InvalidInputError("A, B", "shapes (n, n) and (n, m)", f"A {A.shape}, B {B.shape}")
    m = B.shape[1]
    if Q.shape != (n, n) or R.shape != (m, m):
        raise InvalidInputError("Q, R", f"shapes {(n, n)} and {(m, m)}", f"Q {Q.shape}, R {R.shape}")
    try:
        P = scipy.linalg.solve_continuous_are(A, B, Q, R)
    except (np.linalg.LinAlgError, ValueError) as error:
        raise InvalidInputError("A, B, Q, R", "a system with a stabilizing LQR solution", str(error)) from None
    K = np.linalg.solve(R, B.T @ P)
    eigenvalues = np.linalg.eigvals(A - B @ K)
    if eigenvalues.real.max() >= 0:
        raise InvalidInputError(
            "A, B, Q, R",
            "a stable LQR closed loop (every unstable mode controllable and penalized)",
            f"largest real part {eigenvalues.real.max():.3g}",
        )
    return LQR(K, P, eigenvalues)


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
        InvalidInputError: shapes disagree, the period is not > 0, or no stabilizing solution exists.
    """
    period = checks.positive(period, "period")
    A, B, Q, R = (np.asarray(x, dtype=float) for x in (A, B, Q, R))
    n = A.shape[0] if A.ndim == 2 else -1
    if A.shape != (n, n) or B.ndim != 2 or B.shape[0] != n:
        raise InvalidInputError("A, B", "shapes (n, n) and (n, m)", f"A {A.shape}, B {B.shape}")
    m = B.shape[1]
    if Q.shape != (n, n) or R.shape != (m, m):
        raise InvalidInputError("Q, R", f"shapes {(n, n)} and {(m, m)}", f"Q {Q.shape}, R {R.shape}")
    Ad, Bd = zero_order_hold(A, B, period)
    Qd, Rd = Q * period, R * period
    try:
        P = scipy.linalg.solve_discrete_are(Ad, Bd, Qd, Rd)
    except (np.linalg.LinAlgError, ValueError) as error:
        raise InvalidInputError("A, B", "a system with a stabilizing LQR solution", str(error)) from None
    K = np.linalg.solve(Rd + Bd.T @ P @ Bd, Bd.T @ P @ Ad)
    eigenvalues = np.linalg.eigvals(Ad - Bd @ K)
    if np.abs(eigenvalues).max() >= 1.0:
        raise InvalidInputError(
            "A, B", "a sampled closed loop inside the unit circle", f"spectral radius {np.abs(eigenvalues).max():.6g}"
        )
    return DiscreteLQR(K, P, eigenvalues, period)
