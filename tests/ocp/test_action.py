"""The Crocoddyl action model of a rolling robot (krang_dyn.ocp.action, state, costs, dynamics).

References this code did not produce: central differences of ``calc`` (and of Crocoddyl's own
Euler step), the robot's own ``integrate``, Crocoddyl's ``DifferentialActionModelNumDiff`` and,
on a fixed-base arm, Crocoddyl's ``DifferentialActionModelFreeFwdDynamics`` (skipped where
crocoddyl's compiled Pinocchio does not agree with the installed one).  Each family has a
negative control.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

crocoddyl = pytest.importorskip("crocoddyl")

import krang  # noqa: E402
from krang_dyn import find_equilibrium, forward_dynamics_derivatives, ocp  # noqa: E402
from krang_dyn.errors import InvalidInputError, InvalidTypeError  # noqa: E402


@pytest.fixture(scope="module")
def krang_robot():
    return krang.load()


@pytest.fixture(scope="module")
def krang_q0(krang_robot):
    return find_equilibrium(krang_robot, krang.POSES["home"]).q


TOLERANCE = 1e-5
"""Largest relative error of a derivative against central differences of calc."""


def full_model(robot, q0, extra_terms=()):
    """A Krang action model with every cost kind: Crocoddyl's residuals and the Pinocchio terms."""
    dyn = ocp.RollingDynamics(robot)
    state = ocp.RollingState(dyn, q0)
    terms = [
        ocp.BasePose(dyn, 2.0, 0.3, 0.2, running=True),
        ocp.FrameTranslation(robot.model, "left_ee", [0.6, 0.1, 0.9], running=True),
        ocp.CenterOfMass([0.05, 0.0, 0.6], running=True),
        ocp.GroundMargins(dyn, 1e-3, min_normal=1000.0, mu=0.01),  # both margins active at the states below
        ocp.state_regularization(state, state.zero(), np.linspace(0.5, 2.0, 2 * robot.n_speeds)),
        ocp.joint_limits(state, list(robot.layout.joints), 10.0),
        *extra_terms,
    ]
    model = ocp.DifferentialActionModelRolling(state, terms=terms)
    model.costs.addCost(
        "tau", crocoddyl.CostModelResidual(state, crocoddyl.ResidualModelControl(state, model.nu)), 1e-3
    )
    return model


def differences(function, x, n, step, move):
    """Central differences of ``function(move(x, dz))`` along each of ``n`` directions."""
    columns = []
    for k in range(n):
        e = np.zeros(n)
        e[k] = step
        columns.append((np.atleast_1d(function(move(x, e))) - np.atleast_1d(function(move(x, -e)))) / (2 * step))
    return np.column_stack(columns)


def random_point(model, rng, spread=0.3):
    state = model.rolling_state
    n = state.n_speeds
    x = state.integrate(
        state.zero(), np.concatenate([spread * rng.standard_normal(n), spread * rng.standard_normal(n)])
    )
    return x, 5.0 * rng.standard_normal(model.nu)


def check_against_differences(model, x, tau, terminal=False):
    """Largest relative errors of (Fx, Fu, Lx, Lu) against central differences of calc."""
    state = model.rolling_state
    n = state.n_speeds
    data = model.createData()
    if terminal:
        model.calc(data, x)
        model.calcDiff(data, x)
    else:
        model.calc(data, x, tau)
        model.calcDiff(data, x, tau)

    def run(x_, tau_):
        d = model.createData()
        if terminal:
            model.calc(d, x_)
        else:
            model.calc(d, x_, tau_)
        return d.xout.copy(), d.cost

    along_x = lambda x_, e: state.integrate(x_, e)
    plus = lambda t, e: t + e
    Fx = differences(lambda x_: run(x_, tau)[0], x, 2 * n, 1e-6, along_x)
    Lx = differences(lambda x_: run(x_, tau)[1], x, 2 * n, 1e-6, along_x)[0]
    errors = {"Lx": np.abs(Lx - data.Lx).max() / max(1.0, np.abs(Lx).max())}
    if not terminal:
        Fu = differences(lambda t: run(x, t)[0], tau, model.nu, 1e-3, plus)
        Lu = differences(lambda t: run(x, t)[1], tau, model.nu, 1e-3, plus)[0]
        errors["Fx"] = np.abs(Fx - data.Fx).max() / np.abs(Fx).max()
        errors["Fu"] = np.abs(Fu - data.Fu).max() / np.abs(Fu).max()
        errors["Lu"] = np.abs(Lu - data.Lu).max() / max(1.0, np.abs(Lu).max())
    return errors


