"""Trajectory optimization on the rolling model, with Crocoddyl (the ``ocp`` extra).

* :mod:`krang_dyn.ocp.dynamics`: the robot's dynamics on the speeds' chart (or a fixed-base arm's).
* :mod:`krang_dyn.ocp.state`: :class:`RollingState`, the Crocoddyl state ``(q, u)``.
* :mod:`krang_dyn.ocp.action`: :class:`DifferentialActionModelRolling`, Crocoddyl's differential
  action model of the robot, with Crocoddyl's costs and the rolling model's (:mod:`krang_dyn.ocp.costs`).
* :mod:`krang_dyn.ocp.constraints`: a knot's inequality constraints (mim-solvers' CSQP):
  :class:`GroundConstraints` (the ground margins), :class:`TorqueLimits`, :class:`ConstraintStack`.
* :mod:`krang_dyn.ocp.problem`: :class:`Problem` (goals by name, solved by FDDP or CSQP) and :class:`Plan`
  (knots, torques, Riccati gains; ``replay()`` on the plant).
* :mod:`krang_dyn.ocp.mpc`: :class:`MPC`, receding-horizon balance control within the motors' limits.
"""

from __future__ import annotations

from krang_dyn import extras

extras.require("ocp", "krang_dyn.ocp")

from krang_dyn.ocp.action import DifferentialActionModelRolling, RollingData  # noqa: E402
from krang_dyn.ocp.constraints import ConstraintStack, GroundConstraints, KnotConstraints, TorqueLimits  # noqa: E402
from krang_dyn.ocp.costs import (  # noqa: E402
    BasePose,
    CenterOfMass,
    FrameTranslation,
    GroundMargins,
    RollingTerm,
    StateResidual,
    joint_limits,
    state_regularization,
)
from krang_dyn.ocp.dynamics import FixedBaseDynamics, RollingDynamics  # noqa: E402
from krang_dyn.ocp.mpc import MPC, Weights  # noqa: E402
from krang_dyn.ocp.problem import Plan, PlanTracker, Problem  # noqa: E402
from krang_dyn.ocp.state import RollingState  # noqa: E402

__all__ = [
    "BasePose",
    "CenterOfMass",
    "ConstraintStack",
    "FrameTranslation",
    "DifferentialActionModelRolling",
    "FixedBaseDynamics",
    "GroundConstraints",
    "GroundMargins",
    "KnotConstraints",
    "MPC",
    "Plan",
    "PlanTracker",
    "Problem",
    "RollingData",
    "RollingDynamics",
    "RollingState",
    "RollingTerm",
    "StateResidual",
    "TorqueLimits",
    "Weights",
    "joint_limits",
    "state_regularization",
]
