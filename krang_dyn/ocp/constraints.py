"""Inequality constraints of a running knot, ``lower <= g(x, tau) <= upper`` (mim-solvers' ``SolverCSQP``).

A knot's constraints are a :class:`KnotConstraints`: ``ng`` rows, their bounds, their values and
their Jacobians on the state's chart and the torques.

:class:`TorqueLimits` holds ``-limit <= tau <= limit``: SolverCSQP (mim-solvers 0.3.0) does not
read the knots' ``u_lb`` / ``u_ub``, so under CSQP the torque box is these rows (identity in the
torques, zero in the state).  :class:`ConstraintStack` stacks several on one knot.  The terminal
knot has no torques and carries none: SolverCSQP reads its ``ng`` (not ``ng_T``) and its ``g``.

:class:`GroundConstraints` holds, on every running knot, ``lower <= C f(x, tau)`` where ``f`` is
the wheel-major ground forces (forward, lateral, normal per wheel, [N]) from the ground forces'
affine map of the core (``f = D_udot udot + D_tau tau + d``,
:meth:`~krang_dyn.ocp.dynamics.RollingDynamics.contact_force_map`) and ``C`` stacks

* each wheel's normal force (:func:`~krang_dyn.analysis.ground_reactions.normal_rows`), bounded
  below by ``min_normal`` (no lift-off);
* the friction pyramid inscribed in the cone of ``mu``
  (:func:`~krang_dyn.analysis.ground_reactions.friction_pyramid`), bounded below by 0.

At a fixed state the rows are affine in the torques (``udot`` is); their Jacobians are
:func:`~krang_dyn.ocp.costs.force_jacobians`' times ``C``.  The same margins as a penalty are
:class:`~krang_dyn.ocp.costs.GroundMargins` (its friction margin on the smooth cone instead).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from krang_dyn import checks
from krang_dyn.analysis.ground_reactions import friction_pyramid, normal_rows
from krang_dyn.errors import InvalidInputError, InvalidTypeError
from krang_dyn.ocp.costs import force_jacobians, ground_margin_arguments


class KnotConstraints:
    """``lower <= g(x, tau) <= upper`` on a running knot; subclasses set the attributes and the two methods.

    Attributes:
        ng: the rows' count.  lower, upper: the bounds, shape ``(ng,)``.
    """

    ng: int
    lower: np.ndarray
    upper: np.ndarray

    def values(self, data: Any, q: np.ndarray, u: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """``g``, shape ``(ng,)``, after the knot's ``calc`` (``data.xout`` its ``udot``)."""
        raise NotImplementedError

    def jacobians(self, data: Any, q: np.ndarray, u: np.ndarray, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(d g / d x, d g / d tau)`` on the chart, shapes ``(ng, 2 n_speeds)``, ``(ng, n_torques)``.

        After ``calc`` and the dynamics' derivatives (``data.Fx``, ``data.Fu``).
        """
        raise NotImplementedError


class TorqueLimits(KnotConstraints):
    """``-limit <= tau <= limit`` as rows of a knot (see the module).

    Args:
        robot_dynamics: the :class:`~krang_dyn.ocp.dynamics.RollingDynamics` (or a fixed-base arm's).
        limit: the bounds [N m], positive, shape ``(n_torques,)``.
    """

    def __init__(self, robot_dynamics, limit: np.ndarray) -> None:
        n_torques, n_speeds = robot_dynamics.n_torques, robot_dynamics.n_speeds
        limit = checks.vector(limit, n_torques, "limit")
        if not (limit > 0).all():
            raise InvalidInputError("limit", "positive bounds [N m]", str(limit.tolist()))
        self.ng = n_torques
        self.lower, self.upper = -limit, limit.copy()
        self._Gx = np.zeros((n_torques, 2 * n_speeds))
        self._Gu = np.eye(n_torques)

    def values(self, data: Any, q: np.ndarray, u: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """``tau``, shape ``(n_torques,)`` [N m]."""
        return np.array(tau, dtype=float)

    def jacobians(self, data: Any, q: np.ndarray, u: np.ndarray, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(0, I)``, shapes ``(n_torques, 2 n_speeds)``, ``(n_torques, n_torques)``."""
        return self._Gx, self._Gu


class ConstraintStack(KnotConstraints):
    """Several :class:`KnotConstraints` on one knot, their rows in the given order."""

    def __init__(self, parts: list[KnotConstraints]) -> None:
        if not parts:
            raise InvalidInputError("parts", "at least one KnotConstraints", "none")
        for part in parts:
            if not isinstance(part, KnotConstraints):
                raise InvalidTypeError(
                    "parts", "krang_dyn.ocp.constraints.KnotConstraints objects", type(part).__name__
                )
        self.parts = list(parts)
        self.ng = sum(p.ng for p in self.parts)
        self.lower = np.concatenate([p.lower for p in self.parts])
        self.upper = np.concatenate([p.upper for p in self.parts])

    def values(self, data: Any, q: np.ndarray, u: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """The parts' values, stacked, shape ``(ng,)``."""
        return np.concatenate([p.values(data, q, u, tau) for p in self.parts])

    def jacobians(self, data: Any, q: np.ndarray, u: np.ndarray, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The parts' Jacobians, stacked."""
        pairs = [p.jacobians(data, q, u, tau) for p in self.parts]
        return np.vstack([gx for gx, _ in pairs]), np.vstack([gu for _, gu in pairs])


class GroundConstraints(KnotConstraints):
    """``lower <= C f`` on a knot's ground forces (see the module).

    Args:
        robot_dynamics: the :class:`~krang_dyn.ocp.dynamics.RollingDynamics`.
        min_normal: the smallest normal force on each wheel [N].
        mu: the friction coefficient whose cone the pyramid is inscribed in.

    Attributes:
        rows: ``C``, shape ``(ng, 3 n_wheels)``: ``n_wheels`` normal rows, then the pyramid's.
        lower, upper: the bounds, shape ``(ng,)`` [N] (``upper`` infinite).  ng: the rows' count.
    """

    def __init__(self, robot_dynamics, min_normal: float = 0.0, mu: float = 0.5) -> None:
        self.dynamics = robot_dynamics
        self.n_wheels, self.min_normal, self.mu = ground_margin_arguments(robot_dynamics, min_normal, mu)
        n_wheels = self.n_wheels
        normal = np.zeros((n_wheels, 3 * n_wheels))
        normal[np.arange(n_wheels), normal_rows(n_wheels)] = 1.0
        self.rows = np.vstack([normal, friction_pyramid(self.mu, n_wheels)])
        self.ng = len(self.rows)
        self.lower = np.concatenate([np.full(n_wheels, self.min_normal), np.zeros(self.ng - n_wheels)])
        self.upper = np.full(self.ng, np.inf)

    def values(self, data: Any, q: np.ndarray, u: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """``C f``, shape ``(ng,)`` [N], with ``data.xout`` the knot's ``udot``."""
        D_udot, D_tau, d = self.dynamics.contact_force_map(q, u)
        return self.rows @ (D_udot @ data.xout + D_tau @ tau + d)

    def jacobians(self, data: Any, q: np.ndarray, u: np.ndarray, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(d (C f) / d x, d (C f) / d tau)`` on the chart, shapes ``(ng, 2 n_speeds)``, ``(ng, n_torques)``.

        After ``calc`` and the dynamics' derivatives (``data.Fx``, ``data.Fu``).
        """
        _, Fx, Fu = force_jacobians(self.dynamics, data, q, u, tau)
        return self.rows @ Fx, self.rows @ Fu