# -- the state --------------------------------------------------------------------------------


def test_state_integrates_as_the_robot_rolls(krang_robot, krang_q0):
    """integrate((q, u), (u dt, 0)) is robot.integrate(q, u, dt): the heading, position and wheels move together."""
    state = ocp.RollingState(ocp.RollingDynamics(krang_robot), krang_q0)
    rng = np.random.default_rng(1)
    u = rng.standard_normal(krang_robot.n_speeds)
    x = np.concatenate([krang_q0, u])
    moved = state.integrate(x, np.concatenate([0.05 * u, np.zeros_like(u)]))
    np.testing.assert_allclose(moved[: krang_robot.model.nq], krang_robot.integrate(krang_q0, u, 0.05), atol=1e-14)
    # and diff reads the step back
    np.testing.assert_allclose(state.diff(x, moved), np.concatenate([0.05 * u, np.zeros_like(u)]), atol=1e-12)


def test_state_jacobians_match_differences(krang_robot, krang_q0):
    state = ocp.RollingState(ocp.RollingDynamics(krang_robot), krang_q0)
    rng = np.random.default_rng(2)
    n = state.n_speeds
    x0 = state.integrate(state.zero(), 0.2 * rng.standard_normal(2 * n))
    # a pure-joint displacement stays on the chart: the Jacobians are exact there
    dx = np.zeros(2 * n)
    dx[3:n] = 0.1 * rng.standard_normal(n - 3)
    dx[n:] = rng.standard_normal(n)
    x1 = state.integrate(x0, dx)
    J0, J1 = state.Jdiff(x0, x1, crocoddyl.Jcomponent.both)
    along = lambda x_, e: state.integrate(x_, e)
    np.testing.assert_allclose(J1, differences(lambda y: state.diff(x0, y), x1, 2 * n, 1e-6, along), atol=1e-7)
    np.testing.assert_allclose(J0, differences(lambda y: state.diff(y, x1), x0, 2 * n, 1e-6, along), atol=1e-7)
    Ji0, Ji1 = state.Jintegrate(x0, dx, crocoddyl.Jcomponent.both)
    x_next = state.integrate(x0, dx)
    np.testing.assert_allclose(
        Ji1,
        differences(lambda z: state.diff(x_next, state.integrate(x0, z)), dx, 2 * n, 1e-6, lambda z, e: z + e),
        atol=1e-7,
    )
    np.testing.assert_allclose(
        Ji0, differences(lambda y: state.diff(x_next, state.integrate(y, dx)), x0, 2 * n, 1e-6, along), atol=1e-7
    )
    np.testing.assert_allclose(state.Jdiff(x0, x1, crocoddyl.Jcomponent.second), J1)
    # the transport (by blocks) is the product with the Jacobians, here along a turn
    turn = 0.2 * rng.standard_normal(2 * n)
    Jin = rng.standard_normal((2 * n, 2 * n + 3))
    for component in (crocoddyl.Jcomponent.first, crocoddyl.Jcomponent.second):
        J = state.Jintegrate(x0, turn, component)
        transported = state.JintegrateTransport(x0, turn, Jin, component)
        np.testing.assert_allclose(transported, J @ Jin, rtol=1e-12, atol=1e-12 * np.abs(J @ Jin).max())
        assert np.abs(transported - Jin).max() > 1e-5  # negative control: it does move the chart rows


# -- the action model ---------------------------------------------------------------------


def test_derivatives_match_differences_of_calc_at_random_states(krang_robot, krang_q0):
    model = full_model(krang_robot, krang_q0)
    rng = np.random.default_rng(3)
    for _ in range(2):
        x, tau = random_point(model, rng)
        errors = check_against_differences(model, x, tau)
        assert max(errors.values()) < TOLERANCE, errors
    terminal = check_against_differences(model, x, tau, terminal=True)
    assert terminal["Lx"] < TOLERANCE, terminal


