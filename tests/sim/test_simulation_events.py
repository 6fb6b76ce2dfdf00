"""A run says when its model stops holding; what it recorded up to then is kept and saves; the lean
step gives what a plain loop over the public methods gives."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

import krang
from krang_dyn.control.balance import BalanceController
from krang_dyn.errors import InvalidInputError
from krang_dyn.sim.result import SimulationResult, load_result
from krang_dyn.sim.simulate import simulate


@pytest.fixture(scope="module")
def controller(robot):
    return BalanceController(robot, krang.POSES["home"])


def test_without_a_controller_the_robot_falls_and_the_run_says_so(robot):
    """Why: with no controller it fell through the floor and simulate returned normally."""
    q = robot.configuration({**krang.POSES["home"], "q_imu": 0.2})
    result = simulate(robot, q, duration=5.0, progress=False)
    assert not result.ok and result.stopped
    first = result.events[0]
    assert first.kind in ("fall", "lift_off", "slip", "joint_limit")
    assert result.t[-1] < 5.0 and result.t[-2] < first.t <= result.t[-1]
    # stopped at once: nothing recorded is non-physical beyond the one sample that showed it
    assert result.com[:, 2].min() > 0.0 and result.normal[:-1].min() >= 0.0


def test_a_fall_is_located_when_only_recorded(robot):
    q = robot.configuration({**krang.POSES["home"], "q_imu": 0.2})
    result = simulate(robot, q, duration=1.5, progress=False, stop_on=("diverged",))
    falls = [e for e in result.events if e.kind == "fall" and e.subject == "pitch"]
    assert falls and result.t[-1] == 1.5
    k = np.searchsorted(result.t, falls[0].t)
    pitch = np.abs(result.coordinate("q_imu"))
    assert pitch[k - 1] <= math.pi / 2 < pitch[k]  # the bound is crossed inside the step of the event


def test_lift_off_is_an_event(robot, controller):
    weight = sum(i.mass for i in robot.model.inertias) * 9.81
    lift = {"torso": lambda t: np.array([0.0, 0.0, 2.0 * weight * min(t / 0.01, 1.0), 0, 0, 0])}
    result = simulate(
        robot,
        controller.equilibrium.q,
        duration=0.05,
        controller=controller,
        wrenches=lift,
        progress=False,
        stop_on=("lift_off",),
    )
    assert result.events[0].kind == "slip"  # unloading a wheel that pushes sideways: it slips first
    event = result.events[-1]
    assert event.kind == "lift_off" and not result.ok and result.stopped
    # the normal force at the previous sample is >= 0, at the last one < 0; the event lies between
    side = ("left", "right").index(event.subject)
    assert result.normal[-2, side] >= 0 > result.normal[-1, side]
    assert result.t[-2] < event.t <= result.t[-1]


def test_slip_is_an_event_with_the_callers_friction(robot, controller):
    result = simulate(
        robot,
        controller.equilibrium.q,
        duration=0.2,
        controller=lambda t, q, u: np.r_[40.0, 40.0, np.zeros(robot.n_torques - 2)],
        mu=0.05,
        progress=False,
    )
    event = result.events[0]
    assert event.kind == "slip" and result.friction_ratio[-1].max() > 0.05
    assert simulate(robot, controller.equilibrium.q, duration=0.2, controller=controller, mu=0.8, progress=False).ok


def test_divergence_is_caught_before_a_nan_reaches_a_check(robot, controller):
    """Why: the zero-pose demo died with 'u must be finite' from inside an RK4 stage."""

    def wild(t, q, u):
        return np.full(robot.n_torques, 1e9)

    result = simulate(
        robot, controller.equilibrium.q, duration=0.1, controller=wild, progress=False, stop_on=("diverged",)
    )
    assert result.events[-1].kind == "diverged" and not result.ok
    assert np.isfinite(result.u).all() and np.isfinite(result.q).all()


def test_the_caller_chooses_what_stops(robot):
    q = robot.configuration({**krang.POSES["home"], "q_w": 0.02})
    u = np.zeros(robot.n_speeds)
    u[robot.speed_names.index("q_w")] = -1.0
    recorded = simulate(robot, q, u, duration=0.05, progress=False, stop_on=("fall", "lift_off", "slip"))
    assert recorded.t[-1] == 0.05 and [e.kind for e in recorded.events] == ["joint_limit"]
    assert not recorded.ok and not recorded.stopped


@pytest.mark.parametrize("side", ["lower", "upper"])
def test_a_joint_limit_is_found_on_either_side_at_the_interpolated_crossing(robot, side):
    from krang_dyn.sim.events import JointLimitWatch

    joint = robot.model.getJointId("left_arm_1_joint")
    k = robot.model.idx_qs[joint]
    tolerance = 1e-3
    bound = (
        robot.model.lowerPositionLimit[k] - tolerance
        if side == "lower"
        else robot.model.upperPositionLimit[k] + tolerance
    )
    inward = 1.0 if side == "lower" else -1.0
    inside, outside = robot.configuration(krang.POSES["home"]), robot.configuration(krang.POSES["home"])
    inside[k], outside[k] = bound + 0.03 * inward, bound - 0.01 * inward  # 0.03 within, then 0.01 past
    watch = JointLimitWatch(robot, tolerance)
    assert watch.check(0.0, 0.0, inside) == []
    events = watch.check(0.0, 1.0, outside)
    assert [(e.kind, e.subject) for e in events] == [("joint_limit", "q_1l")] and side in events[0].detail
    assert events[0].t == pytest.approx(0.75)  # the margin goes 0.03 -> -0.01: zero at 3/4 of the interval
    assert watch.check(1.0, 2.0, outside) == []  # already past: not reported again


def test_a_stopped_result_saves_and_loads(robot, tmp_path):
    q = robot.configuration({**krang.POSES["home"], "q_imu": 0.2})
    result = simulate(robot, q, duration=5.0, progress=False)
    path = result.save_npz(tmp_path / "fell")
    assert path == tmp_path / "fell.npz" and path.is_file()  # Why: save_npz("out") returned a missing path
    loaded = load_result(path)
    assert isinstance(loaded, SimulationResult) and loaded.events == result.events and not loaded.ok
    for name in ("t", "q", "u", "normal", "com", "coordinates"):
        np.testing.assert_array_equal(getattr(loaded, name), getattr(result, name))
    assert loaded.stopped and loaded.duration == 5.0


def test_bad_result_files_get_a_named_error(robot, tmp_path):
    """Why: a truncated result file gave BadZipFile."""
    result = simulate(robot, robot.configuration(krang.POSES["home"]), duration=0.01, progress=False)
    good = result.save_npz(tmp_path / "good.npz").read_bytes()
    truncated = tmp_path / "truncated.npz"
    truncated.write_bytes(good[: len(good) // 2])
    corrupted = tmp_path / "corrupted.npz"
    corrupted.write_bytes(good[:100] + bytes(200) + good[300:])
    other = tmp_path / "other.npz"
    np.savez(other, t=np.zeros(3), q=np.zeros((3, 4)))
    wrong_shape = tmp_path / "wrong_shape.npz"
    with np.load(tmp_path / "good.npz") as archive:
        arrays = dict(archive)
    arrays["u"] = arrays["u"][:, :3]
    np.savez(wrong_shape, **arrays)
    for path, argument in (
        (tmp_path / "absent.npz", "path"),
        (truncated, "path"),
        (corrupted, "path"),
        (other, "path"),
        (wrong_shape, "path['u']"),
    ):
        with pytest.raises(InvalidInputError) as caught:
            load_result(path)
        assert caught.value.argument == argument


def test_a_duration_that_is_not_a_multiple_of_dt_ends_exactly_there(robot):
    """Why: simulate(duration=1.0, dt=0.3) silently ended at 0.9."""
    q = robot.configuration({**krang.POSES["home"], "q_imu": 0.1})
    result = simulate(robot, q, duration=0.0105, dt=1e-3, progress=False, stop_on=())
    assert result.t[-1] == 0.0105 and len(result.t) == 12
    np.testing.assert_allclose(np.diff(result.t)[-1], 5e-4, rtol=1e-9)
    reference = simulate(robot, q, duration=0.0105, dt=0.0105 / 100, progress=False, stop_on=())
    np.testing.assert_allclose(result.q[-1], reference.q[-1], atol=1e-9)


class _Spring:
    """A horizontal spring pulling the torso towards a fixed point (stiffness k [N/m])."""

    def __init__(self, anchor, k):
        self.anchor, self.k = np.asarray(anchor), k

    def wrenches(self, robot, t, q, u):
        data = robot.model.createData()
        pin.framesForwardKinematics(robot.model, data, q)
        point = data.oMf[robot.model.getFrameId("torso")].translation
        force = self.k * (self.anchor - point)
        force[2] = 0.0
        return {"torso": np.concatenate((force, np.zeros(3)))}


def test_environment_elements_push_and_are_recorded(robot, controller):
    spring = _Spring((0.3, 0.1, 1.0), 200.0)
    result = simulate(
        robot,
        controller.equilibrium.q,
        duration=0.3,
        controller=controller,
        environment=[spring, spring],
        progress=False,
    )
    recorded = result.environment_wrenches["torso"]
    assert recorded.shape == (len(result.t), 6)
    for k in (0, len(result.t) // 2, -1):  # summed over the two elements, at the recorded states
        np.testing.assert_allclose(
            recorded[k],
            2 * spring.wrenches(robot, result.t[k], result.q[k], result.u[k])["torso"],
            rtol=1e-12,
            atol=1e-12,
        )
    np.testing.assert_allclose(result.external_force, recorded[:, :3], rtol=1e-12, atol=1e-12)
    # its work is in the external work: the energy balance closes
    assert np.abs(result.work_external).max() > 1e-3
    work = result.work_actuators + result.work_external
    assert np.abs(result.energy_balance_error).max() <= 1e-6 * np.abs(work).max()


# -- the lean step against a plain loop over the public methods ---------------------------------


def _reference_run(robot, q, duration, dt, controller, hold, wrenches, mu):
    """RK4 on the chart with the robot's public methods; ground forces from the centroidal momentum
    balance and Pinocchio's constraint multipliers (not the simulator's RNEA root wrench)."""
    model, data, S, G = (
        robot.model,
        robot.model.createData(),
        robot.speed_map(robot.configuration()),
        robot.base.constraint_jacobian,
    )
    u = np.zeros(robot.n_speeds)
    steps = round(duration / dt)

    def rhs(t, q, u, tau):
        active = {key: f(t) for key, f in wrenches.items()}
        udot = robot.forward_dynamics(q, u, tau, active)
        return (
            udot,
            float(u @ robot.input_matrix(robot.configuration()) @ tau),
            float(robot.wrench_forces(q, active) @ u),
        )

    def chart(base, qi, v):
        return pin.dDifference(model, base, qi, pin.ARG1) @ v

    rows = {
        name: []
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
        )
    }
    work = external = 0.0
    tau = np.zeros(robot.n_torques)
    for i in range(steps + 1):
        t = i * dt
        if i < steps and i % hold == 0:
            tau = controller(t, q.copy(), u.copy())
        active = {key: f(t) for key, f in wrenches.items()}
        udot = robot.forward_dynamics(q, u, tau, active)
        # ground forces, independently: multipliers by least squares on the full model's residual
        residual = pin.rnea(model, data, q, S @ u, S @ udot) - robot.full_input_matrix @ tau
        for key, w in active.items():
            frame = robot.end_effector_frames.get(key, key)
            residual -= pin.computeFrameJacobian(model, data, q, model.getFrameId(frame), pin.LOCAL_WORLD_ALIGNED).T @ w
        multipliers = np.linalg.solve(G @ G.T, G @ residual)
        pin.computeCentroidalMomentumTimeVariation(model, data, q, S @ u, S @ udot)
        com, dh = data.com[0].copy(), data.dhg.copy()
        e_x, e_y = np.array([q[2], q[3], 0.0]), np.array([-q[3], q[2], 0.0])
        root = data.oMi[1].translation.copy()
        force, moment = np.zeros(3), np.zeros(3)
        pin.updateFramePlacements(model, data)
        for key, w in active.items():
            point = data.oMf[model.getFrameId(robot.end_effector_frames.get(key, key))].translation
            force += w[:3]
            moment += np.cross(point - com, w[:3]) + w[3:]
        mass = data.mass[0]
        vertical = dh.linear[2] - mass * model.gravity.linear[2] - force[2]
        contacts = np.array([root + robot.track_width / 2 * e_y, root - robot.track_width / 2 * e_y])
        roll = (dh.angular - moment) @ e_x + (root[2] - com[2]) * multipliers[0]
        normal = np.linalg.solve([[1.0, 1.0], list((contacts - com) @ e_y)], [vertical, roll])
        for name, value in (
            ("q", q),
            ("u", u),
            ("tau", tau),
            ("kinetic", 0.5 * u @ robot.mass_matrix(q) @ u),
            ("potential", pin.computePotentialEnergy(model, data, q)),
            ("com", pin.centerOfMass(model, data, q)),
            ("normal", normal),
            ("longitudinal", multipliers[1:]),
            ("work_actuators", work),
            ("work_external", external),
        ):
            rows[name].append(np.copy(value))
        if i == steps:
            break
        a1, p1, e1 = rhs(t, q, u, tau)
        x1 = S @ u
        u2, q2 = u + 0.5 * dt * a1, pin.integrate(model, q, 0.5 * dt * x1)
        x2 = chart(q, q2, S @ u2)
        a2, p2, e2 = rhs(t + 0.5 * dt, q2, u2, tau)
        u3, q3 = u + 0.5 * dt * a2, pin.integrate(model, q, 0.5 * dt * x2)
        x3 = chart(q, q3, S @ u3)
        a3, p3, e3 = rhs(t + 0.5 * dt, q3, u3, tau)
        u4, q4 = u + dt * a3, pin.integrate(model, q, dt * x3)
        x4 = chart(q, q4, S @ u4)
        a4, p4, e4 = rhs(t + dt, q4, u4, tau)
        q = pin.integrate(model, q, dt / 6 * (x1 + 2 * x2 + 2 * x3 + x4))
        u = u + dt / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
        work += dt / 6 * (p1 + 2 * p2 + 2 * p3 + p4)
        external += dt / 6 * (e1 + 2 * e2 + 2 * e3 + e4)
    return {name: np.array(values) for name, values in rows.items()}


def test_the_lean_step_matches_a_plain_loop(robot, controller):
    eq = controller.equilibrium
    q = robot.configuration({**eq.coordinates, "q_imu": eq.pitch + 0.03, "psi": 0.4})
    push = {
        "torso": lambda t: np.array([30.0, -10.0, 5.0, 0.0, 1.0, 0.0]) if 0.02 <= t < 0.06 else np.zeros(6),
        "left": lambda t: np.array([0.0, 5.0 * np.sin(20 * t), 0.0, 0.0, 0.0, 0.0]),
    }
    # The heading error makes the wheels slip at mu = 0.8; the comparison is of the numbers, kept running.
    result = simulate(
        robot,
        q,
        duration=0.1,
        dt=1e-3,
        controller=controller,
        control_period=2e-3,
        wrenches=push,
        progress=False,
        stop_on=(),
    )
    assert len(result.t) == 101
    reference = _reference_run(robot, q, 0.1, 1e-3, controller, 2, push, 0.8)
    for name, expected in reference.items():
        actual = getattr(result, name)
        scale = max(1.0, np.abs(expected).max())
        assert np.abs(actual - expected).max() <= 1e-12 * scale, name
