"""The balance controller's loop as it runs: sampled, its torques held over each period.

The controller reads the state every ``period`` seconds and holds its torques
in between (a zero-order hold), as :func:`krang_dyn.sim.simulate.simulate`
applies it.  About an equilibrium, with the full-state model
``zdot = A z + B tau`` (:func:`~krang_dyn.analysis.linearization.full_state_model`)
and the controller linearized as ``tau = tau_eq + F z``, the sampled loop is

    z_{k+1} = (Ad + Bd F) z_k,   (Ad, Bd) = zero-order hold of (A, B) at the period,

and it is stable iff the spectral radius of ``Ad + Bd F`` is below 1.  ``F``
holds the wheel gain on the wheel states as the controller measures them
(:func:`~krang_dyn.analysis.linearization.wheel_state_map`), acting through the wheel
commands (:func:`~krang_dyn.analysis.linearization.wheel_inputs`), and the joints' PD with
gravity compensation (:func:`~krang_dyn.analysis.linearization.joint_feedback`).
"""

from __future__ import annotations

import numpy as np

from krang_dyn.analysis.equilibrium import Equilibrium
from krang_dyn.analysis.linearization import full_state_model, joint_feedback, wheel_inputs, wheel_state_map
from krang_dyn.control.gains import JointGains
from krang_dyn.control.lqr import zero_order_hold
from krang_dyn.model.robot import WheeledRobot


def balance_feedback(
    robot: WheeledRobot, equilibrium: Equilibrium, wheel_gain: np.ndarray, gains: JointGains
) -> np.ndarray:
    """``F``, shape ``(n_torques, 2 n_speeds)``: the balance controller's torques per full-state error."""
    wheel = -wheel_gain @ wheel_state_map(robot, equilibrium)
    return joint_feedback(robot, equilibrium, gains) + wheel_inputs(robot, equilibrium) @ wheel


def sampled_spectral_radius(
    robot: WheeledRobot, equilibrium: Equilibrium, wheel_gain: np.ndarray, gains: JointGains, period: float
) -> float:
    """Largest eigenvalue magnitude of the sampled closed loop ``Ad + Bd F`` at ``period`` [s]."""
    model = full_state_model(robot, equilibrium)
    Ad, Bd = zero_order_hold(model.A, model.B, period)
    closed = Ad + Bd @ balance_feedback(robot, equilibrium, wheel_gain, gains)
    return float(np.abs(np.linalg.eigvals(closed)).max())
