"""The receding-horizon controller (krang_dyn.ocp.mpc) on the simulated plant.

References this code did not produce: central differences of the knots' ``calc`` (through
Crocoddyl's Euler step), a Riccati recursion written here in NumPy on the linear model
(:func:`krang_dyn.full_state_model`) against Crocoddyl's backward pass, the plant's own motion
under a push (and without a controller, which falls), and the balance controller on the same
saturating plant (the slow comparison).
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

crocoddyl = pytest.importorskip("crocoddyl")

import krang  # noqa: E402
from krang.push_comparison import BALANCE, MPC, largest_recovered, planning_model, push_comparison, push_grid  # noqa: E402
from krang_dyn import (  # noqa: E402
    InvalidInputError,
    InvalidTypeError,
    forward_dynamics_derivatives,
    full_state_model,
    simulate,
)
from krang_dyn.ocp.mpc import LIMIT_MARGIN, LIMIT_WEIGHT  # noqa: E402
from krang_dyn.ocp.mpc import MPC as Predictive  # noqa: E402
from krang_dyn.sweep.disturbances import Push  # noqa: E402

HOME = krang.POSES["home"]


@pytest.fixture(scope="module")
def robot():
    return krang.load()


@pytest.fixture(scope="module")
def light():
    return planning_model()


def _short(robot, light, **options):
    """A cheap MPC for the default tests: half a second in 25 knots, arms held by PD."""
    return Predictive(robot, HOME, horizon=0.5, knots=25, period=0.02, model=light, **options)


def test_knot_derivatives_are_central_differences_of_calc(robot, light):
    mpc = _short(robot, light)
    rng = np.random.default_rng(3)
    knot = mpc.problem.runningModels[0]
    data = knot.createData()
    n = 2 * light.n_speeds
    # inside the joints' margins and beyond them (the penalty's both sides)
    for x in (0.02 * rng.standard_normal(n), np.r_[0, 0, 0.05, -0.2, 0.9, rng.standard_normal(5)]):
        tau = mpc.equilibrium.torques + 5 * rng.standard_normal(light.n_torques)
        knot.calc(data, x, tau)
        knot.calcDiff(data, x, tau)
        Fx, Fu, Lx, Lu = (np.array(a) for a in (data.Fx, data.Fu, data.Lx, data.Lu))

        def xnext(x_, tau_):
            knot.calc(data, x_, tau_)
            return np.array(data.xnext), data.cost

        h = 1e-6
        for k in range(n):
            e = np.zeros(n)
            e[k] = h
            (plus, cplus), (minus, cminus) = xnext(x + e, tau), xnext(x - e, tau)
            np.testing.assert_allclose(Fx[:, k], (plus - minus) / (2 * h), rtol=1e-4, atol=1e-6)
            assert Lx[k] == pytest.approx((cplus - cminus) / (2 * h), rel=1e-4, abs=1e-6)
        for k in range(light.n_torques):
            e = np.zeros(light.n_torques)
            e[k] = h
            (plus, cplus), (minus, cminus) = xnext(x, tau + e), xnext(x, tau - e)
            np.testing.assert_allclose(Fu[:, k], (plus - minus) / (2 * h), rtol=1e-4, atol=1e-8)
            assert Lu[k] == pytest.approx((cplus - cminus) / (2 * h), rel=1e-4, abs=1e-6)


def _plain_knot(mpc, model, x, tau):
    """A knot evaluated plainly, through the package's public calls: ``(xout, cost, Fx, Fu, Lx, Lu, Lxx, Luu)``."""
    knot = mpc.problem.runningModels[0].differential
    n = model.n_speeds
    q_eq = mpc.equilibrium.q
    q = pin.integrate(model.model, q_eq, model.speed_map(q_eq) @ x[:n])
    u = x[n:]
    d = forward_dynamics_derivatives(model, q, u, tau)
    # the joints' limits as the plan keeps to them: the margin inside the URDF's, on delta
    excess = np.zeros(2 * n)
    for k in model.layout.joints:
        joint = model.model.joints[model.joint_coordinate_ids[model.speed_names[k]]]
        if joint.nq != 1:
            continue
        lower = model.model.lowerPositionLimit[joint.idx_q] + LIMIT_MARGIN - q_eq[joint.idx_q]
        upper = model.model.upperPositionLimit[joint.idx_q] - LIMIT_MARGIN - q_eq[joint.idx_q]
        if np.isfinite(lower) and np.isfinite(upper) and upper > lower:
            excess[k] = min(x[k] - lower, 0.0) + max(x[k] - upper, 0.0)
    w = tau - knot.tau_eq
    cost = 0.5 * (x @ (knot.Q * x) + w @ (knot.R * w)) + 0.5 * LIMIT_WEIGHT * excess @ excess
    Lxx = np.diag(knot.Q + LIMIT_WEIGHT * (excess != 0))
    return (
        model.forward_dynamics(q, u, tau),
        cost,
        np.hstack([d.d_ddelta, d.d_du]),
        d.d_dtau,
        knot.Q * x + LIMIT_WEIGHT * excess,
        knot.R * w,
        Lxx,
        np.diag(knot.R),
    )


