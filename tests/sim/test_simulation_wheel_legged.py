"""The one simulator on wheels anywhere in the tree (the general path): Upkie and Centauro through ``simulate``.

References this code did not produce: energy conservation (E = T + V from the robot's own mass matrix
and Pinocchio's potential), the rolling constraints written out in world axes from the tire frames
(tests/rolling_reference.py), the closed-form motion of a rigid four-wheeled cart, the centroidal
momentum balance, and the convergence order of RK4 against solve_ivp.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from krang_dyn.errors import InvalidInputError
from krang_dyn.sim import integrators
from krang_dyn.sim.result import load_result
from krang_dyn.sim.simulate import simulate
from tests import third_party
from tests.rolling_reference import world_contact_terms

CENTAURO_RIMS = {f"j_wheel_{k}": (f"wheel_{k}", 0.124) for k in range(1, 5)}  # centauro.urdf's wheel cylinders


@pytest.fixture(scope="module")
def upkie():
    return third_party.load_upkie()


@pytest.fixture(scope="module")
def cart():
    return third_party.load_centauro(lock_legs=True)


def asymmetric_start(upkie, yaw_rate=0.3):
    """A stance off the mirror-symmetric one, on the ground, with admissible speeds (turning)."""
    q = upkie.on_ground(
        upkie.configuration({"left_hip": 0.5, "left_knee": -1.0, "right_hip": -0.8, "right_knee": 1.4, "pitch": 0.05})
    )
    return q, upkie.admissible_speeds(q, np.array([0.2, 0.1, yaw_rate, 0.2, -0.1, 0.1, 0.3]))


def wheel_forward_axes(robot, q):
    """Each wheel's forward direction in the world, its spin axis crossed with the ground normal."""
    model, data = robot.model, robot.model.createData()
    pin.computeJointJacobians(model, data, q)
    axes = []
    for name in robot.wheel_names:
        joint = model.getJointId(name)
        spin = pin.getJointJacobian(model, data, joint, pin.WORLD)[3:, model.joints[joint].idx_v]
        forward = np.cross(spin, [0.0, 0.0, 1.0])
        axes.append(forward / np.linalg.norm(forward))
    return axes


def hip_torques(upkie, right_sign):
    """1 N m on the left hip and ``right_sign`` N m on the right one (-1: the mirror image)."""
    tau = np.zeros(upkie.n_torques)
    tau[upkie.torque_names.index("tau_left_hip")] = 1.0
    tau[upkie.torque_names.index("tau_right_hip")] = right_sign
    return tau


@pytest.fixture(scope="module")
def passive_fall(upkie):
    q0, u0 = asymmetric_start(upkie)
    # the asymmetric fall needs more friction than mu = 0.8: record the slips, do not stop at them
    return simulate(upkie, q0, u0, duration=0.3, dt=1e-3, progress=False, stop_on=())


def test_upkie_passive_fall_conserves_energy_and_keeps_the_contacts_still(upkie, passive_fall):
    """No torques: E = T + V constant, the contact points' material velocity zero, the heights put back."""
    run = passive_fall
    # rolling holds throughout (a lifted wheel, too little friction, a knee past its stop: only recorded)
    assert len(run.t) == 301 and not [e for e in run.events if "impulse" in e.detail or "cannot put" in e.detail]
    # the wheels leave 0 but have no range (upkie.urdf's 0, 0 limits): no joint limit of theirs
    limits = {e.subject for e in run.events if e.kind == "joint_limit"}
    assert limits and not limits & set(upkie.wheel_names)
    assert min(np.abs(run.coordinate(wheel)).max() for wheel in upkie.wheel_names) > 0.01
    kinetic = np.array([upkie.kinetic_energy(q, u) for q, u in zip(run.q, run.u, strict=True)])
    energy = kinetic + np.array([upkie.potential_energy(q) for q in run.q])
    assert kinetic.max() > 10.0  # it really falls
    assert np.ptp(energy) < 1e-6 * kinetic.max()
    # the recorded energies are Pinocchio's on the full model with v = S u: the same numbers
    np.testing.assert_allclose(run.energy, energy, rtol=0, atol=1e-12 * kinetic.max() + 1e-12)
    assert np.abs(run.work_actuators).max() == 0.0
    speeds = []
    for q, u in zip(run.q, run.u, strict=True):
        v = upkie.velocity(q, u)
        G_w, _, points = world_contact_terms(upkie, q, v)
        assert np.abs(points[:, 2]).max() < 1e-11  # every recorded sample on the ground
        speeds.append(np.abs(G_w @ v).max())
    assert max(speeds) < 1e-10
    assert 0.0 < run.contact_drift.max() < 1e-7  # per 1 ms step, before the correction
    assert run.contact_drift[0] == 0.0


