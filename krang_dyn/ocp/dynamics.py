"""The dynamics an optimal control problem integrates: a rolling robot's, or a fixed-base arm's.

Both give the same few things on the speeds' chart (:func:`krang_dyn.analysis.derivatives.chart`):
``q(delta) = on_ground(q (+) S(q) delta)``, one entry of ``delta`` per speed, so that a state
``(q, u)`` has a tangent ``(delta, du)`` of twice the speeds, as Crocoddyl's integrators expect.

* :class:`RollingDynamics`: any :class:`~krang_dyn.WheeledRobot`, accelerations from its core,
  derivatives from :func:`~krang_dyn.forward_dynamics_derivatives` (analytic where the speed map
  is constant; on the general path exact in the speeds and torques, central differences in the
  configuration), the ground forces as the affine map of
  the core (``contact_force_map``).
* :class:`FixedBaseDynamics`: a Pinocchio model of an arm bolted to the world, every joint
  driven (``S = I``, ``B = I``): the special case of the rolling model that Crocoddyl's own
  ``DifferentialActionModelFreeFwdDynamics`` also covers, against which the tests hold the action
  model.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from krang_dyn.analysis.derivatives import forward_dynamics_derivatives
from krang_dyn.errors import InvalidInputError, InvalidTypeError
from krang_dyn.model.core import SpeedModelCore
from krang_dyn.model.robot import WheeledRobot

IDENTITY_TOLERANCE = 1e-12
"""How close to a unit row a row of ``S`` must be to be a speed's own row."""


def chart_rows(S: np.ndarray) -> np.ndarray | None:
    """For each speed ``k``, the tangent row ``i`` with ``S[i] = e_k``, shape ``(n_speeds,)``; None if one has none.

    Those rows read the speeds' chart off a tangent displacement: ``delta = dv[rows]`` for
    ``dv = S delta``.
    """
    rows = []
    for k in range(S.shape[1]):
        unit = np.zeros(S.shape[1])
        unit[k] = 1.0
        hits = np.flatnonzero(np.abs(S - unit).max(axis=1) <= IDENTITY_TOLERANCE)
        if len(hits) == 0:
            return None
        rows.append(int(hits[0]))
    return np.asarray(rows)