def _knot_outputs(data):
    return tuple(np.array(a) for a in (data.xout, data.cost, data.Fx, data.Fu, data.Lx, data.Lu, data.Lxx, data.Luu))


OUTPUTS = ("xout", "cost", "Fx", "Fu", "Lx", "Lu", "Lxx", "Luu")


def _assert_outputs(got, expected, names=OUTPUTS):
    for name, a, b in zip(names, got, expected, strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12 * max(1.0, np.abs(b).max()), err_msg=name)


@pytest.mark.parametrize("planning", ["light", "full"])
def test_knot_equals_a_plain_evaluation_and_follows_a_changed_point(robot, light, planning):
    """The knot evaluates q(delta) and the limits once per point: never stale when x or u changes, even in place.

    On the arms-locked model and on the whole Krang (its derivatives written by the compiled edge).
    """
    if planning == "full":
        light = robot  # the plan made on the robot itself
    mpc = _short(robot, light)
    knot = mpc.problem.runningModels[0].differential
    data = knot.createData()
    rng = np.random.default_rng(11)
    n = 2 * light.n_speeds
    x = 0.02 * rng.standard_normal(n)
    tau = mpc.equilibrium.torques + rng.standard_normal(light.n_torques)
    beyond = np.r_[0, 0, 0.05, -0.2, 0.9, rng.standard_normal(n - 5)]  # joints past their margins
    knot.calc(data, x, tau)
    knot.calcDiff(data, x, tau)
    _assert_outputs(_knot_outputs(data), _plain_knot(mpc, light, x, tau))
    for change in ("x in place", "tau in place", "calcDiff alone"):
        before = x.copy()
        if change == "tau in place":
            tau += rng.standard_normal(light.n_torques)
        else:
            x[:] = beyond if change == "x in place" else 0.03 * rng.standard_normal(n)
        if change != "calcDiff alone":
            knot.calc(data, x, tau)
        knot.calcDiff(data, x, tau)
        expected = _plain_knot(mpc, light, x, tau)
        got = _knot_outputs(data)
        first = 2 if change == "calcDiff alone" else 0  # xout and cost are calc's, of the previous point
        _assert_outputs(got[first:], expected[first:], OUTPUTS[first:])
        if change == "x in place":  # a point with active limits: the penalty's part is checked too
            assert np.any(np.diag(expected[6]) > knot.Q)
        assert not np.array_equal(before, x) or change == "tau in place"

    # negative control: a point taken for the one cached gives the old point's derivatives
    stale = x.copy()
    x[:] = 0.02 * rng.standard_normal(n)
    data.key = x.tobytes() + tau.tobytes()
    knot.calcDiff(data, x, tau)
    assert np.abs(np.array(data.Fx) - _plain_knot(mpc, light, x, tau)[2]).max() > 1e-6
    assert not np.array_equal(stale, x)