def test_upkie_energy_check_fails_for_a_wrong_inertia(upkie, passive_fall):
    """Negative control: the same fall on a robot whose torso is 5 % heavier, measured with the true
    robot's energy, drifts beyond ten times the bound above within 0.1 s."""
    wrong = third_party.load_upkie()
    body = wrong.model.getFrameId("base")
    joint = wrong.model.frames[body].parentJoint
    inertia = wrong.model.inertias[joint]
    wrong.model.inertias[joint] = pin.Inertia(inertia.mass * 1.05, inertia.lever, inertia.inertia * 1.05)
    wrong.rebuild()
    q0, u0 = asymmetric_start(upkie)
    run = simulate(wrong, q0, u0, duration=0.1, dt=1e-3, progress=False, stop_on=())
    energy = [upkie.kinetic_energy(q, u) + upkie.potential_energy(q) for q, u in zip(run.q, run.u, strict=True)]
    assert np.ptp(energy) > 10 * 1e-6 * passive_fall.kinetic.max()


def test_rk4_is_fourth_order_on_the_free_flyer_chart(upkie, monkeypatch):
    """Turning at 2 rad/s: halving dt divides the error by ~16 (against solve_ivp); positions
    following the plain stage velocities (no dDifference of the free flyer) are second order."""
    q0, u0 = asymmetric_start(upkie, yaw_rate=2.0)

    def errors():
        reference = simulate(
            upkie, q0, u0, duration=0.08, dt=8e-3, method="adaptive", rtol=1e-12, atol=1e-13, progress=False, stop_on=()
        )
        runs = [simulate(upkie, q0, u0, duration=0.08, dt=dt, progress=False, stop_on=()) for dt in (8e-3, 4e-3, 2e-3)]
        return [np.abs(run.coordinates[-1] - reference.coordinates[-1]).max() for run in runs]

    chart = errors()
    assert 12 < chart[0] / chart[1] < 20 and 12 < chart[1] / chart[2] < 20 and chart[2] < 1e-8
    monkeypatch.setattr(integrators, "chart_velocity", lambda dynamics, base, q, v: v)
    plain = errors()
    assert plain[1] / plain[2] < 6 and plain[2] > 10 * chart[2]


def test_upkie_falls_by_its_free_flyer_pitch(upkie):
    """Unpowered from a forward lean: the fall is found on the root's pitch (``pitch_coordinate``),
    inside the step where the recorded pitch crosses the bound."""
    q0 = upkie.on_ground(upkie.configuration({**third_party.UPKIE_CROUCH, "pitch": 0.2}))
    run = simulate(upkie, q0, duration=1.0, dt=2e-3, progress=False, stop_on=("fall",), max_pitch=0.4)
    [fall] = [e for e in run.events if e.kind == "fall"]
    assert fall.subject == "pitch" and run.stopped and fall.t == pytest.approx(run.t[-1], abs=2e-3)
    pitch = np.abs(run.coordinate("pitch"))
    assert pitch[-2] <= 0.4 < pitch[-1] and fall.value == pytest.approx(run.coordinate("pitch")[-1])
    assert run.t[-2] < fall.t <= run.t[-1]


def fore_aft_offset(upkie, q):
    """How far apart along the heading the two contact points are [m] (the squeeze's lever)."""
    points = upkie.contact_points(q)
    heading = upkie.coordinate(q, "yaw")
    return abs((points[0, :2] - points[1, :2]) @ [np.cos(heading), np.sin(heading)])