class RollingDynamics:
    """A :class:`~krang_dyn.WheeledRobot` seen by the optimal control problem.

    Args:
        robot: the robot.

    Attributes:
        robot: the robot.  model: its full Pinocchio model (``nq``, ``nv``).
        n_speeds, n_torques: as the robot's.
        constant_speed_map: whether ``S`` is constant (two wheels hanging from a planar root).
    """

    def __init__(self, robot: WheeledRobot) -> None:
        if not isinstance(robot, WheeledRobot):
            raise InvalidTypeError("robot", "a WheeledRobot", type(robot).__name__)
        self.robot = robot
        self.model = robot.model
        self.n_speeds = robot.n_speeds
        self.n_torques = robot.n_torques
        self.constant_speed_map = bool(robot.core.analytic_derivatives)
        self._S = robot.core.speed_map(robot.configuration()) if self.constant_speed_map else None
        core = robot.core
        # the quasi-velocity path's core and its constant B, read once: every knot of a horizon calls these
        self._speed_path: tuple[SpeedModelCore, np.ndarray] | None = (
            (core, core.input_matrix(robot.configuration())) if isinstance(core, SpeedModelCore) else None
        )

    def speed_map(self, q: np.ndarray) -> np.ndarray:
        """``S(q)``, shape ``(nv, n_speeds)``: ``v = S u``."""
        return self._S if self._S is not None else self.robot.core.speed_map(q)

    def move(self, q: np.ndarray, delta: np.ndarray) -> np.ndarray:
        """``q(delta)``, the chart: ``on_ground(q (+) S(q) delta)``, shape ``(nq,)``."""
        moved = pin.integrate(self.model, q, self.speed_map(q).dot(delta))  # dot: matmul's numbers, sooner
        return moved if self.constant_speed_map else self.robot.core.on_ground(moved)

    def forward(self, q: np.ndarray, u: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """``udot``, shape ``(n_speeds,)``, under gravity, the speeds' effects and ``tau`` alone.

        Raises:
            RollingContactError: (general path) a wheel has no contact point (its axle vertical).
        """
        if self._speed_path is not None:
            speed_core, B = self._speed_path
            # the compiled edge forms B tau (summed in its own order: the same numbers to round-off)
            udot = speed_core.edge.forward_dynamics(q, u, tau)
            return udot if udot is not None else speed_core.forward_dynamics(q, u, B.dot(tau))
        core = self.robot.core
        return core.forward_dynamics(q, u, core.input_matrix(q) @ tau)

    def derivatives(
        self, q: np.ndarray, u: np.ndarray, tau: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(udot, d udot / d delta, d udot / d u, d udot / d tau)`` on the chart.

        :func:`~krang_dyn.forward_dynamics_derivatives`: analytical where the speed map is
        constant; on the general path exact in ``u`` and ``tau``, central differences of the
        core along the chart in ``delta``.  On the quasi-velocity path the same numbers from the
        core directly (:meth:`~krang_dyn.model.core.SpeedModelCore.forward_dynamics_chart_derivatives`),
        without the coordinates' columns nor the argument checks: the optimal control problem's
        states and controls have their sizes by construction.
        """
        if self._speed_path is not None:
            speed_core, B = self._speed_path
            udot, d_ddelta, d_du, a_inverse = speed_core.forward_dynamics_chart_derivatives(q, u, B.dot(tau))
            return udot, d_ddelta, d_du, a_inverse.dot(B)
        d = forward_dynamics_derivatives(self.robot, q, u, tau)
        return d.udot, d.d_ddelta, d.d_du, d.d_dtau

    def state_derivatives(self, q: np.ndarray, u: np.ndarray, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(d udot / d (delta, u), d udot / d tau)``, shapes ``(n, 2 n)``, ``(n, n_torques)``.

        :meth:`derivatives` with the state's two blocks side by side, as Crocoddyl's ``Fx``, and
        without ``udot`` (a knot has it from its ``calc``).
        """
        if self._speed_path is not None:
            speed_core, B = self._speed_path
            f_x, a_inverse = speed_core.forward_dynamics_state_derivatives(q, u, B.dot(tau))
            return f_x, a_inverse.dot(B)
        _, d_ddelta, d_du, d_dtau = self.derivatives(q, u, tau)
        return np.hstack((d_ddelta, d_du)), d_dtau

    def state_derivatives_into(
        self, q: np.ndarray, u: np.ndarray, tau: np.ndarray, f_x: np.ndarray, f_tau: np.ndarray
    ) -> None:
        """:meth:`state_derivatives` written into ``f_x`` ``(n, 2 n)`` and ``f_tau`` ``(n, n_torques)``.

        For a knot's ``Fx`` and ``Fu``, without the intermediate arrays.  On the quasi-velocity
        path the first two columns of ``f_x`` (the chart's forward and heading entries, on which
        the dynamics do not depend: zero) are not written, so ``f_x`` must hold zeros there (a
        knot's data, zero when made and written only here).
        """
        if self._speed_path is not None:
            speed_core, B = self._speed_path
            speed_core.forward_dynamics_state_derivatives_into(q, u, B.dot(tau), f_x, f_tau)
            return
        f_x[:], f_tau[:] = self.state_derivatives(q, u, tau)

    def contact_force_map(self, q: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The ground forces as ``D_udot udot + D_tau tau + d``, rows wheel-major (forward, lateral, normal)."""
        return self.robot.core.contact_force_map(q, u, [])


class FixedBaseDynamics:
    """An arm bolted to the world, every joint driven: ``S = I``, ``B = I``, Pinocchio's ABA.

    Args:
        model: a Pinocchio model without a floating or planar root.
    """

    constant_speed_map = True

    def __init__(self, model: pin.Model) -> None:
        if not isinstance(model, pin.Model):
            raise InvalidTypeError("model", "a pinocchio.Model", type(model).__name__)
        if model.nq != model.nv:
            raise InvalidInputError(
                "model",
                "a fixed-base model of revolute or prismatic joints (nq == nv)",
                f"nq={model.nq}, nv={model.nv}",
            )
        self.robot = None
        self.model = model
        self.n_speeds = self.n_torques = model.nv
        self._data = model.createData()
        self._S = np.eye(model.nv)

    def speed_map(self, q: np.ndarray) -> np.ndarray:
        """The identity, shape ``(nv, nv)``."""
        return self._S

    def move(self, q: np.ndarray, delta: np.ndarray) -> np.ndarray:
        """``q (+) delta``."""
        return pin.integrate(self.model, q, delta)

    def forward(self, q: np.ndarray, u: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """ABA, shape ``(nv,)``."""
        return pin.aba(self.model, self._data, q, u, tau).copy()

    def derivatives(
        self, q: np.ndarray, u: np.ndarray, tau: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Pinocchio's ABA derivatives (its tangent is the chart here)."""
        data = self._data
        pin.computeABADerivatives(self.model, data, q, u, tau)
        minv = data.Minv.copy()
        minv = np.triu(minv) + np.triu(minv, 1).T
        return data.ddq.copy(), data.ddq_dq.copy(), data.ddq_dv.copy(), minv

    def contact_force_map(self, q: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """No wheels: empty maps."""
        n = self.n_speeds
        return np.zeros((0, n)), np.zeros((0, n)), np.zeros(0)