def test_ground_margins_are_active_where_checked(krang_robot, krang_q0):
    """The state above sits inside the margins' barrier (else their derivatives go unchecked)."""
    model = full_model(krang_robot, krang_q0)
    x, tau = random_point(model, np.random.default_rng(3))
    data = model.createData()
    model.calc(data, x, tau)
    margins = next(t for t in model.terms if isinstance(t, ocp.GroundMargins))
    f = margins.forces(x[: krang_robot.model.nq], x[krang_robot.model.nq :], tau, data.xout).reshape(-1, 3)
    r = margins.margins(f.ravel())
    assert np.all(r < 0), r  # every row inside the barrier: each enters the gradient


class _WrongSpeedDerivative(ocp.RollingDynamics):
    """Negative control: d udot / d u dropped."""

    def derivatives(self, q, u, tau):
        udot, d_ddelta, d_du, d_dtau = super().derivatives(q, u, tau)
        return udot, d_ddelta, 0 * d_du, d_dtau


class _WrongFrameJacobian(ocp.FrameTranslation):
    """Negative control: the frame Jacobian taken in the local frame instead of world-aligned."""

    def jacobians(self, model, data, q, u, tau):
        J = pin.getFrameJacobian(model.rolling_state.model, data.pinocchio, self.frame_id, pin.LOCAL)
        n = model.dynamics.n_speeds
        Rx = np.zeros((3, 2 * n))
        Rx[:, :n] = J[:3] @ model.dynamics.speed_map(q)
        return Rx, np.zeros((3, model.nu))


def test_negative_controls_fail_the_difference_check(krang_robot, krang_q0):
    rng = np.random.default_rng(4)
    state = ocp.RollingState(_WrongSpeedDerivative(krang_robot), krang_q0)
    broken = ocp.DifferentialActionModelRolling(state)
    x, tau = random_point(broken, rng)
    assert check_against_differences(broken, x, tau)["Fx"] > 100 * TOLERANCE
    model = ocp.DifferentialActionModelRolling(
        ocp.RollingState(ocp.RollingDynamics(krang_robot), krang_q0),
        terms=[_WrongFrameJacobian(krang_robot.model, "left_ee", [0.6, 0.1, 0.9], running=True)],
    )
    assert check_against_differences(model, x, tau)["Lx"] > 100 * TOLERANCE


@pytest.mark.parametrize("integrator", ["euler", "rk4"])
def test_crocoddyls_integrators_match_differences(krang_robot, krang_q0, integrator):
    """Crocoddyl's own Euler and RK4 steps on this model and state: Fx, Fu against differences of xnext."""
    model = full_model(krang_robot, krang_q0)
    if integrator == "euler":
        step = crocoddyl.IntegratedActionModelEuler(model, 0.02)
    else:
        step = crocoddyl.IntegratedActionModelRK(model, crocoddyl.RKType.four, 0.02)
    state = model.rolling_state
    n = state.n_speeds
    # joint speeds and torques only: the base stays on the chart (see krang_dyn.ocp.state)
    x = state.integrate(state.zero(), np.concatenate([np.zeros(3), 0.2 * np.ones(n - 3), np.zeros(3), np.ones(n - 3)]))
    tau = np.zeros(model.nu)
    tau[2:] = 3.0
    data = step.createData()
    step.calc(data, x, tau)
    step.calcDiff(data, x, tau)
    x_next = data.xnext.copy()

    def next_state(x_, tau_):
        d = step.createData()
        step.calc(d, x_, tau_)
        return state.diff(x_next, d.xnext)

    Fx = differences(lambda y: next_state(y, tau), x, 2 * n, 1e-6, lambda y, e: state.integrate(y, e))
    Fu = differences(lambda t: next_state(x, t), tau, model.nu, 1e-3, lambda t, e: t + e)
    assert np.abs(Fx - data.Fx).max() < 1e-5 * np.abs(Fx).max()
    assert np.abs(Fu - data.Fu).max() < 1e-5 * np.abs(Fu).max()