def test_a_slip_event_where_rolling_cannot_hold(upkie):
    """From the mirror-symmetric stance an asymmetric hip torque parts the legs, and the swinging
    leg turns the robot, which two coaxial wheels allow.  Once the contacts are more than the
    tolerance apart fore-aft, ideal rolling would stop that turn with an impulse: the run ends at
    that step with a slip event naming the wheel; the mirror-image torques (negative control),
    whose legs stay symmetric, roll on."""
    q0 = upkie.reference_configuration
    run = simulate(upkie, q0, duration=0.1, dt=1e-3, controller=lambda t, q, u: hip_torques(upkie, 0.0), progress=False)
    assert not run.ok and run.stopped
    [event] = run.events
    assert (event.kind, event.subject) == ("slip", "right_wheel") and "impulse" in event.detail
    assert event.t == pytest.approx(run.t[-1] + 1e-3)  # the step after the last sample
    assert event.value > upkie.core.impulse_tolerance  # [J]
    assert fore_aft_offset(upkie, run.q[-1]) < upkie.core.rank_tolerance  # the last sample: still coaxial
    assert abs(run.u[-1, upkie.speed_names.index("yaw")]) > 0.05  # the turn the leg's swing made
    mirrored = simulate(
        upkie,
        q0,
        duration=0.05,
        dt=1e-3,
        controller=lambda t, q, u: hip_torques(upkie, -1.0),
        progress=False,
        stop_on=(),
    )
    assert mirrored.t[-1] == 0.05 and not [e for e in mirrored.events if "impulse" in e.detail]


def test_turning_while_the_legs_part_scrubs_within_the_tolerance_then_needs_an_impulse(upkie):
    """Turning at 1 rad/s while one hip moves, from the symmetric stance: the contacts scrub
    sideways (at most the tolerance times the yaw rate) until they are the tolerance apart, where
    stopping the turn takes an impulse (a slip event, with the kinetic energy it would take);
    mirror-symmetric hips (negative control) turn on."""
    q0 = upkie.reference_configuration
    yaw_rate = 1.0
    u0 = np.zeros(upkie.n_speeds)
    u0[upkie.speed_names.index("yaw")], u0[upkie.speed_names.index("left_hip")] = yaw_rate, 0.5
    run = simulate(upkie, q0, u0, duration=0.05, dt=1e-3, progress=False)
    [event] = run.events
    assert event.kind == "slip" and "impulse" in event.detail
    scrub = [np.abs(upkie.core.set_aside_constraints(q, u)[0] @ u).max() for q, u in zip(run.q, run.u, strict=True)]
    assert 0 < max(scrub) <= 1.01 * upkie.core.rank_tolerance * yaw_rate  # [m/s]
    # the energy the impulse would take: about that of the turn
    assert 0.5 * event.value < upkie.kinetic_energy(q0, u0) and event.value > 0.01
    u0[upkie.speed_names.index("right_hip")] = -0.5
    symmetric = simulate(upkie, q0, u0, duration=0.05, dt=1e-3, progress=False)
    assert symmetric.ok and symmetric.t[-1] == 0.05


def test_a_start_the_model_cannot_describe_is_refused(upkie):
    """Speeds off a rolling row that holds (the contacts 0.28 x 0.1 rad apart) are refused; within
    the tolerance of coaxial the same speeds start (the test above)."""
    q0 = upkie.on_ground(upkie.configuration({**third_party.UPKIE_CROUCH, "left_hip": 0.7}))
    u0 = np.zeros(upkie.n_speeds)
    u0[upkie.speed_names.index("yaw")], u0[upkie.speed_names.index("left_hip")] = 1.0, 0.5
    with pytest.raises(InvalidInputError) as error:
        simulate(upkie, q0, u0, duration=0.01, progress=False)
    assert error.value.argument == "u0" and "impulse" in str(error.value)
    assert simulate(upkie, q0, upkie.admissible_speeds(q0, u0), duration=0.01, progress=False).ok
    q0 = upkie.reference_configuration
    lifted = q0.copy()
    lifted[2] += 0.01
    with pytest.raises(InvalidInputError) as error:
        simulate(upkie, lifted, duration=0.01, progress=False)
    assert error.value.argument == "q0"


