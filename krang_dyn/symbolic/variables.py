"""Names and SymPy symbols of the equations' variables.

Speeds ``u`` are quasi-velocities: ``x`` is the forward speed of the axle
[m/s], the others are angular rates [rad/s].  The rolling base has the
coordinates X0, Y0 [m], ψ, θ_L, θ_R [rad]; the tree's joint coordinates [rad]
and their order come from the robot's
:class:`~krang_dyn.symbolic.description.TreeDescription`.  Torques are [N m].
"""

from __future__ import annotations

import sympy as sp

BASE_COORDINATES: tuple[str, ...] = ("x0", "y0", "psi", "theta_l", "theta_r")
"""The rolling base's coordinates: axle midpoint X0, Y0 [m], heading ψ, wheel angles θ_L, θ_R [rad]."""
BASE_SPEEDS: tuple[str, ...] = ("x", "psi")
"""The rolling base's speeds: forward quasi-velocity [m/s] and heading rate [rad/s], first in u."""
WHEEL_TORQUES: tuple[str, ...] = ("tau_l", "tau_r")
"""The wheel motors' torques [N m], the first columns of B."""


def torque_name(coordinate: str) -> str:
    """Torque driving a joint coordinate: ``q_w -> tau_w``, ``q_3l -> tau_3l``, ``elbow -> tau_elbow``."""
    return "tau_" + coordinate.removeprefix("q_")


def speed_symbol(name: str) -> sp.Symbol:
    """Speed symbol as in the report's MATLAB (``dx``, ``dpsi``, ``dq_imu`` …)."""
    return sp.Symbol("d" + name, real=True)


def accel_symbol(name: str) -> sp.Symbol:
    """Acceleration symbol (``ddx``, ``ddpsi``, ``ddq_imu`` …)."""
    return sp.Symbol("dd" + name, real=True)


def coord_symbol(name: str) -> sp.Symbol:
    """Coordinate symbol, named as the coordinate (``psi``, ``q_imu`` …)."""
    return sp.Symbol(name, real=True)
