r"""The tick's quadratic program, built from tasks and constraints, on one warm-started ProxQP.

.. math::

    \min_{\dot u} \sum_{\text{tasks}} \sum_i w_i (J_i \dot u - r_i)^2
    \quad \text{s.t.} \quad E \dot u = e, \quad l \le C \dot u \le h

with ``E, e`` the rows of the dynamics that no motor drives (the tick state's) and
``C, l, h`` the constraints' rows stacked in order.  The ProxQP (dense) object is kept
between ticks and starts from the previous solution.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from krang_dyn.control.wbc.constraints import Constraint
from krang_dyn.control.wbc.state import TickState
from krang_dyn.control.wbc.tasks import Task
from krang_dyn.errors import InfeasibleControlError, MissingExtraError

try:
    import proxsuite  # type: ignore[import-untyped]
except ModuleNotFoundError as missing:  # the pip line, also for code that imports this module directly
    raise MissingExtraError("krang_dyn.control.wbc", "wbc", "proxsuite") from missing

PRIMAL_TOLERANCE = 1e-4
"""Largest primal residual of a solution that is accepted (ProxQP's ``pri_res``)."""


class WholeBodyQP:
    """One QP a tick over ``udot``: :meth:`solve`.

    Args:
        n_speeds: unknowns.  n_equalities: rows of ``E``.  n_inequalities: rows of ``C`` (the
            constraints' sizes summed).
    """

    def __init__(self, n_speeds: int, n_equalities: int, n_inequalities: int) -> None:
        self.dimensions = (n_speeds, n_equalities, n_inequalities)
        self._qp = self._new()
        self._initialized = False
        self._C, self._low, self._high = (
            np.zeros((n_inequalities, n_speeds)),
            np.zeros(n_inequalities),
            np.zeros(n_inequalities),
        )
        self._rows, self._targets, self._weights = (
            np.zeros((4 * n_speeds, n_speeds)),
            np.zeros(4 * n_speeds),
            np.zeros(4 * n_speeds),
        )

    @property
    def iterations(self) -> int:
        """ProxQP's iterations at the last solve."""
        return int(self._qp.results.info.iter)

    def solve(self, state: TickState, tasks: Sequence[Task], constraints: Sequence[Constraint]) -> np.ndarray:
        """``udot``, shape ``(n_speeds,)``, of the tasks' cost under the constraints at ``state``.

        Raises:
            InfeasibleControlError: ProxQP finds no solution (a later call starts a fresh solver).
        """
        rows, targets, weights, start = self._rows, self._targets, self._weights, 0
        for task in tasks:  # stacked: one product for all (on matrices this small each call costs ~10 us)
            J, r, w = task.rows(state)
            end = start + len(w)
            if end > len(weights):
                rows, targets, weights = self._grow(2 * end)
            rows[start:end], targets[start:end], weights[start:end] = J, r, w
            start = end
        weighted = rows[:start].T * weights[:start]
        H, g = weighted.dot(rows[:start]), -weighted.dot(targets[:start])
        C, low, high, start = self._C, self._low, self._high, 0
        for constraint in constraints:
            end = start + constraint.size
            C[start:end], low[start:end], high[start:end] = constraint.rows(state)
            start = end
        assert start == len(low), "the constraints' sizes sum to the rows the QP was built with"

        qp = self._qp
        if self._initialized:
            qp.update(H, g, state.equality_matrix, state.equality_vector, C, low, high)
        else:
            qp.init(H, g, state.equality_matrix, state.equality_vector, C, low, high)
            self._initialized = True
        qp.solve()
        info, x = qp.results.info, qp.results.x
        residual = float(info.pri_res)
        if (
            info.status != proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED
            or not np.isfinite(x).all()
            or residual > PRIMAL_TOLERANCE
        ):
            status = str(info.status).split(".")[-1]
            self._qp, self._initialized = self._new(), False
            raise InfeasibleControlError(
                "the whole-body QP has no solution within the constraints "
                "(dynamics, torque and joint limits, wheel contacts)",
                state.t,
                status,
                residual,
            )
        return x.copy()

    def _grow(self, size: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Room for ``size`` task rows (their matrix, targets and weights), the rows so far kept."""
        kept = len(self._weights)
        rows, targets, weights = np.zeros((size, self.dimensions[0])), np.zeros(size), np.zeros(size)
        rows[:kept], targets[:kept], weights[:kept] = self._rows, self._targets, self._weights
        self._rows, self._targets, self._weights = rows, targets, weights
        return rows, targets, weights

    def _new(self):
        qp = proxsuite.proxqp.dense.QP(*self.dimensions)
        qp.settings.eps_abs = 1e-6
        qp.settings.max_iter = 500  # a few tens suffice when a solution exists; more only delays the error
        qp.settings.max_iter_in = 100
        qp.settings.initial_guess = proxsuite.proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
        qp.settings.verbose = False
        return qp
