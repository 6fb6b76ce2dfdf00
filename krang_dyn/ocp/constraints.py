"""The ground forces' margins as inequality constraints of a knot (mim-solvers' ``SolverCSQP``).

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
from krang_dyn.errors import InvalidInputError
from krang_dyn.ocp.costs import force_jacobians


class GroundConstraints:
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
        n_wheels = robot_dynamics.robot.n_wheels if robot_dynamics.robot is not None else 0
        if n_wheels == 0:
            raise InvalidInputError("robot_dynamics", "a robot on wheels", "a fixed base")
        self.dynamics = robot_dynamics
        self.n_wheels = n_wheels
        self.min_normal = checks.real(min_normal, "min_normal")
        self.mu = checks.positive(mu, "mu")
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