def test_upkie_ground_forces_carry_the_weight_and_name_the_wheels(upkie, passive_fall, tmp_path):
    """The recorded forces close the centroidal momentum balance: sum of the wheels' forces, rotated
    from their contact frames, = m (c_ddot - g); the result file keeps one column per wheel."""
    run = passive_fall
    assert run.wheel_names == ("left_wheel", "right_wheel") and run.normal.shape == (len(run.t), 2)
    model, data = upkie.model, upkie.model.createData()
    mass = pin.computeTotalMass(model)
    for k in (0, 100, 300):
        q, u = run.q[k], run.u[k]
        total = np.zeros(3)
        for wheel, forward in enumerate(wheel_forward_axes(upkie, q)):
            lateral = np.cross([0.0, 0.0, 1.0], forward)
            total += run.longitudinal[k, wheel] * forward + run.lateral[k, wheel] * lateral
            total[2] += run.normal[k, wheel]
        udot = upkie.forward_dynamics(q, u, run.tau[k])
        vdot = upkie.speed_map(q) @ udot + upkie.core.velocity_drift(q, u)
        pin.centerOfMass(model, data, q, upkie.velocity(q, u), vdot)
        np.testing.assert_allclose(total, mass * (data.acom[0] - model.gravity.linear), atol=1e-8 * mass * 9.81)
    loaded = load_result(run.save_npz(tmp_path / "upkie"))
    assert loaded.wheel_names == run.wheel_names
    for name in ("q", "normal", "longitudinal", "lateral", "friction_ratio", "contact_drift", "coordinates"):
        np.testing.assert_array_equal(getattr(loaded, name), getattr(run, name))
    header = run.save_csv(tmp_path / "upkie.csv").read_text().splitlines()[0].split(",")
    assert {"normal_left_wheel", "lateral_right_wheel", "friction_ratio_left_wheel", "contact_drift"} <= set(header)


def test_centauro_drives_straight_under_equal_wheel_torques(cart, tmp_path):
    """The rigid four-wheeled cart (one speed, forward) under 3 N m on every wheel: the closed-form
    acceleration, a straight line, rolling held, and the energy gained is the actuators' work."""
    q0 = cart.reference_configuration
    signs = np.sign(cart.input_matrix(q0)[0])  # the right wheels' axes point the other way
    torque = 3.0
    run = simulate(cart, q0, duration=1.0, dt=5e-3, controller=lambda t, q, u: torque * signs, progress=False)
    assert run.ok and run.t[-1] == 1.0
    mass = pin.computeTotalMass(cart.model)
    radius = cart.base.wheels[0].radius
    inertias = []
    for wheel in cart.base.wheels:  # each wheel body's inertia about its own axle
        inertia = cart.model.inertias[wheel.joint_id]
        lever = inertia.lever - wheel.axis * (inertia.lever @ wheel.axis)
        inertias.append(wheel.axis @ inertia.inertia @ wheel.axis + inertia.mass * lever @ lever)
    acceleration = 4 * torque / radius / (mass + sum(inertias) / radius**2)
    assert run.u[-1, 0] == pytest.approx(acceleration * 1.0, rel=1e-9)
    x, y, yaw = (run.coordinate(name) for name in ("x", "y", "yaw"))
    assert x[-1] - x[0] == pytest.approx(acceleration / 2, rel=1e-9)
    assert np.abs(y - y[0]).max() < 1e-10 and np.abs(yaw - yaw[0]).max() < 1e-10
    # the actuators' work is the force on the cart times the distance, and all of it is kinetic energy
    assert run.work_actuators[-1] == pytest.approx(4 * torque / radius * (x[-1] - x[0]), rel=1e-9)
    assert np.abs(run.energy_balance_error).max() < 1e-9 * run.work_actuators[-1]
    for q, u in zip(run.q[::20], run.u[::20], strict=True):
        v = cart.velocity(q, u)
        G_w, _, points = world_contact_terms(cart, q, v, CENTAURO_RIMS)
        assert np.abs(G_w @ v).max() < 1e-10 and np.abs(points[:, 2]).max() < 1e-10
    # four wheels, each named; their normal forces carry the weight
    assert run.wheel_names == third_party.CENTAURO_WHEELS and run.normal.shape == (len(run.t), 4)
    np.testing.assert_allclose(run.normal.sum(axis=1), mass * 9.81, rtol=1e-9)
    loaded = load_result(run.save_npz(tmp_path / "cart"))
    np.testing.assert_array_equal(loaded.longitudinal, run.longitudinal)
    assert loaded.wheel_names == run.wheel_names