def test_crocoddyl_numdiff_agrees(krang_robot, krang_q0):
    """Crocoddyl's DifferentialActionModelNumDiff (its differences, through this state's integrate)."""
    model = full_model(krang_robot, krang_q0)
    numdiff = crocoddyl.DifferentialActionModelNumDiff(model, False)
    x, tau = random_point(model, np.random.default_rng(5))
    data, nd = model.createData(), numdiff.createData()
    model.calc(data, x, tau)
    model.calcDiff(data, x, tau)
    numdiff.calc(nd, x, tau)
    numdiff.calcDiff(nd, x, tau)
    assert np.abs(nd.Fx - data.Fx).max() < 1e-3 * np.abs(data.Fx).max()
    assert np.abs(nd.Fu - data.Fu).max() < 1e-3 * np.abs(data.Fu).max()


def test_the_knots_shortcuts_equal_the_plain_evaluation(krang_robot, krang_q0):
    """What the action model skips or takes by blocks gives the plain evaluation's numbers to 1e-12.

    The chart derivatives from the core against ``forward_dynamics_derivatives``; the state
    residual's block gradient and Hessian against the dense products of ``RollingTerm.calc_diff``;
    a model without kinematic terms (no forward kinematics) against the same terms beside a frame
    goal whose weight is zero.
    """
    rng = np.random.default_rng(12)
    model = full_model(krang_robot, krang_q0)
    state = model.rolling_state
    nq = state.model.nq
    for spread in (0.3, 1.0):  # inside the joints' limits and past some
        x, tau = random_point(model, rng, spread)
        q, u = x[:nq], x[nq:]
        udot, d_ddelta, d_du, d_dtau = model.dynamics.derivatives(q, u, tau)
        plain = forward_dynamics_derivatives(krang_robot, q, u, tau)
        for name, a, b in (
            ("udot", udot, plain.udot),
            ("d_ddelta", d_ddelta, plain.d_ddelta),
            ("d_du", d_du, plain.d_du),
        ):
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12 * np.abs(b).max(), err_msg=name)
        np.testing.assert_allclose(d_dtau, plain.d_dtau, rtol=1e-12, atol=1e-12 * np.abs(plain.d_dtau).max())
        data = model.createData()
        model.calc(data, x, tau)
        for term, term_data in zip(model.terms, data.terms, strict=True):
            if not isinstance(term, ocp.costs.StateResidual):
                continue
            blocks, dense = _shapes(model), _shapes(model)
            term.calc_diff(term_data, model, data, q, u, tau, False, blocks)
            ocp.costs.RollingTerm.calc_diff(term, term_data, model, data, q, u, tau, False, dense)
            for a, b in zip(blocks, dense, strict=True):
                np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12 * max(1.0, np.abs(b).max()))
        if spread == 1.0:  # the last term, the joint limits, is active at the far point: its blocks are checked
            assert any(np.any(b) for b in dense)
    # negative control: the dense products at another configuration are not the blocks' numbers
    regularization, regularization_data = model.terms[4], data.terms[4]
    assert isinstance(regularization, ocp.costs.StateResidual)
    blocks, moved = _shapes(model), _shapes(model)
    regularization.calc_diff(regularization_data, model, data, q, u, tau, False, blocks)
    q_moved = state.integrate(x, np.full(state.ndx, 0.1))[:nq]
    ocp.costs.RollingTerm.calc_diff(regularization, regularization_data, model, data, q_moved, u, tau, False, moved)
    assert np.abs(blocks[2] - moved[2]).max() > 1e-6 * np.abs(blocks[2]).max()

    # without kinematic terms: the same numbers as with a zero-weight frame goal that asks for them
    plain_terms = [t for t in full_model(krang_robot, krang_q0).terms if not t.needs_kinematics]
    goal = ocp.FrameTranslation(krang_robot.model, "left_ee", [0.6, 0.1, 0.9], weights=(0.0, 0.0, 0.0), running=True)
    lean, kinematic = (
        ocp.DifferentialActionModelRolling(state, terms=terms) for terms in (plain_terms, [*plain_terms, goal])
    )
    assert lean.createData().needs_kinematics is False and kinematic.createData().needs_kinematics is True
    x, tau = random_point(model, rng)
    outputs = []
    for m in (lean, kinematic):
        d = m.createData()
        m.calc(d, x, tau)
        m.calcDiff(d, x, tau)
        outputs.append([np.array(getattr(d, f)) for f in ("xout", "cost", "Fx", "Fu", "Lx", "Lu", "Lxx", "Luu")])
    for a, b in zip(*outputs, strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12 * max(1.0, np.abs(b).max()))


