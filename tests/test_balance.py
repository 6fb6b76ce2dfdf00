"""Equilibria, linear models and the balance controllers."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

import krang
from krang_dyn.analysis import equilibrium
from krang_dyn.control.balance import BalanceController, FullStateController
from krang_dyn.analysis.equilibrium import NoEquilibriumError, find_equilibrium
from krang_dyn.control.gains import BalanceGains, joint_gains, wheel_lqr
from krang_dyn.errors import InvalidInputError, InvalidTypeError
from krang_dyn.analysis.linearization import lumped_pendulum, pd_held_model, wheel_state_model, wheel_states_of_full
from krang_dyn.control.lqr import lqr
from krang_dyn.sim.simulation import simulate


@pytest.mark.parametrize("pose", sorted(krang.POSES))
def test_equilibrium_puts_the_com_over_the_axle_and_is_still(robot, pose):
    eq = find_equilibrium(robot, krang.POSES[pose])
    data = robot.model.createData()
    com = pin.centerOfMass(robot.model, data, eq.q)
    axle = data.oMi[1].translation + np.array([0, 0, robot.wheel_radius])
    assert abs(com[0] - axle[0]) <= 1e-10  # heading 0: x0 is the world x axis
    assert com[2] > axle[2]
    udot = robot.forward_dynamics(eq.q, np.zeros(robot.n_speeds), eq.torques)
    assert np.abs(udot).max() <= 1e-9
    assert np.abs(eq.torques[:2]).max() <= 1e-9


def test_no_equilibrium_is_an_exception(robot, monkeypatch):
    monkeypatch.setattr(equilibrium, "_com_offset", lambda robot, q: (0.05, 0.5))  # offset independent of pitch
    with pytest.raises(NoEquilibriumError, match="axle"):
        find_equilibrium(robot, krang.POSES["home"])


def test_locked_model_is_a_wheeled_pendulum(robot):
    """Joints locked, the x-pitch dynamics is a rigid pendulum on wheels: the lumped model's
    unstable eigenvalue agrees up to the (small) heading coupling of the asymmetric body."""
    for pose in krang.POSES.values():
        eq = find_equilibrium(robot, pose)
        full = wheel_state_model(robot, eq).eigenvalues().real.max()
        lumped = lumped_pendulum(robot, eq).linear_model().eigenvalues().real.max()
        assert abs(full - lumped) <= 1e-3 * lumped


def test_wheel_lqr_stabilizes_the_pd_held_whole_body(robot):
    eq = find_equilibrium(robot, krang.POSES["home"])
    gain = wheel_lqr(wheel_state_model(robot, eq)).gain
    held = pd_held_model(robot, eq, joint_gains(robot, eq.q))
    assert held.eigenvalues().real.max() > 1.0  # falls without the wheels
    selector = np.eye(held.A.shape[0])[wheel_states_of_full(robot)]
    closed = held.A - held.B @ gain @ selector
    assert np.linalg.eigvals(closed).real.max() < -0.1


def test_lqr_rejects_an_unreachable_unstable_mode():
    with pytest.raises(ValueError, match="stabiliz|stable"):
        lqr(np.array([[1.0, 0.0], [0.0, 2.0]]), np.array([[1.0], [0.0]]), np.eye(2), np.eye(1))


@pytest.mark.parametrize("kind", ["wheel", "full"])
def test_controllers_recover_from_a_tilt(robot, kind):
    pose = krang.POSES["home"]
    controller = BalanceController(robot, pose) if kind == "wheel" else FullStateController(robot, pose)
    eq = controller.equilibrium
    q = robot.configuration({**eq.coordinates, "q_imu": eq.pitch + 0.05})
    result = simulate(robot, q, duration=3.0, dt=1e-3, controller=controller, control_period=2e-3, progress=False)
    pitch_error = result.coordinate("q_imu") - eq.pitch
    assert np.abs(pitch_error[result.t >= 2.5]).max() < 5e-3
    assert abs(result.coordinate("x0")[-1]) < 0.1
    assert result.normal.min() > 0


def test_bad_input(robot):
    with pytest.raises(TypeError, match="pose"):
        find_equilibrium(robot, [0.1])
    with pytest.raises(ValueError, match="coordinates"):
        find_equilibrium(robot, {"q_nose": 1.0})
    eq = find_equilibrium(robot, krang.POSES["home"])
    with pytest.raises(InvalidInputError) as caught:
        BalanceGains(np.zeros((2, 5)), joint_gains(robot, eq.q))
    assert caught.value.argument == "gains.wheel"
    with pytest.raises(InvalidTypeError) as caught:
        BalanceGains(np.zeros((2, 6)), joints=(1.0, 2.0))
    assert caught.value.argument == "joints"
    with pytest.raises(InvalidTypeError) as caught:
        BalanceController(robot, krang.POSES["home"], gains=np.zeros((2, 6)))  # the old wheel gain alone
    assert caught.value.argument == "gains"


def test_balance_gains_are_one_argument(robot):
    """The default is the wheel LQR and the joint PD at the equilibrium; a replaced wheel gain is the one used."""
    default = BalanceController(robot, krang.POSES["home"])
    eq = default.equilibrium
    assert np.allclose(default.gains.wheel, wheel_lqr(wheel_state_model(robot, eq)).gain)
    assert np.allclose(default.gains.joints.kp, joint_gains(robot, eq.q).kp)
    silent = BalanceController(robot, krang.POSES["home"],
                               gains=dataclasses.replace(default.gains, wheel=np.zeros((2, 6))))
    tilted = robot.configuration({**eq.coordinates, "q_imu": eq.pitch + 0.05})
    u = np.zeros(robot.n_speeds)
    assert np.abs(default(0.0, tilted, u)[:2]).max() > 1.0  # the LQR answers a tilt ...
    assert np.array_equal(silent(0.0, tilted, u)[:2], np.zeros(2))  # ... a zero wheel gain does not
