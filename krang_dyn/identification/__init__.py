"""Identification on the rolling model.

Inertial parameters and friction from logged motion, the centre of mass from balanced poses.

The regressor itself is the robot's (:meth:`krang_dyn.model.robot.WheeledRobot.regressor`);
here: the base parameters (:mod:`.base_parameters`), logs and their accelerations
(:mod:`.log`), physical consistency (:mod:`.consistency`), friction (:mod:`.friction`), the
estimate (:mod:`.estimate`), excitation trajectories (:mod:`.excitation`), the centre of mass
from balanced poses (:mod:`.com`) and the URDF of an estimate (:mod:`.urdf_export`).
"""

from krang_dyn.identification.base_parameters import BaseParameters, base_parameters
from krang_dyn.identification.com import ComEstimate, RecursiveCom, com_from_balance
from krang_dyn.identification.estimate import (
    Identification,
    TorqueComparison,
    compare_torques,
    determined_torques,
    identify,
    model_torques,
)
from krang_dyn.identification.excitation import ExcitationController, FourierTrajectory, excitation_trajectory
from krang_dyn.identification.friction import FrictionModel
from krang_dyn.identification.log import Differentiation, Filter, Log, ZeroOrderHold, accelerations, read_log

__all__ = [
    "BaseParameters",
    "ComEstimate",
    "Differentiation",
    "ExcitationController",
    "Filter",
    "FourierTrajectory",
    "FrictionModel",
    "Identification",
    "Log",
    "RecursiveCom",
    "TorqueComparison",
    "ZeroOrderHold",
    "accelerations",
    "base_parameters",
    "com_from_balance",
    "compare_torques",
    "determined_torques",
    "excitation_trajectory",
    "identify",
    "model_torques",
    "read_log",
]