def test_at_rest_the_gains_are_the_riccati_recursion_of_the_linear_model(robot, light):
    """One box-FDDP iteration from the equilibrium is the LQ problem: its gains are the Riccati recursion's."""
    mpc = _short(robot, light)
    mpc(0.0, krang.load().configuration({**HOME, "q_imu": mpc.equilibrium.pitch}), np.zeros(robot.n_speeds))
    linear = full_state_model(light, mpc.equilibrium)
    n, h = light.n_speeds, mpc.dt
    # semi-implicit Euler of zdot = A z + B w: u' = u + h (A z + B w)_u, delta' = delta + h u'
    lower_A, lower_B = linear.A[n:], linear.B[n:]
    E = np.zeros((2 * n, 2 * n))
    E[n:] = h * lower_A
    E[n:, n:] += np.eye(n)
    E[:n] = h * E[n:]
    E[:n, :n] += np.eye(n)
    G = np.vstack([h * h * lower_B, h * lower_B])
    knot = mpc.problem.runningModels[0].differential
    Q, R = h * np.diag(knot.Q), h * np.diag(knot.R)
    P = mpc.lqr.cost
    gains = []
    for _ in range(mpc.knots):
        K = np.linalg.solve(R + G.T @ P @ G, G.T @ P @ E)
        P = Q + E.T @ P @ (E - G @ K)
        gains.append(K)
    gains.reverse()
    for k in (0, mpc.knots // 2, mpc.knots - 1):
        np.testing.assert_allclose(np.array(mpc.solver.K[k]), gains[k], rtol=1e-5, atol=1e-6 * np.abs(gains[k]).max())
    # negative control: the recursion from a zero terminal cost is another gain
    P = np.zeros_like(P)
    for _ in range(mpc.knots):
        K = np.linalg.solve(R + G.T @ P @ G, G.T @ P @ E)
        P = Q + E.T @ P @ (E - G @ K)
    assert np.abs(K - np.array(mpc.solver.K[0])).max() > 1e-2 * np.abs(K).max()


def test_mpc_holds_the_plant_still_and_recovers_a_small_push(robot, light):
    limits = np.full(robot.n_torques, 150.0)
    limits[list(robot.layout.wheel_torques)] = 40.0
    mpc = _short(robot, light, torque_limits=limits)
    q0 = robot.configuration({**HOME, "q_imu": mpc.equilibrium.pitch})
    push = Push(80.0, 0.0, 0.1, 0.2)
    result = simulate(
        robot,
        q0,
        duration=1.6,
        controller=mpc,
        control_period=2e-3,
        wrenches={"torso": push},
        torque_limits=limits,
        progress=False,
    )
    assert result.ok, result.explain()
    pitch = result.coordinate("q_imu") - mpc.equilibrium.pitch
    assert np.abs(pitch[result.t < push.start]).max() < 1e-6  # still before the push
    assert np.abs(pitch).max() > 0.02  # the push did tip it
    assert np.abs(pitch[-100:]).max() < 0.01  # and it is back upright
    assert np.abs(result.tau).max(axis=0) == pytest.approx(np.minimum(np.abs(result.tau).max(axis=0), limits))
    assert mpc.solves == pytest.approx(1.6 / 0.02, abs=1)

    # negative control: the same push without a controller is a fall
    fallen = simulate(robot, q0, duration=1.6, wrenches={"torso": push}, progress=False)
    assert not fallen.ok and fallen.events[0].kind in ("fall", "joint_limit")


def test_bad_arguments_are_named(robot, light):
    with pytest.raises(InvalidInputError, match="knots"):
        Predictive(robot, HOME, knots=1)
    with pytest.raises(InvalidInputError, match="period"):
        Predictive(robot, HOME, horizon=1.0, knots=10, period=0.05)
    with pytest.raises(InvalidInputError, match="torque_limits"):
        Predictive(robot, HOME, torque_limits=np.full(3, 1.0), model=light)
    with pytest.raises(InvalidTypeError, match="model"):
        Predictive(robot, HOME, model="light")
    with pytest.raises(InvalidInputError, match="model"):  # speeds the robot does not have
        Predictive(light, None, model=robot)


@pytest.mark.slow
def test_mpc_recovers_pushes_a_fifth_larger_than_the_balance_controller_on_saturating_motors(tmp_path):
    from krang_dyn.sweep.runner import run_sweep

    forces = np.arange(120.0, 281.0, 20.0)  # about 20 min on two loaded cores
    table = run_sweep(push_comparison(), push_grid(forces), tmp_path, n_workers=2)
    largest = largest_recovered(table)
    assert math.isfinite(largest[BALANCE]) and math.isfinite(largest[MPC])
    assert largest[MPC] >= 1.2 * largest[BALANCE], largest
