"""Crocoddyl's differential action model of a rolling robot: ``udot = f(q, u, tau)`` and its costs.

:class:`DifferentialActionModelRolling` is a ``crocoddyl.DifferentialActionModelAbstract`` on a
:class:`~krang_dyn.ocp.state.RollingState`: state ``x = (q, u)``, control ``tau``
(``n_torques``), ``xout = udot`` from the robot's forward dynamics, ``Fx = (d udot / d delta,
d udot / d u)`` and ``Fu = d udot / d tau`` from its derivatives
(:meth:`~krang_dyn.ocp.dynamics.RollingDynamics.derivatives`).  Wrap it in Crocoddyl's
``IntegratedActionModelEuler`` (or ``IntegratedActionModelRK``) to make a shooting problem.

Its cost is the sum of two parts:

* ``costs``, a ``crocoddyl.CostModelSum`` on the same :class:`~krang_dyn.ocp.state.RollingState`,
  for Crocoddyl's residuals that hold on any state: ``ResidualModelControl`` (torque
  regularization).  (Crocoddyl's ``ResidualModelState`` takes a state other than its multibody
  one for a vector space: :class:`~krang_dyn.ocp.costs.StateResidual` replaces it.)
* ``terms``, the costs computed here (:mod:`krang_dyn.ocp.costs`), under Crocoddyl's
  activations: the state's regularization and the joint limits, a frame's position, the centre
  of mass, the base's world pose, the ground forces' margins (no lift-off, the friction cone).

Crocoddyl's multibody residuals (``ResidualModelFrameTranslation``, ``ResidualModelCoMPosition``)
and its ``DifferentialActionModelFreeFwdDynamics`` run Pinocchio compiled into crocoddyl's
binary; crocoddyl 3.2.1's (whose CMake configuration asks for Pinocchio 3.1) does not agree with
pin 4.1's: there a frame translation residual crashes and the free forward dynamics returns
accelerations other than ``pin.aba``'s.  So the kinematic costs are computed here with the
``pinocchio`` module itself, and nothing in this package hands a ``pinocchio.Data`` to crocoddyl.
"""

from __future__ import annotations

from collections.abc import Sequence

import crocoddyl
import numpy as np
import pinocchio as pin

from krang_dyn.errors import InvalidInputError, InvalidTypeError
from krang_dyn.ocp.constraints import KnotConstraints
from krang_dyn.ocp.costs import RollingTerm
from krang_dyn.ocp.dynamics import FixedBaseDynamics, RollingDynamics
from krang_dyn.ocp.state import RollingState


class DifferentialActionModelRolling(crocoddyl.DifferentialActionModelAbstract):
    """``udot = f(q, u, tau)`` with Crocoddyl costs and the rolling model's own (see the module).

    Args:
        state: the :class:`~krang_dyn.ocp.state.RollingState` (its ``dynamics`` is the robot's).
        costs: a ``crocoddyl.CostModelSum`` on ``state`` with ``nu = n_torques`` (default: an
            empty one, :attr:`costs`, to add to).
        terms: the Pinocchio-computed terms (:class:`~krang_dyn.ocp.costs.RollingTerm`), a list
            (:attr:`terms`, to append to).
        constraints: inequality constraints of a running knot
            (a :class:`~krang_dyn.ocp.constraints.KnotConstraints`: the ground margins, the torque
            limits, or a stack of them): ``ng`` and the bounds
            ``g_lb``, ``g_ub`` are its, ``data.g``, ``Gx``, ``Gu`` its rows at ``(x, tau)``, for
            mim-solvers' ``SolverCSQP`` (FDDP ignores them).  Default none (``ng = 0``).

    Attributes:
        dynamics: ``state.dynamics``.  rolling_state, costs, terms: as given.
    """

    def __init__(
        self,
        state: RollingState,
        costs: crocoddyl.CostModelSum | None = None,
        terms: Sequence[RollingTerm] = (),
        constraints: KnotConstraints | None = None,
    ) -> None:
        if not isinstance(state, RollingState):
            raise InvalidTypeError("state", "a krang_dyn.ocp.RollingState", type(state).__name__)
        self.dynamics: RollingDynamics | FixedBaseDynamics = state.dynamics
        nu = self.dynamics.n_torques
        if constraints is not None and not isinstance(constraints, KnotConstraints):
            raise InvalidTypeError(
                "constraints", "a krang_dyn.ocp.constraints.KnotConstraints", type(constraints).__name__
            )
        ng = constraints.ng if constraints is not None else 0
        crocoddyl.DifferentialActionModelAbstract.__init__(self, state, nu, 0, ng)
        self.constraints = constraints
        if constraints is not None:
            self.g_lb, self.g_ub = constraints.lower, constraints.upper
        self.rolling_state = state
        self.costs = costs if costs is not None else crocoddyl.CostModelSum(state, nu)
        if self.costs.nu != nu:
            raise InvalidInputError("costs", f"a CostModelSum with nu = {nu} (the torques)", f"nu = {self.costs.nu}")
        self.terms = list(terms)
        for term in self.terms:
            if not isinstance(term, RollingTerm):
                raise InvalidTypeError("terms", "krang_dyn.ocp.costs.RollingTerm objects", type(term).__name__)

    def cost_sum(self) -> crocoddyl.CostModelSum:
        """A new empty ``CostModelSum`` on the state, ``nu = n_torques``."""
        return crocoddyl.CostModelSum(self.rolling_state, self.dynamics.n_torques)

    def add_term(self, term: RollingTerm) -> None:
        """Append a Pinocchio-computed term (before :meth:`createData`)."""
        if not isinstance(term, RollingTerm):
            raise InvalidTypeError("term", "a krang_dyn.ocp.costs.RollingTerm", type(term).__name__)
        self.terms.append(term)

    def createData(self) -> RollingData:
        """This model's data (its own ``pinocchio.Data`` and cost data)."""
        return RollingData(self)

    def calc(self, data: RollingData, x: np.ndarray, u: np.ndarray | None = None) -> None:
        """``data.xout = udot``, ``data.cost`` (and ``data.g``); ``u=None`` (a terminal node): cost only."""
        x = np.asarray(x)
        q, speeds = self.rolling_state.split(x)
        terminal = u is None
        tau = np.zeros(self.nu) if terminal else np.asarray(u)
        if not np.isfinite(x).all():  # a line-search trial off the ground (RollingState.integrate): refused
            data.xout[:] = np.nan
            data.cost = np.nan
            if self.constraints is not None:
                data.g[:] = np.nan
            return
        model, pdata = self.rolling_state.model, data.pinocchio
        if data.needs_kinematics:
            pin.forwardKinematics(model, pdata, q)
            pin.updateFramePlacements(model, pdata)
        if data.needs_com:
            pin.centerOfMass(model, pdata, q, False)
        self.costs.calc(data.costs, x, tau)
        data.xout_[:] = 0.0 if terminal else self.dynamics.forward(q, speeds, tau)
        cost = data.costs.cost
        for term, term_data in zip(self.terms, data.terms, strict=True):
            cost += term.calc(term_data, self, data, q, speeds, tau, terminal)
        data.cost = cost
        if self.constraints is not None and not terminal:
            data.g[:] = self.constraints.values(data, q, speeds, tau)

    def calcDiff(self, data: RollingData, x: np.ndarray, u: np.ndarray | None = None) -> None:
        """``Fx, Fu`` and the cost's gradient and Gauss-Newton Hessian on the chart (after :meth:`calc`)."""
        x = np.asarray(x)
        q, speeds = self.rolling_state.split(x)
        terminal = u is None
        tau = np.zeros(self.nu) if terminal else np.asarray(u)
        n = self.dynamics.n_speeds
        if not terminal:
            _, d_ddelta, d_du, d_dtau = self.dynamics.derivatives(q, speeds, tau)
            data.Fx_[:, :n] = d_ddelta
            data.Fx_[:, n:] = d_du
            data.Fu_[:, :] = d_dtau
        if data.needs_kinematics:
            pin.computeJointJacobians(self.rolling_state.model, data.pinocchio, q)
        self.costs.calcDiff(data.costs, x, tau)
        c = data.costs
        # the cost sum's data hands out copies of its derivatives: the terms add to those
        out = Lx, Lu, Lxx, Lxu, Luu = c.Lx, c.Lu, c.Lxx, c.Lxu, c.Luu
        for term, term_data in zip(self.terms, data.terms, strict=True):
            term.calc_diff(term_data, self, data, q, speeds, tau, terminal, out)
        data.Lx_[:] = Lx
        data.Lu_[:] = Lu
        data.Lxx_[:, :] = Lxx
        data.Lxu_[:, :] = Lxu
        data.Luu_[:, :] = Luu
        if self.constraints is not None and not terminal:
            Gx, Gu = self.constraints.jacobians(data, q, speeds, tau)
            data.Gx[:, :] = Gx
            data.Gu[:, :] = Gu


class RollingData(crocoddyl.DifferentialActionDataAbstract):
    """Data of :class:`DifferentialActionModelRolling`: a ``pinocchio.Data``, the costs' and the terms' data."""

    def __init__(self, model: DifferentialActionModelRolling) -> None:
        crocoddyl.DifferentialActionDataAbstract.__init__(self, model)
        self.pinocchio = model.rolling_state.model.createData()
        self.collector = crocoddyl.DataCollectorAbstract()
        self.costs = model.costs.createData(self.collector)
        self.terms = [term.create_data() for term in model.terms]
        # Pinocchio's kinematics only where a term reads them (the terms are fixed by now)
        self.needs_kinematics = any(term.needs_kinematics for term in model.terms)
        self.needs_com = any(term.needs_com for term in model.terms)
        # views of the C++ data's matrices, taken once: every attribute read costs microseconds
        self.xout_, self.Fx_, self.Fu_ = self.xout, self.Fx, self.Fu
        self.Lx_, self.Lu_, self.Lxx_, self.Lxu_, self.Luu_ = self.Lx, self.Lu, self.Lxx, self.Lxu, self.Luu
