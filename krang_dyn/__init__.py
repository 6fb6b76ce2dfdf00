"""krang-dyn: whole-body dynamics of trees on two rolling wheels, from a URDF.

The data flow (:mod:`krang_dyn.model`): URDF (checked, joints locked) ->
Pinocchio model with a planar root on the ground frame under the axle ->
rolling-base speed map ``S`` -> reduced terms ``A``, ``C``, ``Q``, ``B``, ``J``
(:class:`WheeledRobot`).  Errors: :mod:`krang_dyn.errors`.
"""

from __future__ import annotations

from krang_dyn.errors import (
    InvalidInputError,
    InvalidTypeError,
    KrangDynError,
    NoEquilibriumError,
    SimulationError,
    UnstableControllerError,
    URDFError,
)
from krang_dyn.model.loader import load_robot
from krang_dyn.model.robot import InverseDynamics, WheeledRobot
from krang_dyn.model.rolling_base import BASE_COORDINATES, BASE_SPEEDS, WHEEL_TORQUES, RollingBase, SpeedLayout
from krang_dyn.model.summary import summary

__all__ = ["BASE_COORDINATES", "BASE_SPEEDS", "WHEEL_TORQUES", "InvalidInputError", "InvalidTypeError",
           "InverseDynamics", "KrangDynError", "NoEquilibriumError", "RollingBase", "SimulationError",
           "SpeedLayout", "URDFError", "UnstableControllerError", "WheeledRobot", "load_robot", "summary"]
