"""Equilibria, linear models and the balance controllers."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest
import scipy.integrate

import krang
from krang_dyn.analysis import equilibrium
from krang_dyn.control.balance import BalanceController, FullStateController
from krang_dyn.analysis.equilibrium import find_equilibrium
from krang_dyn.control.gains import (
    DEFAULT_STATE_SCALES,
    BalanceGains,
    JointGains,
    joint_gains,
    joint_inertias,
    wheel_lqr,
)
from krang_dyn.errors import InvalidInputError, InvalidTypeError, NoEquilibriumError
from krang_dyn.analysis.linearization import lumped_pendulum, pd_held_model, wheel_state_model, wheel_states_of_full
from krang_dyn.control.lqr import discrete_lqr, lqr, zero_order_hold
from krang_dyn.errors import UnstableControllerError
from krang_dyn.sim.simulate import simulate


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
    assert np.allclose(default.gains.wheel, wheel_lqr(wheel_state_model(robot, eq), period=default.period).gain)
    assert np.allclose(default.gains.joints.kp, joint_gains(robot, eq.q).kp)
    firmer = BalanceController(
        robot, krang.POSES["home"], gains=dataclasses.replace(default.gains, wheel=1.1 * default.gains.wheel)
    )
    tilted = robot.configuration({**eq.coordinates, "q_imu": eq.pitch + 0.05})
    u = np.zeros(robot.n_speeds)
    assert np.abs(default(0.0, tilted, u)[:2]).max() > 1.0  # the LQR answers a tilt ...
    np.testing.assert_allclose(firmer(0.0, tilted, u)[:2], 1.1 * default(0.0, tilted, u)[:2])  # ... with that gain
    # a zero wheel gain lets the robot fall: the sampled loop is unstable at every period, refused
    with pytest.raises(UnstableControllerError) as caught:
        BalanceController(robot, krang.POSES["home"], gains=dataclasses.replace(default.gains, wheel=np.zeros((2, 6))))
    assert caught.value.stable_period is None and caught.value.spectral_radius > 1


# -- gains for the sampled loop -------------------------------------------------------------------


def test_zero_order_hold_matches_integrating_the_ode():
    rng = np.random.default_rng(5)
    A, B, w, z0 = rng.normal(size=(4, 4)), rng.normal(size=(4, 2)), rng.normal(size=2), rng.normal(size=4)
    Ad, Bd = zero_order_hold(A, B, 0.05)
    solution = scipy.integrate.solve_ivp(lambda t, z: A @ z + B @ w, (0, 0.05), z0, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(Ad @ z0 + Bd @ w, solution.y[:, -1], rtol=1e-9, atol=1e-12)


def test_discrete_lqr_solves_the_discrete_riccati_equation_and_tends_to_the_continuous_one(robot):
    model = wheel_state_model(robot, find_equilibrium(robot, krang.POSES["home"]))
    Q, R = np.diag(1 / np.array(DEFAULT_STATE_SCALES) ** 2), np.eye(2) / 30.0**2
    T = 2e-3
    design = discrete_lqr(model.A, model.B, Q, R, T)
    Ad, Bd = zero_order_hold(model.A, model.B, T)
    P, K = design.cost, design.gain
    riccati = Ad.T @ P @ Ad - Ad.T @ P @ Bd @ np.linalg.solve(R * T + Bd.T @ P @ Bd, Bd.T @ P @ Ad) + Q * T - P
    assert np.abs(riccati).max() <= 1e-8 * np.abs(P).max()
    assert np.abs(np.linalg.eigvals(Ad - Bd @ K)).max() < 1
    continuous = lqr(model.A, model.B, Q, R).gain
    fine = discrete_lqr(model.A, model.B, Q, R, 1e-5).gain
    assert np.abs(fine - continuous).max() <= 1e-3 * np.abs(continuous).max()


def _own_inertia_gains(robot, q):
    inertia = joint_inertias(robot, q)
    return JointGains(kp=inertia * 400.0, kd=inertia * 40.0)


def test_an_unstable_sampled_loop_is_refused_naming_a_period_that_works(robot):
    """Why: BalanceController at the zero pose was unstable at the README's 2 ms (PD gains scaled by
    each joint's own inertia A_jj); the demo then reported impossible figures or died."""
    eq = find_equilibrium(robot, krang.POSES["zero"])
    wheel = wheel_lqr(wheel_state_model(robot, eq), period=2e-3).gain
    gains = BalanceGains(wheel=wheel, joints=_own_inertia_gains(robot, eq.q))
    with pytest.raises(UnstableControllerError) as caught:
        BalanceController(robot, krang.POSES["zero"], gains=gains, period=2e-3)
    error = caught.value
    assert error.period == 2e-3 and error.spectral_radius > 1 and error.stable_period == 1e-3
    # The claim checked by simulation, independently of the linear analysis.
    stable = BalanceController(robot, krang.POSES["zero"], gains=gains, period=error.stable_period)
    q = robot.configuration({**eq.coordinates, "q_imu": eq.pitch + 0.01})
    held = simulate(robot, q, duration=0.6, controller=stable, progress=False, stop_on=("fall", "diverged"))
    assert held.t[-1] == 0.6 and abs(held.coordinate("q_imu")[-1] - eq.pitch) < 0.02
    stable.period = 2e-3  # the same design sampled too slowly
    sampled = simulate(robot, q, duration=0.6, controller=stable, progress=False, stop_on=("fall", "diverged"))
    assert not sampled.ok and np.abs(sampled.u).max() > 10 * np.abs(held.u).max()


@pytest.mark.parametrize("pose", sorted(krang.POSES))
def test_every_pose_balances_at_2_ms(robot, pose):
    controller = BalanceController(robot, krang.POSES[pose], period=2e-3)
    assert controller.spectral_radius < 1 and controller.period == 2e-3
    eq = controller.equilibrium
    q = robot.configuration({**eq.coordinates, "q_imu": eq.pitch + 0.02})
    # The spine of zero and arms_forward rests on its lower limit: that is recorded, not a fall.
    result = simulate(
        robot, q, duration=2.0, controller=controller, progress=False, stop_on=("fall", "lift_off", "slip", "diverged")
    )
    assert result.t[-1] == 2.0 and {e.kind for e in result.events} <= {"joint_limit"}
    assert abs(result.coordinate("q_imu")[-1] - eq.pitch) < 0.01  # half the tilt, and decaying
