"""Upkie (a free flyer on two wheels at the end of its legs, rolling contacts with S(q)) on the one
control stack: find_equilibrium, the linear models, the sampled loop, BalanceController.

The closed loop runs in a plain fourth-order Runge-Kutta loop on Pinocchio's configuration
manifold written here (:func:`_run`), through the robot's public forward dynamics, put back on
the ground and onto the rolling rows after each step.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
import scipy.optimize
import scipy.signal

from krang_dyn.analysis.equilibrium import find_equilibrium
from krang_dyn.analysis.linearization import (
    full_state_model,
    joint_feedback,
    wheel_inputs,
    wheel_state_map,
    wheel_state_model,
)
from krang_dyn.control.balance import BalanceController, Reference
from krang_dyn.control.lqr import zero_order_hold
from krang_dyn.control.sampling import sampled_spectral_radius
from tests.third_party import UPKIE_CROUCH, load_upkie

WHEEL_EFFORT, LEG_EFFORT = 1.7, 16.0  # upkie.urdf's limits [N m]
PERIOD = 2e-3


@pytest.fixture(scope="module")
def upkie():
    return load_upkie()


@pytest.fixture(scope="module")
def equilibrium(upkie):
    return find_equilibrium(upkie, UPKIE_CROUCH)


@pytest.fixture(scope="module")
def controller(upkie):
    return BalanceController(upkie, UPKIE_CROUCH, period=PERIOD)


def _run(robot, q, u, duration, dt, controller, wrenches=lambda t: None):
    """``(t, q, u, tau)`` rows of a run: RK4 steps of ``dt``, the torques held over each step."""
    model = robot.model
    ts, qs, us, taus = [0.0], [q], [u], []
    for k in range(round(duration / dt)):
        t = k * dt
        tau = controller(t, q, u)

        def stage(t, q, u):
            return robot.velocity(q, u), robot.forward_dynamics(q, u, tau, wrenches(t))

        v1, a1 = stage(t, q, u)
        v2, a2 = stage(t + dt / 2, pin.integrate(model, q, v1 * dt / 2), u + a1 * dt / 2)
        v3, a3 = stage(t + dt / 2, pin.integrate(model, q, v2 * dt / 2), u + a2 * dt / 2)
        v4, a4 = stage(t + dt, pin.integrate(model, q, v3 * dt), u + a3 * dt)
        q = robot.on_ground(pin.integrate(model, q, (v1 + 2 * v2 + 2 * v3 + v4) * dt / 6))
        u = robot.admissible_speeds(q, u + (a1 + 2 * a2 + 2 * a3 + a4) * dt / 6)
        ts.append(t + dt)
        qs.append(q)
        us.append(u)
        taus.append(tau)
    return np.array(ts), np.array(qs), np.array(us), np.array(taus)


def _pitch(robot, q):
    return robot.coordinate(q, "pitch")


def test_equilibrium_rests_with_the_centre_of_mass_over_the_contacts(upkie, equilibrium):
    q, tau = equilibrium.q, equilibrium.torques
    assert upkie.pitch_coordinate == "pitch" and equilibrium.pitch == pytest.approx(_pitch(upkie, q), abs=1e-15)
    assert np.abs(upkie.forward_dynamics(q, np.zeros(upkie.n_speeds), tau)).max() < 1e-9
    assert np.abs(upkie.contact_heights(q)).max() < 1e-12
    # unpowered wheels take no horizontal ground force, so the weight passes through the contact line
    com = pin.centerOfMass(upkie.model, upkie.model.createData(), q)
    assert abs(com[0] - upkie.contact_points(q)[:, 0].mean()) < 1e-9
    assert np.abs(tau[list(upkie.layout.wheel_torques)]).max() < 1e-3  # the wheels' own off-axle weight
    assert equilibrium.com_height > 0.1  # upright

    # the same pitch from that condition alone, by bracketing (an independent root finder)
    def over_contacts(pitch):
        grounded = upkie.on_ground(upkie.configuration({**UPKIE_CROUCH, "pitch": pitch}))
        return (
            pin.centerOfMass(upkie.model, upkie.model.createData(), grounded)[0]
            - upkie.contact_points(grounded)[:, 0].mean()
        )

    assert scipy.optimize.brentq(over_contacts, -0.5, 0.3, xtol=1e-14) == pytest.approx(equilibrium.pitch, abs=1e-9)


def test_the_full_state_model_predicts_the_motion_it_linearizes(upkie, equilibrium):
    """The chart model (delta, u) against the robot's own forward dynamics: from a small kick of
    the speeds under the holding torques, 50 ms of RK4 read back as the independent entries of
    pin.difference, against expm(A t).  The kick keeps the legs mirror-symmetric: off that
    symmetry the second wheel's lateral rolling row (zero at the crouch) locks the heading, which
    no linear model about the crouch holds."""
    model = full_state_model(upkie, equilibrium)
    n = upkie.n_speeds
    rng = np.random.default_rng(3)
    kick = dict(zip(("x", "pitch", "left_hip", "left_knee"), 1e-3 * rng.standard_normal(4), strict=True))
    kick.update(right_hip=-kick["left_hip"], right_knee=-kick["left_knee"])  # the right leg's axes are mirrored
    u0 = upkie.admissible_speeds(equilibrium.q, np.array([kick.get(name, 0.0) for name in upkie.speed_names]))
    t, qs, us, _ = _run(upkie, equilibrium.q, u0, 0.05, 1e-3, lambda t, q, u: equilibrium.torques)
    Ad, _ = zero_order_hold(model.A, model.B, t[-1])
    predicted = Ad @ np.concatenate((np.zeros(n), u0))
    delta = pin.difference(upkie.model, equilibrium.q, qs[-1])[upkie.speed_velocity_indices]
    actual = np.concatenate((delta, us[-1]))
    assert np.abs(actual - predicted).max() < 1e-2 * np.abs(actual).max()
    # a model off by a tenth in its unstable pitch stiffness misses by far more
    wrong = model.A.copy()
    wrong[n:, upkie.layout.pitch] *= 1.1
    missed = zero_order_hold(wrong, model.B, t[-1])[0] @ np.concatenate((np.zeros(n), u0))
    assert np.abs(actual - missed).max() > 3 * np.abs(actual - predicted).max()


def test_sampled_model_is_the_zero_order_hold_and_the_loop_is_stable(upkie, equilibrium, controller):
    linear = full_state_model(upkie, equilibrium)
    Ad, Bd = zero_order_hold(linear.A, linear.B, PERIOD)
    n = linear.A.shape[0]
    reference = scipy.signal.cont2discrete((linear.A, linear.B, np.eye(n), np.zeros_like(linear.B)), PERIOD, "zoh")
    assert np.allclose(Ad, reference[0], atol=1e-10) and np.allclose(Bd, reference[1], atol=1e-10)
    assert np.linalg.eigvals(linear.A).real.max() > 1.0  # upright Upkie falls without control
    assert wheel_state_model(upkie, equilibrium).eigenvalues().real.max() > 1.0
    assert controller.spectral_radius < 1.0
    assert controller.spectral_radius == pytest.approx(
        sampled_spectral_radius(upkie, equilibrium, controller.gains.wheel, controller.gains.joints, PERIOD), abs=1e-12
    )


def test_the_legs_must_hold_against_the_wheel_motors(upkie, equilibrium, controller):
    """Why wheel_inputs gives the legs a share of each wheel command: with PD and gravity
    compensation alone, the wheel motors' reaction on the shanks makes the sampled loop unstable."""
    linear = full_state_model(upkie, equilibrium)
    Ad, Bd = zero_order_hold(linear.A, linear.B, PERIOD)
    command = -controller.gains.wheel @ wheel_state_map(upkie, equilibrium)
    joints = joint_feedback(upkie, equilibrium, controller.gains.joints)
    alone = joints.copy()
    alone[list(upkie.layout.wheel_torques)] += command
    held = joints + wheel_inputs(upkie, equilibrium) @ command
    assert np.abs(np.linalg.eigvals(Ad + Bd @ alone)).max() > 1.1
    assert np.abs(np.linalg.eigvals(Ad + Bd @ held)).max() < 1.0
    # the legs' share keeps them from accelerating under a wheel command (to first order)
    D = linear.B[upkie.n_speeds :]
    legs = list(upkie.layout.joints)
    assert np.abs((D @ wheel_inputs(upkie, equilibrium))[legs]).max() < 1e-9 * np.abs(D).max()


def test_balancing_reduces_a_pitch_error(upkie, equilibrium, controller):
    q0 = upkie.on_ground(upkie.configuration({**UPKIE_CROUCH, "pitch": equilibrium.pitch + 0.03}))
    _, qs, _, taus = _run(upkie, q0, np.zeros(upkie.n_speeds), 0.5, PERIOD, controller)
    errors = [abs(_pitch(upkie, q) - equilibrium.pitch) for q in qs]
    assert errors[-1] < 0.2 * errors[0]
    assert np.abs(taus[:, list(upkie.layout.wheel_torques)]).max() < WHEEL_EFFORT


@pytest.mark.slow
def test_upkie_balances_after_a_push(upkie, equilibrium):
    """8 N forward on the root body for 0.1 s (0.8 N s): tipped, it comes back to rest (the slowest
    mode of the sampled loop decays as exp(-0.53 t), one oscillation in 5.6 s)."""
    controller = BalanceController(upkie, UPKIE_CROUCH, period=PERIOD)
    push = lambda t: {"base": np.array([8.0, 0, 0, 0, 0, 0])} if 0.1 <= t < 0.2 else None  # noqa: E731
    _, qs, us, taus = _run(upkie, equilibrium.q, np.zeros(upkie.n_speeds), 5.0, PERIOD, controller, push)
    deviations = np.array([abs(_pitch(upkie, q) - equilibrium.pitch) for q in qs])
    assert deviations.max() > 0.03  # the push did tip it
    assert deviations[-1] < 0.1 * deviations.max()
    assert np.abs(us[-1]).max() < 0.05 and abs(qs[-1][0] - qs[0][0]) < 0.05  # at rest, back near the start
    assert np.abs(taus[:, list(upkie.layout.wheel_torques)]).max() < WHEEL_EFFORT
    assert np.abs(taus).max() < LEG_EFFORT


@pytest.mark.slow
def test_upkie_drives_at_0_3_m_s(upkie, equilibrium):
    """The position reference moves (speeding up over 1 s, then 0.3 m/s): Upkie follows it upright."""
    start = equilibrium.coordinates["x"]

    def reference(t):
        s, speed = (0.15 * t**2, 0.3 * t) if t < 1.0 else (0.15 + 0.3 * (t - 1.0), 0.3)
        return Reference(position=(start + s, 0.0), speed=speed)

    controller = BalanceController(upkie, UPKIE_CROUCH, reference=reference, period=PERIOD)
    t, qs, us, taus = _run(upkie, equilibrium.q, np.zeros(upkie.n_speeds), 6.0, PERIOD, controller)
    x = qs[:, 0]
    assert x[-1] - start > 1.5
    speed = (x[-1] - x[-51]) / (t[-1] - t[-51])
    assert speed == pytest.approx(0.3, abs=0.03)
    assert abs(x[-1] - reference(t[-1]).position[0]) < 0.03
    assert abs(_pitch(upkie, qs[-1]) - equilibrium.pitch) < 0.02
    assert abs(upkie.coordinate(qs[-1], "yaw")) < 1e-6 and abs(qs[-1][1]) < 1e-6  # straight ahead
    assert np.abs(taus[:, list(upkie.layout.wheel_torques)]).max() < WHEEL_EFFORT
    assert np.abs(taus).max() < LEG_EFFORT


def test_the_one_simulator_balances_upkie(upkie, equilibrium, controller):
    """The acceptance of the one stack, short: ``krang_dyn.simulate`` with the BalanceController brings
    a 0.01 rad pitch error down on the simulated plant, with no event (the rolling model held; at
    0.03 rad the first torques already need more friction than mu = 0.8, and the run says so)."""
    import krang_dyn

    q0 = upkie.on_ground(upkie.configuration({**UPKIE_CROUCH, "pitch": equilibrium.pitch + 0.01}))
    run = krang_dyn.simulate(upkie, q0, duration=0.5, dt=PERIOD, controller=controller)
    assert run.ok, run.explain()
    pitch = run.coordinates[:, upkie.coordinate_names.index("pitch")]
    assert abs(pitch[-1] - equilibrium.pitch) < 0.2 * abs(pitch[0] - equilibrium.pitch)
    assert np.abs(run.tau[:, list(upkie.layout.wheel_torques)]).max() < WHEEL_EFFORT


@pytest.mark.slow
def test_the_one_simulator_recovers_upkie_from_a_push_and_drives_it(upkie, equilibrium):
    """Through ``krang_dyn.simulate`` (events watched): pushed by 8 N for 0.1 s, then driving at 0.3 m/s."""
    import krang_dyn

    start = equilibrium.coordinates["x"]

    def reference(t):
        if t < 3.0:
            return Reference(position=(start, 0.0))
        s, speed = (0.15 * (t - 3.0) ** 2, 0.3 * (t - 3.0)) if t < 4.0 else (0.15 + 0.3 * (t - 4.0), 0.3)
        return Reference(position=(start + s, 0.0), speed=speed)

    controller = BalanceController(upkie, UPKIE_CROUCH, reference=reference, period=PERIOD)
    push = lambda t: np.array([8.0, 0, 0, 0, 0, 0]) if 0.1 <= t < 0.2 else np.zeros(6)  # noqa: E731
    run = krang_dyn.simulate(
        upkie, equilibrium.q, duration=8.0, dt=PERIOD, controller=controller, wrenches={"base": push}
    )
    assert run.ok, run.explain()
    pitch = run.coordinates[:, upkie.coordinate_names.index("pitch")] - equilibrium.pitch
    assert np.abs(pitch[run.t < 1.0]).max() > 0.03  # the push did tip it
    x = run.q[:, 0]
    speed = (x[-1] - x[-51]) / (run.t[-1] - run.t[-51])
    assert speed == pytest.approx(0.3, abs=0.03)
    assert abs(pitch[-1]) < 0.02
    assert np.abs(run.tau[:, list(upkie.layout.wheel_torques)]).max() < WHEEL_EFFORT