def _shapes(model):
    ndx, nu = model.state.ndx, model.nu
    return (np.zeros(ndx), np.zeros(nu), np.zeros((ndx, ndx)), np.zeros((ndx, nu)), np.zeros((nu, nu)))


def test_terminal_node_has_no_dynamics(krang_robot, krang_q0):
    model = full_model(krang_robot, krang_q0)
    data = model.createData()
    x, _ = random_point(model, np.random.default_rng(6))
    model.calc(data, x)
    assert np.all(data.xout == 0.0)
    assert data.cost > 0


# -- the fixed-base special case ------------------------------------------------------------


def krang_arm(robot):
    """Krang's left arm alone, bolted to the world at the home pose: the planar root and every other joint locked."""
    model = robot.model
    arm = {f"q_{k}l" for k in range(1, 8)}
    names = {v: k for k, v in krang.JOINT_COORDINATES.items()}
    keep = {model.getJointId(names[c]) for c in arm}
    lock = [j for j in range(1, model.njoints) if j not in keep]
    q_ref = robot.configuration(krang.POSES["home"])
    return pin.buildReducedModel(model, lock, q_ref)


def _crocoddyl_pinocchio_agrees(model):
    """Whether crocoddyl's compiled view of Pinocchio gives the installed pin's ABA (same ABI)."""
    state = crocoddyl.StateMultibody(model)
    free = crocoddyl.DifferentialActionModelFreeFwdDynamics(
        state, crocoddyl.ActuationModelFull(state), crocoddyl.CostModelSum(state, model.nv)
    )
    data = free.createData()
    q, v, tau = pin.neutral(model) + 0.3, np.full(model.nv, 0.5), np.full(model.nv, 2.0)
    free.calc(data, np.concatenate([q, v]), tau)
    return np.allclose(data.xout, pin.aba(model, model.createData(), q, v, tau), atol=1e-9)


def fixed_base_pair(arm):
    """This package's model on a fixed-base arm and Crocoddyl's own, with the same costs (state, control)."""
    rng = np.random.default_rng(7)
    x_ref = np.concatenate([pin.neutral(arm) + 0.2 * rng.standard_normal(arm.nq), np.zeros(arm.nv)])
    s = ocp.RollingState(ocp.FixedBaseDynamics(arm))
    ours = ocp.DifferentialActionModelRolling(s, terms=[ocp.state_regularization(s, x_ref, np.full(2 * arm.nv, 2.0))])
    ours.costs.addCost("u", crocoddyl.CostModelResidual(s, crocoddyl.ResidualModelControl(s, arm.nv)), 1e-2)
    multibody = crocoddyl.StateMultibody(arm)
    costs = crocoddyl.CostModelSum(multibody, arm.nv)
    costs.addCost(
        "x", crocoddyl.CostModelResidual(multibody, crocoddyl.ResidualModelState(multibody, x_ref, arm.nv)), 2.0
    )
    costs.addCost("u", crocoddyl.CostModelResidual(multibody, crocoddyl.ResidualModelControl(multibody, arm.nv)), 1e-2)
    theirs = crocoddyl.DifferentialActionModelFreeFwdDynamics(multibody, crocoddyl.ActuationModelFull(multibody), costs)
    return ours, theirs


def test_fixed_base_matches_crocoddyls_free_forward_dynamics(krang_robot):
    arm = krang_arm(krang_robot)
    if not _crocoddyl_pinocchio_agrees(arm):
        pytest.skip("crocoddyl's compiled Pinocchio disagrees with the installed pin's ABA (a binary mismatch)")
    ours, theirs = fixed_base_pair(arm)
    rng = np.random.default_rng(8)
    for _ in range(3):
        x = np.concatenate([pin.randomConfiguration(arm), rng.standard_normal(arm.nv)])
        tau = rng.standard_normal(arm.nv)
        a, b = ours.createData(), theirs.createData()
        for m, d in ((ours, a), (theirs, b)):
            m.calc(d, x, tau)
            m.calcDiff(d, x, tau)
        for name in ("xout", "Fx", "Fu", "Lx", "Lu", "Lxx", "Luu"):
            np.testing.assert_allclose(getattr(a, name), getattr(b, name), atol=1e-9, err_msg=name)
        assert a.cost == pytest.approx(b.cost, rel=1e-12)


