r"""The tick's quadratic program, built from tasks and constraints, on one warm-started ProxQP.

.. math::

    \min_{\dot u} \sum_{\text{tasks}} \sum_i w_i (J_i \dot u - r_i)^2
    \quad \text{s.t.} \quad E \dot u = e, \quad l \le C \dot u \le h

with ``E, e`` the rows of the dynamics that no motor drives (the tick state's) and
``C, l, h`` the constraints' rows stacked in order.  The ProxQP (dense) object is kept
between ticks and starts from the previous solution.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from krang_dyn.control.wbc.constraints import Constraint
from krang_dyn.control.wbc.state import TickState
from krang_dyn.control.wbc.tasks import Task
from krang_dyn.errors import InfeasibleControlError, InvalidInputError, MissingExtraError

try:
    import proxsuite  # type: ignore[import-untyped]
except ModuleNotFoundError as missing:  # the pip line, also for code that imports this module directly
    raise MissingExtraError("krang_dyn.control.wbc", "wbc", "proxsuite") from missing

PRIMAL_TOLERANCE = 1e-4
"""Largest primal residual of a solution that is accepted (ProxQP's ``pri_res``)."""


class _Blocks:
    """The task rows of one set of tasks, allocated once: each task writes its rows in place.

    ``rows`` (shape ``(k, n_speeds)``), ``targets`` and ``weights`` (``(k,)``) stack the tasks'
    ``J``, ``r`` and ``w``; ``weighted`` (shape ``(n_speeds, k)``) holds ``rows^T diag(w)``.
    """

    def __init__(self, tasks: Sequence[Task], n_speeds: int) -> None:
        self.tasks = tuple(tasks)
        self.given = tasks if isinstance(tasks, tuple) else None  # a tuple cannot change: compared by identity
        k = sum(task.size for task in self.tasks)
        self.rows, self.targets = np.zeros((k, n_speeds)), np.zeros(k)
        self.weights = np.concatenate([task.weights for task in self.tasks]) if self.tasks else np.zeros(0)
        if self.weights.shape != (k,):
            raise InvalidInputError(
                "tasks", "weights of shape (size,) each", f"{len(self.weights)} weights for {k} rows"
            )
        self.weighted = np.zeros((n_speeds, k))
        self.views = []
        start = 0
        for task in self.tasks:
            end = start + task.size
            self.views.append((task, self.rows[start:end], self.targets[start:end]))
            start = end


class WholeBodyQP:
    """One QP a tick over ``udot``: :meth:`solve`.

    The Hessian, gradient and constraint matrices are allocated once (the task rows once per set
    of tasks) and filled in place each tick; ProxQP is updated and warm-started from the last
    solution, initialized only at the first tick and after a failure.

    Args:
        n_speeds: unknowns.  n_equalities: rows of ``E``.  n_inequalities: rows of ``C`` (the
            constraints' sizes summed).
    """

    def __init__(self, n_speeds: int, n_equalities: int, n_inequalities: int) -> None:
        self.dimensions = (n_speeds, n_equalities, n_inequalities)
        self._qp = self._new()
        self._initialized = False
        self._H, self._g = np.zeros((n_speeds, n_speeds)), np.zeros(n_speeds)
        self._C, self._low, self._high = (
            np.zeros((n_inequalities, n_speeds)),
            np.zeros(n_inequalities),
            np.zeros(n_inequalities),
        )
        self._blocks = _Blocks((), n_speeds)
        self._constraints: tuple[Constraint, ...] | None = None
        self._constraint_views: list = []

    @property
    def iterations(self) -> int:
        """ProxQP's iterations at the last solve."""
        return int(self._qp.results.info.iter)

    def assemble(
        self, state: TickState, tasks: Sequence[Task], constraints: Sequence[Constraint]
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(H, g, E, e, C, low, high)`` of the QP at ``state`` (this QP's arrays, rewritten each tick).

        ``H = sum J^T diag(w) J``, ``g = -sum J^T diag(w) r`` over the tasks; ``E, e`` the state's.

        Raises:
            InvalidInputError: the constraints' sizes do not sum to ``n_inequalities``.
        """
        blocks = self._blocks
        if tasks is not blocks.given and not _same(tasks, blocks.tasks):  # the controller's tuple: the same object
            blocks = self._blocks = _Blocks(tasks, self.dimensions[0])
        for task, J, r in blocks.views:
            task.write(state, J, r)
        np.multiply(blocks.rows.T, blocks.weights, out=blocks.weighted)
        np.dot(blocks.weighted, blocks.rows, out=self._H)
        np.dot(blocks.weighted, blocks.targets, out=self._g)
        np.negative(self._g, out=self._g)
        if constraints is not self._constraints and (
            self._constraints is None or not _same(constraints, self._constraints)
        ):
            self._constraint_views = self._views(constraints)
            self._constraints = tuple(constraints)  # tuple() of a tuple is that tuple (identity)
        for constraint, C, low, high in self._constraint_views:
            constraint.write(state, C, low, high)
        return self._H, self._g, state.equality_matrix, state.equality_vector, self._C, self._low, self._high

    def solve(self, state: TickState, tasks: Sequence[Task], constraints: Sequence[Constraint]) -> np.ndarray:
        """``udot``, shape ``(n_speeds,)``, of the tasks' cost under the constraints at ``state``.

        Raises:
            InfeasibleControlError: ProxQP finds no solution (a later call starts a fresh solver).
        """
        qp = self._qp
        if self._initialized:
            qp.update(*self.assemble(state, tasks, constraints))
        else:
            qp.init(*self.assemble(state, tasks, constraints))
            self._initialized = True
        qp.solve()
        results = qp.results
        info, x = results.info, results.x
        residual = info.pri_res
        if (
            info.status != _SOLVED
            or not math.isfinite(x.dot(x))  # NaN or inf in any entry (finite ones are far below 1e154)
            or residual > PRIMAL_TOLERANCE
        ):
            status = str(info.status).split(".")[-1]
            self._qp, self._initialized = self._new(), False
            raise InfeasibleControlError(
                "the whole-body QP has no solution within the constraints "
                "(dynamics, torque and joint limits, wheel contacts)",
                state.t,
                status,
                float(residual),
            )
        return x.copy()

    def _views(self, constraints: Sequence[Constraint]) -> list:
        """Each constraint with its rows of ``C``, ``low``, ``high``."""
        views, start = [], 0
        for constraint in constraints:
            end = start + constraint.size
            views.append((constraint, self._C[start:end], self._low[start:end], self._high[start:end]))
            start = end
        if start != len(self._low):
            raise InvalidInputError(
                "constraints", f"sizes that sum to the QP's {len(self._low)} inequality rows", f"{start} rows"
            )
        return views

    def _new(self):
        qp = proxsuite.proxqp.dense.QP(*self.dimensions)
        qp.settings.eps_abs = 1e-6
        qp.settings.max_iter = 500  # a few tens suffice when a solution exists; more only delays the error
        qp.settings.max_iter_in = 100
        qp.settings.initial_guess = proxsuite.proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
        qp.settings.verbose = False
        return qp


def _same(given: Sequence[object], kept: Sequence[object]) -> bool:
    """The same objects in the same order."""
    return len(given) == len(kept) and all(a is b for a, b in zip(given, kept, strict=False))


_SOLVED = proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED
