"""Upkie balancing on krang_dyn.model.rolling_contacts (krang_dyn.legged)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
import scipy.signal
import upkie_description

from krang_dyn import load_robot

from krang_dyn.legged import balance
from krang_dyn.sim.simulate import simulate

CROUCH = {"left_hip": 0.6, "left_knee": -1.2, "right_hip": -0.6, "right_knee": 1.2}
STATE_WEIGHTS = np.array([10, 10, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1.0])
TORQUE_WEIGHTS = np.array([0.1, 0.1, 10, 0.1, 0.1, 10])  # hips, knees, wheels: the wheels are weak (1.7 N m)
WHEEL_EFFORT, LEG_EFFORT = 1.7, 16.0  # upkie.urdf's limits [N m]
DT = 2.5e-3  # the simulator's step: the controller's period (5 ms) is a multiple of it
# What ends a run here.  Not slip: near the mirror-symmetric stance the ideal model's lateral squeeze
# (equal and opposite lateral forces on the two wheels, the set-aside rolling row's multiplier) grows
# like 1 / asymmetry, and the round-off asymmetry of a symmetric run makes it exceed any friction.
STOP = ("lift_off", "fall", "joint_limit")


def rolled(run, mu=0.8):
    """Rolling held: no event but the squeeze's slips, forward forces within friction, net lateral force small."""
    assert run.t[-1] == run.duration
    assert {e.kind for e in run.events} <= {"slip"} and not [e for e in run.events if "finite-force" in e.detail]
    assert (np.abs(run.longitudinal) <= mu * run.normal).all()
    # the squeeze cancels: lateral rows point along +y (left wheel) and -y (right wheel)
    assert np.abs(run.lateral[:, 0] - run.lateral[:, 1]).max() < mu * run.normal.min()
    return True


@pytest.fixture(scope="module")
def upkie():
    return load_robot(upkie_description.URDF_PATH, ("left_wheel", "right_wheel"), root="free_flyer", stance=CROUCH)


@pytest.fixture(scope="module")
def equilibrium(upkie):
    return balance.find_equilibrium(upkie, CROUCH)


def controller(upkie, equilibrium, reference_speeds=None):
    return balance.balance_controller(upkie, equilibrium, period=0.005, state_weights=STATE_WEIGHTS,
                                      torque_weights=TORQUE_WEIGHTS, reference_speeds=reference_speeds)


def pitch(upkie, q):
    return upkie.coordinates(q)["pitch"]


def test_equilibrium_rests_with_the_centre_of_mass_over_the_contacts(upkie, equilibrium):
    q, tau = equilibrium.q, equilibrium.tau
    assert np.abs(upkie.forward_dynamics(q, np.zeros(upkie.n_speeds), tau)).max() < 1e-9
    com = pin.centerOfMass(upkie.model, upkie.model.createData(), q)
    contacts = upkie.contact_points(q)
    # unpowered wheels take no horizontal ground force, so the weight passes through the contact line
    assert abs(com[0] - contacts[:, 0].mean()) < 1e-4
    assert np.abs(tau[[2, 5]]).max() < 1e-3  # wheels (only the off-axle virtual links' weight)
    assert np.abs(upkie.contact_heights(q)).max() < 1e-12


def test_sampled_model_is_the_zero_order_hold_and_the_loop_is_stable(upkie, equilibrium):
    linear = balance.linearize(upkie, equilibrium)
    Ad, Bd = balance.sampled(linear, 0.005)
    n = linear.A.shape[0]
    reference = scipy.signal.cont2discrete((linear.A, linear.B, np.eye(n), np.zeros_like(linear.B)), 0.005, "zoh")
    assert np.allclose(Ad, reference[0], atol=1e-10) and np.allclose(Bd, reference[1], atol=1e-10)
    assert np.linalg.eigvals(linear.A).real.max() > 1.0  # upright Upkie falls without control
    ctrl = controller(upkie, equilibrium)
    assert ctrl.spectral_radius < 1.0


def test_balancing_reduces_a_pitch_error(upkie, equilibrium):
    q0 = upkie.on_ground(upkie.configuration({**CROUCH, "pitch": pitch(upkie, equilibrium.q) + 0.05}))
    run = simulate(upkie, q0, duration=0.5, dt=DT, controller=controller(upkie, equilibrium), progress=False,
                   stop_on=STOP)
    assert rolled(run)
    errors = [abs(pitch(upkie, q) - pitch(upkie, equilibrium.q)) for q in run.q]
    assert errors[-1] < 0.5 * errors[0]


@pytest.mark.slow
def test_upkie_balances_after_a_push(upkie, equilibrium):
    push = {"torso": lambda t: np.array([8.0, 0, 0, 0, 0, 0]) if 0.1 <= t < 0.2 else np.zeros(6)}  # 0.8 N s forward
    run = simulate(upkie, equilibrium.q, duration=2.0, dt=DT, controller=controller(upkie, equilibrium),
                   wrenches=push, progress=False, stop_on=STOP)
    assert rolled(run)
    deviations = [abs(pitch(upkie, q) - pitch(upkie, equilibrium.q)) for q in run.q]
    assert max(deviations) > 0.01  # the push did tip it
    assert deviations[-1] < 0.1 * max(deviations)
    assert np.abs(run.u[-1]).max() < 0.1
    assert np.abs(run.tau[:, [2, 5]]).max() < WHEEL_EFFORT and np.abs(run.tau).max() < LEG_EFFORT


@pytest.mark.slow
def test_upkie_rolls_forward_at_the_commanded_speed(upkie, equilibrium):
    reference = np.zeros(upkie.n_speeds)
    reference[upkie.speed_names.index("x")] = 0.5
    run = simulate(upkie, equilibrium.q, duration=3.0, dt=DT, controller=controller(upkie, equilibrium, reference),
                   progress=False, stop_on=STOP)
    assert rolled(run)
    # ideal rolling: the contact travels the radius times the wheel's rotation in the world
    # (its joint angle plus the small turn of the leg it hangs from), here about -y
    model, data = upkie.model, upkie.model.createData()
    wheel = upkie.base.wheels[0]
    parent = model.parents[wheel.joint_id]
    rotations = []
    for q in (run.q[0], run.q[-1]):
        pin.forwardKinematics(model, data, q)
        rotations.append(data.oMi[parent].rotation.copy())
    axis_in_parent = model.jointPlacements[wheel.joint_id].rotation @ wheel.axis
    leg_turn = pin.log3(rotations[0].T @ rotations[1]) @ axis_in_parent
    start, end = upkie.coordinates(run.q[0]), upkie.coordinates(run.q[-1])
    # the left wheel's axis points to +y in the world, about which rolling forward (+x) turns positively
    turned = end[wheel.name] - start[wheel.name] + leg_turn
    contacts = upkie.contact_points(run.q[-1])[:, 0].mean() - upkie.contact_points(run.q[0])[:, 0].mean()
    assert contacts > 1.0
    assert turned * wheel.radius == pytest.approx(contacts, rel=1e-6)
    assert run.u[-1][upkie.speed_names.index("x")] == pytest.approx(0.5, abs=0.02)
    assert abs(pitch(upkie, run.q[-1]) - pitch(upkie, equilibrium.q)) < 0.01
    assert np.abs(run.tau[:, [2, 5]]).max() < WHEEL_EFFORT