def test_fixed_base_derivatives_match_differences(krang_robot):
    """The same model held to differences of its calc and to Pinocchio's ABA and its derivatives,
    what Crocoddyl's free forward dynamics computes (runs whatever Crocoddyl's binary does)."""
    arm = krang_arm(krang_robot)
    ours, _ = fixed_base_pair(arm)
    rng = np.random.default_rng(9)
    x = np.concatenate([pin.randomConfiguration(arm), rng.standard_normal(arm.nv)])
    errors = check_against_differences(ours, x, rng.standard_normal(arm.nv))
    assert max(errors.values()) < 1e-6, errors
    data = ours.createData()
    tau = rng.standard_normal(arm.nv)
    ours.calc(data, x, tau)
    ours.calcDiff(data, x, tau)
    # what Crocoddyl's free forward dynamics computes, from Pinocchio (its own binary may disagree with pin's)
    q, v = x[: arm.nq], x[arm.nq :]
    reference = arm.createData()
    np.testing.assert_allclose(data.xout, pin.aba(arm, reference, q, v, tau), atol=1e-12)
    da_dq, da_dv, M_inv = pin.computeABADerivatives(arm, reference, q, v, tau)
    np.testing.assert_allclose(data.Fx, np.hstack((da_dq, da_dv)), atol=1e-9)
    np.testing.assert_allclose(data.Fu, np.triu(M_inv) + np.triu(M_inv, 1).T, atol=1e-9)


# -- bad input -------------------------------------------------------------------------------


def test_bad_input_is_named(krang_robot, krang_q0):
    with pytest.raises(InvalidTypeError, match="robot"):
        ocp.RollingDynamics("krang")
    with pytest.raises(InvalidTypeError, match="state"):
        ocp.DifferentialActionModelRolling(crocoddyl.StateVector(4))
    with pytest.raises(InvalidInputError, match="frame"):
        ocp.FrameTranslation(krang_robot.model, "no_such_frame", [0, 0, 0])
    with pytest.raises(InvalidInputError, match="target"):
        ocp.CenterOfMass([0.0, 1.0])
    with pytest.raises(InvalidInputError, match="model"):
        ocp.FixedBaseDynamics(krang_robot.model)


def test_a_step_the_wheels_cannot_follow_is_nan_for_crocoddyls_line_search():
    """Upkie (the general path): a displacement that leaves no wheel contact comes back NaN, and so does the cost.

    Crocoddyl's line search refuses a NaN trial and tries a shorter step; a Python exception raised
    inside its solve would end it (the short crouch's solve did, at its sixth iteration).
    """
    pytest.importorskip("upkie_description")
    from krang import upkie_scenarios
    from krang_dyn.errors import RollingContactError

    robot = upkie_scenarios.load()
    q0 = find_equilibrium(robot, upkie_scenarios.POSTURE).q
    dynamics = ocp.RollingDynamics(robot)
    state = ocp.RollingState(dynamics, q0)
    x0 = np.concatenate([q0, np.zeros(robot.n_speeds)])
    far = np.array([-0.199, 1.185, -1.077, -1.792, -0.382, -1.206, -1.637])  # (x, pitch, yaw, hips and knees)
    with pytest.raises(RollingContactError):
        dynamics.move(q0, far)  # the chart itself: no contact to put the wheels on
    dx = np.concatenate([far, np.zeros(robot.n_speeds)])
    assert np.isnan(state.integrate(x0, dx)).all()
    near = state.integrate(x0, 0.1 * dx)  # negative control: a tenth of it is on the ground
    assert np.isfinite(near).all()
    assert np.array_equal(near[: robot.model.nq], dynamics.move(q0, 0.1 * far))
    model = ocp.DifferentialActionModelRolling(state, terms=[ocp.state_regularization(state, x0, np.ones(state.ndx))])
    data = model.createData()
    model.calc(data, state.integrate(x0, dx), np.zeros(robot.n_torques))
    assert np.isnan(data.cost) and np.isnan(data.xout).all()
    model.calc(data, near, np.zeros(robot.n_torques))
    assert np.isfinite(data.cost)
