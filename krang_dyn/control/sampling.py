"""The balance controller's loop as it runs: sampled, its torques held over each period.

The controller reads the state every ``period`` seconds and holds its torques
in between (a zero-order hold), as :func:`krang_dyn.sim.simulate.simulate`
applies it.  About an equilibrium, with the full-state model
``zdot = A z + B tau`` (:func:`~krang_dyn.analysis.linearization.full_state_model`)
and the controller linearized as ``tau = tau_eq + F z``, the sampled loop is

    z_{k+1} = (Ad + Bd F) z_k,   (Ad, Bd) = zero-order hold of (A, B) at the period,

and it is stable iff the spectral radius of ``Ad + Bd F`` is below 1.  ``F``
holds the wheel gain on the wheel states and the joints' PD with gravity
compensation (the rows of :func:`~krang_dyn.analysis.linearization.pd_held_model`).
"""

from __future__ import annotations

import numpy as np

from krang_dyn.analysis.derivatives import inverse_dynamics_derivatives
from krang_dyn.analysis.equilibrium import Equilibrium, actuated_tree_speeds
from krang_dyn.analysis.linearization import full_state_model, wheel_states_of_full
from krang_dyn.control.gains import JointGains
from krang_dyn.control.lqr import zero_order_hold
from krang_dyn.model.robot import WheeledRobot


def balance_feedback(robot: WheeledRobot, equilibrium: Equilibrium, wheel_gain: np.ndarray,
                     gains: JointGains) -> np.ndarray:
    """``F``, shape ``(n_torques, 2 n_speeds)``: the balance controller's torques per full-state error."""
    n = robot.n_speeds
    joints = actuated_tree_speeds(robot)
    columns = np.concatenate(([2], np.arange(5, 5 + n - 2)))  # psi, then the tree coordinates
    zero = np.zeros(n)
    stiffness = inverse_dynamics_derivatives(robot, equilibrium.q, zero, zero).d_dq
    feedback = np.zeros((robot.n_torques, 2 * n))
    feedback[:2, wheel_states_of_full(robot)] = -wheel_gain
    feedback[2:, 1:n] = stiffness[np.ix_(joints, columns)]  # gravity compensation at the measured q
    feedback[2:, joints] -= np.diag(gains.kp)
    feedback[2:, n + joints] -= np.diag(gains.kd)
    return feedback


def sampled_spectral_radius(robot: WheeledRobot, equilibrium: Equilibrium, wheel_gain: np.ndarray,
                            gains: JointGains, period: float) -> float:
    """Largest eigenvalue magnitude of the sampled closed loop ``Ad + Bd F`` at ``period`` [s]."""
    model = full_state_model(robot, equilibrium)
    Ad, Bd = zero_order_hold(model.A, model.B, period)
    closed = Ad + Bd @ balance_feedback(robot, equilibrium, wheel_gain, gains)
    return float(np.abs(np.linalg.eigvals(closed)).max())