def test_the_viewer_plays_an_upkie_result(upkie, passive_fall, tmp_path):
    """A saved Upkie run read by the viewer: one ground arrow per wheel at its contact point, and
    the arrows together are the force that moves the centre of mass, m (c_ddot - g)."""
    from krang_dyn.viz import playback as playbacks
    from krang_dyn.viz.html_export import scene_commands
    from krang_dyn.viz.scene import Scene

    path = passive_fall.save_npz(tmp_path / "upkie")
    played = playbacks.load_result(path, nq=upkie.model.nq)
    assert played.ground_reactions.shape == (len(passive_fall.t), 2, 3)
    scene = Scene(upkie, third_party.upkie_urdf())
    k = 150
    q, u, tau = passive_fall.q[k], passive_fall.u[k], passive_fall.tau[k]
    transforms = scene.frame(q, played.ground_reactions[k])
    model, data = upkie.model, upkie.model.createData()
    udot = upkie.forward_dynamics(q, u, tau)
    pin.centerOfMass(model, data, q, upkie.velocity(q, u), upkie.speed_map(q) @ udot + upkie.core.velocity_drift(q, u))
    total = np.zeros(3)
    for wheel, point in zip(("left_wheel", "right_wheel"), upkie.contact_points(q), strict=True):
        base = transforms[f"{scene.root}/arrows/ground_{wheel}"]
        length = transforms[f"{scene.root}/arrows/ground_{wheel}/shaft"][1, 1] / scene.ground_scale
        np.testing.assert_allclose(base[:3, 3], point, atol=1e-12)
        np.testing.assert_allclose(transforms[f"{scene.root}/contacts/{wheel}"][:3, 3], point, atol=1e-12)
        total += base[:3, 1] * length
    np.testing.assert_allclose(
        total, pin.computeTotalMass(model) * (data.acom[0] - model.gravity.linear), rtol=1e-9, atol=1e-9
    )
    commands = scene_commands(scene, played, fps=10.0)  # what the HTML export writes
    assert type(commands[-1]).__name__ == "SetAnimation"


@pytest.mark.slow
def test_krang_dyn_view_plays_an_upkie_result(passive_fall, tmp_path):
    from krang import cli

    path = passive_fall.save_npz(tmp_path / "upkie")
    out = tmp_path / "upkie.html"
    assert (
        cli.main(
            [
                "view",
                str(path),
                "--html",
                str(out),
                "--fps",
                "10",
                "--urdf",
                str(third_party.upkie_urdf()),
                "--wheels",
                *third_party.UPKIE_WHEELS,
                "--root",
                "free_flyer",
            ]
        )
        == 0
    )
    assert out.stat().st_size > 10_000
    # Krang's default robot cannot play it: a named error, exit status 2
    assert cli.main(["view", str(path), "--html", str(out)]) == 2


def test_krang_on_the_general_path_runs_as_on_its_fast_path():
    """Krang on the rolling-contacts evaluator (S(q) at every stage, constrain after every step, the
    least-norm ground forces) gives the quasi-velocity path's run: balancing while turning, pushed.
    The lateral forces agree in total; their split (by load, or equal) is the indeterminate part."""
    import krang
    from krang_dyn.control.balance import BalanceController

    fast, general = krang.load(), krang.load("rolling-contacts")
    assert fast.evaluation == "quasi-velocity" and general.evaluation == "rolling-contacts"
    controller = BalanceController(fast, krang.POSES["home"])
    eq = controller.equilibrium
    q0 = fast.configuration({**eq.coordinates, "q_imu": eq.pitch + 0.03, "psi": 0.4})
    u0 = np.zeros(fast.n_speeds)
    u0[0], u0[1] = 0.3, 0.5
    push = {"torso": lambda t: np.array([30.0, -10.0, 5.0, 0.0, 1.0, 0.0]) if 0.02 <= t < 0.06 else np.zeros(6)}
    a, b = (
        simulate(
            robot,
            q0,
            u0,
            duration=0.1,
            dt=1e-3,
            controller=controller,
            control_period=2e-3,
            wrenches=push,
            progress=False,
            stop_on=(),
        )
        for robot in (fast, general)
    )
    assert a.wheel_names == b.wheel_names == ("left", "right")
    for name in (
        "q",
        "u",
        "tau",
        "kinetic",
        "potential",
        "com",
        "normal",
        "longitudinal",
        "work_actuators",
        "work_external",
        "coordinates",
    ):
        expected, actual = getattr(a, name), getattr(b, name)
        assert np.abs(actual - expected).max() <= 1e-10 * max(1.0, np.abs(expected).max()), name
    np.testing.assert_allclose(b.lateral.sum(axis=1), a.lateral.sum(axis=1), rtol=0, atol=1e-9)
    assert np.abs(b.lateral[:, 0] - b.lateral[:, 1]).max() < 1e-9  # the general path splits equally
    assert [(e.kind, e.subject) for e in a.events] == [(e.kind, e.subject) for e in b.events]
    assert b.contact_drift.max() < 1e-12
