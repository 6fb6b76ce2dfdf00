"""The lean simulation loop against a plain reference loop over the robot's public methods.

The reference steps the same scheme (RK4 on the chart ``q = q_n (+) xi``, the chart velocity
``dDifference(q_n, q) S(q) u`` on the whole model) one sample at a time with nothing but
``robot.forward_dynamics``, ``robot.velocity``, ``robot.contact_forces``, ``robot.kinetic_energy``,
``robot.center_of_mass`` and Pinocchio's ``integrate`` / ``dDifference``, and tests every sample
for lift-off, slip, a fall (the pitch, an extremity below the ground) and a joint past its limit
as it goes.  ``simulate`` (the lean RK4 step, the
block recorder and its vectorised watches) must give its samples and its first event to 1e-12.
A reference that drops the chart factor (second order on the manifold) is told apart from it.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

import krang
from krang_dyn import BalanceController
from krang_dyn.control.balance import Reference
from krang_dyn.sim import recording
from krang_dyn.sim.simulate import CONTROL_PERIOD_STEP_ERROR, simulate

MU = 0.8
MAX_PITCH = math.pi / 2


def drive(t: float) -> Reference:
    """Forward at up to 0.5 m/s after a smooth 0.5 s ramp, turning at 0.3 rad/s."""
    ramp = 0.5
    if t < ramp:
        s, v = 0.5 * (t**3 / ramp**2 - t**4 / (2 * ramp**3)), 0.5 * (3 * t**2 / ramp**2 - 2 * t**3 / ramp**3)
    else:
        s, v = 0.5 * (t - ramp / 2), 0.5
    return Reference(position=(s, 0.0), speed=v, heading=0.3 * t, heading_rate=0.3)


def reference_run(robot, q, u, steps, dt, controller=None, hold=1, wrenches=None, chart=True):
    """The plain loop: ``(t, q, u, tau, forces, kinetic, com, first event kind or None)`` lists."""
    model = robot.model
    record = {name: [] for name in ("t", "q", "u", "tau", "forces", "kinetic", "com")}
    tau = np.zeros(robot.n_torques)
    pitch_joint = model.joints[robot.joint_coordinate_ids[robot.pitch_coordinate]]

    def applied(t):
        return None if wrenches is None else {key: f(t) for key, f in wrenches.items()}

    def tangent(q_stage, u_stage):
        v = robot.velocity(q_stage, u_stage)
        return pin.dDifference(model, q, q_stage, pin.ARG1) @ v if chart else v

    for i in range(steps + 1):
        t = i * dt
        if i < steps and i % hold == 0 and controller is not None:
            tau = controller(t, q.copy(), u.copy())
        forces = robot.contact_forces(q, u, tau, applied(t))
        for name, value in zip(
            record,
            (t, q, u, tau, forces, robot.kinetic_energy(q, u), robot.center_of_mass(q)),
            strict=True,
        ):
            record[name].append(value)
        normal, tangential = forces[:, 2], np.hypot(forces[:, 0], forces[:, 1])
        k = pitch_joint.idx_q
        pitch = math.atan2(q[k + 1], q[k]) if pitch_joint.nq == 2 else q[k]
        if (normal < 0).any():
            return record, "lift_off"
        if (MU * normal < tangential).any():
            return record, "slip"
        lowest = min(robot.frame_placement(q, model.frames[f].name).translation[2] for f in robot.extremity_frame_ids)
        if abs(pitch) > MAX_PITCH or lowest < 0:
            return record, "fall"
        coordinates = robot.coordinates(q)
        for name, joint_id in robot.joint_coordinate_ids.items():
            joint = model.joints[joint_id]
            low, high = model.lowerPositionLimit[joint.idx_q], model.upperPositionLimit[joint.idx_q]
            if joint.nq == 1 and low < high and not low - 1e-3 <= coordinates[name] <= high + 1e-3:
                return record, "joint_limit"
        if i == steps:
            return record, None
        k1 = robot.forward_dynamics(q, u, tau, applied(t))
        x1 = robot.velocity(q, u)
        q2, u2 = pin.integrate(model, q, 0.5 * dt * x1), u + 0.5 * dt * k1
        k2, x2 = robot.forward_dynamics(q2, u2, tau, applied(t + dt / 2)), tangent(q2, u2)
        q3, u3 = pin.integrate(model, q, 0.5 * dt * x2), u + 0.5 * dt * k2
        k3, x3 = robot.forward_dynamics(q3, u3, tau, applied(t + dt / 2)), tangent(q3, u3)
        q4, u4 = pin.integrate(model, q, dt * x3), u + dt * k3
        k4, x4 = robot.forward_dynamics(q4, u4, tau, applied(t + dt)), tangent(q4, u4)
        q = pin.integrate(model, q, dt / 6 * (x1 + 2 * x2 + 2 * x3 + x4))
        u = u + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    raise AssertionError("unreachable")


def differences(result, record) -> dict[str, float]:
    """Largest difference of each series, relative to its largest magnitude (at least 1)."""
    ours = {
        "t": result.t,
        "q": result.q,
        "u": result.u,
        "tau": result.tau,
        "forces": np.stack((result.longitudinal, result.lateral, result.normal), axis=-1),
        "kinetic": result.kinetic,
        "com": result.com,
    }
    out = {}
    for name, values in record.items():
        theirs = np.array(values)
        assert ours[name].shape == theirs.shape, (name, ours[name].shape, theirs.shape)
        out[name] = float(np.abs(ours[name] - theirs).max() / max(1.0, np.abs(theirs).max()))
    return out


@pytest.fixture(scope="module")
def driving(robot):
    return BalanceController(robot, krang.POSES["home"], reference=drive)


def test_balanced_drive_matches_the_reference_loop(robot, driving):
    """README setup (RK4 1 ms, the controller at 2 ms) while driving and turning: 0.3 s."""
    steps = 300
    result = simulate(robot, driving.equilibrium.q, duration=steps * 1e-3, dt=1e-3, controller=driving, progress=False)
    record, event = reference_run(robot, driving.equilibrium.q, np.zeros(robot.n_speeds), steps, 1e-3, driving, 2)
    assert event is None and result.ok
    assert max(differences(result, record).values()) < 1e-12
    assert abs(result.coordinates[-1, 2]) > 0.01  # it turned: the chart factor mattered


def test_without_the_chart_factor_the_reference_differs(robot, driving):
    """Negative control: the same loop with plain stage speeds (second order on the manifold)."""
    steps = 300
    result = simulate(robot, driving.equilibrium.q, duration=steps * 1e-3, dt=1e-3, controller=driving, progress=False)
    record, _ = reference_run(
        robot, driving.equilibrium.q, np.zeros(robot.n_speeds), steps, 1e-3, driving, 2, chart=False
    )
    assert differences(result, record)["q"] > 1e-11


def test_pushed_run_matches_the_reference_loop(robot, driving):
    """A wrench on the torso (the general stage, not the plain one): 0.2 s."""
    steps = 200
    push = {"torso": lambda t: np.array([60.0, -20.0, 0.0, 0.0, 0.0, 5.0]) if 0.05 <= t < 0.1 else np.zeros(6)}
    q0 = driving.equilibrium.q
    result = simulate(robot, q0, duration=steps * 1e-3, dt=1e-3, controller=driving, wrenches=push, progress=False)
    record, event = reference_run(robot, q0, np.zeros(robot.n_speeds), steps, 1e-3, driving, 2, wrenches=push)
    assert event is None
    assert max(differences(result, record).values()) < 1e-12


@pytest.mark.parametrize("pitch_rate", [3.0, 1.2])
def test_the_run_ends_at_the_sample_of_its_first_event(robot, pitch_rate):
    """No controller, a pitch rate: the run stops where the reference loop first sees an event,
    wherever that sample falls in a block of the recorder."""
    q0 = robot.configuration(krang.POSES["home"])
    u0 = np.zeros(robot.n_speeds)
    u0[robot.layout.pitch] = pitch_rate
    result = simulate(robot, q0, u0, duration=1.0, dt=1e-3, progress=False)
    record, event = reference_run(robot, q0, u0, 1000, 1e-3)
    assert event is not None and not result.ok
    assert result.events[0].kind == event
    assert max(differences(result, record).values()) < 1e-12


def test_blocks_of_one_sample_give_the_same_run(robot, driving, monkeypatch):
    """The vectorised watches over blocks against testing each sample as it comes (a block of 1)."""
    q0 = robot.configuration(krang.POSES["home"])
    u0 = np.zeros(robot.n_speeds)
    u0[robot.layout.pitch] = 1.5
    kwargs = dict(duration=0.6, dt=1e-3, progress=False, stop_on=("fall",))  # lift-off and slip only recorded
    blocks = simulate(robot, q0, u0, **kwargs)
    monkeypatch.setattr(recording, "BLOCK", 1)
    single = simulate(robot, q0, u0, **kwargs)
    assert len(blocks.events) > 1 and [e.kind for e in blocks.events][-1] == "fall"
    assert blocks.events == single.events
    np.testing.assert_array_equal(blocks.q, single.q)
    np.testing.assert_array_equal(blocks.normal, single.normal)


@pytest.mark.slow
def test_stepping_at_the_control_period_is_as_accurate(robot, driving):
    """dt=None (2 ms, the controller's period) and 1 ms against a tight adaptive run over the 2 s drive."""
    q0 = driving.equilibrium.q
    adaptive = simulate(
        robot, q0, duration=2.0, dt=2e-3, controller=driving, method="adaptive", rtol=1e-12, atol=1e-13, progress=False
    )
    for dt in (None, 1e-3):
        run = simulate(robot, q0, duration=2.0, dt=dt, controller=driving, progress=False)
        at = np.searchsorted(run.t, adaptive.t - 1e-12)
        np.testing.assert_allclose(run.t[at], adaptive.t, atol=1e-12)
        error = np.abs(run.coordinates[at][:, :2] - adaptive.coordinates[:, :2]).max()
        assert error < CONTROL_PERIOD_STEP_ERROR, (dt, error)
    assert len(run.t) == 2 * len(adaptive.t) - 1
