"""Continuous-time linear-quadratic regulator."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg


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
        raise ValueError(f"A must be (n, n) and B (n, m): got A {A.shape}, B {B.shape}")
    m = B.shape[1]
    if Q.shape != (n, n) or R.shape != (m, m):
        raise ValueError(f"Q must have shape {(n, n)} and R {(m, m)}: got Q {Q.shape}, R {R.shape}")
    try:
        P = scipy.linalg.solve_continuous_are(A, B, Q, R)
    except (np.linalg.LinAlgError, ValueError) as error:
        raise ValueError(f"no stabilizing LQR solution: {error}") from None
    K = np.linalg.solve(R, B.T @ P)
    eigenvalues = np.linalg.eigvals(A - B @ K)
    if eigenvalues.real.max() >= 0:
        raise ValueError(f"LQR closed loop is not stable (largest real part {eigenvalues.real.max():.3g}); "
                         "an unstable mode is not controllable or not penalized")
    return LQR(K, P, eigenvalues)
