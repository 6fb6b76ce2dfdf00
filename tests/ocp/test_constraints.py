"""A knot's constraints (krang_dyn.ocp.constraints: ground margins, torque limits) and ``Problem.solve(solver="csqp")``.

References this code did not produce: central differences of the action model's constraint
values along the state's chart and the torques; the robot's own forward dynamics and ground
force map evaluated on the plan's knots afterwards (not the solver's copy of ``g``); and the
same problem solved by FDDP with the margins as penalties, which violates them; under a torque
limit, box-FDDP's plan.  Negative controls: a Jacobian without the force map's own change with
the state, the penalty plan, and the plans without the limit, which exceed it.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("crocoddyl")
pytest.importorskip("mim_solvers")

from krang_dyn import ocp  # noqa: E402
from krang_dyn.errors import InvalidInputError, InvalidTypeError  # noqa: E402
from krang_dyn.ocp.constraints import GroundConstraints  # noqa: E402
from tests.ocp.test_action import differences  # noqa: E402
from tests.ocp.test_problem import knot_defects  # noqa: E402

MIN_NORMAL = 780.0
"""[N]: at rest on the home pose the wheels carry 806 and 785 N; a 5 cm drive unloads one below this."""
MU = 0.1
"""The 5 cm drive's forward forces leave the pyramid of this cone (slope 0.071)."""
TOLERANCE = 1e-4
"""[N]: the constraint violation allowed on the CSQP plan (its KKT tolerance is 1e-4)."""
WHEEL_LIMIT = 15.0
"""[N m]: the 5 cm drive asks 21 N m of each wheel unlimited, 16 N m under the margins above."""
TORQUE_TOLERANCE = 1e-4
"""[N m]: the excess over the limit allowed on the CSQP plan (its KKT tolerance is 1e-4)."""


def constrained_model(robot, q0, constraints_type=GroundConstraints):
    dyn = ocp.RollingDynamics(robot)
    state = ocp.RollingState(dyn, q0)
    return ocp.DifferentialActionModelRolling(state, constraints=constraints_type(dyn, MIN_NORMAL, MU))


class _FrozenMap(GroundConstraints):
    """Negative control: the force map's own change with (q, u) dropped from the Jacobian."""

    def jacobians(self, data, q, u, tau):
        D_udot, D_tau, _ = self.dynamics.contact_force_map(q, u)
        return self.rows @ D_udot @ data.Fx, self.rows @ (D_udot @ data.Fu + D_tau)


def jacobian_errors(model, x, tau):
    """Largest relative errors of (Gx, Gu) against central differences of ``calc``'s ``g``."""
    state = model.rolling_state
    data = model.createData()

    def g(x_, tau_):
        model.calc(data, x_, tau_)
        return np.array(data.g)

    Gx_fd = differences(lambda x_: g(x_, tau), x, state.ndx, 1e-6, state.integrate)
    Gu_fd = differences(lambda t_: g(x, t_), tau, model.nu, 1e-4, lambda t_, e: t_ + e)
    model.calc(data, x, tau)
    model.calcDiff(data, x, tau)
    Gx, Gu = np.array(data.Gx), np.array(data.Gu)
    scale = max(np.abs(Gx_fd).max(), np.abs(Gu_fd).max())
    return np.abs(Gx - Gx_fd).max() / scale, np.abs(Gu - Gu_fd).max() / scale


def a_state(model, seed=3):
    rng = np.random.default_rng(seed)
    state = model.rolling_state
    n = state.n_speeds
    x = state.integrate(state.zero(), np.concatenate([0.2 * rng.standard_normal(n), 0.3 * rng.standard_normal(n)]))
    return x, 5.0 * rng.standard_normal(model.nu)


def test_constraint_jacobians_match_finite_differences(robot, q0):
    model = constrained_model(robot, q0)
    assert model.ng == 3 * robot.n_wheels + 2
    x, tau = a_state(model)
    errors = jacobian_errors(model, x, tau)
    assert max(errors) < 1e-5, errors
    # negative control: without the map's own change with the state the Jacobian is measurably off
    wrong = jacobian_errors(constrained_model(robot, q0, _FrozenMap), x, tau)
    assert wrong[0] > 1e-3, wrong


def test_constraint_values_are_the_ground_forces_rows(robot, q0):
    """``g`` is ``C f`` with ``f`` the robot's own ground forces of the knot's motion."""
    model = constrained_model(robot, q0)
    x, tau = a_state(model, seed=5)
    data = model.createData()
    model.calc(data, x, tau)
    q, u = x[: robot.model.nq], x[robot.model.nq :]
    udot = robot.forward_dynamics(q, u, tau)
    D_udot, D_tau, d = ocp.RollingDynamics(robot).contact_force_map(q, u)
    f = (D_udot @ udot + D_tau @ tau + d).reshape(-1, 3)
    slope = MU / np.sqrt(2)
    expected = np.concatenate(
        [f[:, 2], slope * f[:, 2] - f[:, 0], slope * f[:, 2] + f[:, 0]]
        + [[slope * f[:, 2].sum() - f[:, 1].sum(), slope * f[:, 2].sum() + f[:, 1].sum()]]
    )
    assert np.allclose(np.array(data.g), expected, rtol=1e-9, atol=1e-6)
    assert np.allclose(model.g_lb, [MIN_NORMAL] * robot.n_wheels + [0.0] * (2 * robot.n_wheels + 2))


def margins_on(robot, plan):
    """``C f - lower`` on every running knot, from the robot's own dynamics and force map, shape ``(N, ng)``."""
    dyn = ocp.RollingDynamics(robot)
    rows = GroundConstraints(dyn, MIN_NORMAL, MU)
    out = []
    for k in range(len(plan.tau)):
        q, u, tau = plan.q[k], plan.u[k], plan.tau[k]
        D_udot, D_tau, d = dyn.contact_force_map(q, u)
        out.append(rows.rows @ (D_udot @ robot.forward_dynamics(q, u, tau) + D_tau @ tau + d) - rows.lower)
    return np.array(out)


@pytest.fixture(scope="module")
def plans(robot, q0):
    """A 5 cm drive in 0.8 s (knots of 50 ms) under tight ground margins, by FDDP (penalties) and CSQP."""
    out = {}
    for solver in ("fddp", "csqp"):
        problem = ocp.Problem(robot, q0, horizon=0.8, dt=0.05)
        problem.drive_to(x=0.05, y=0.0, heading=0.0).ground_margins(MIN_NORMAL, MU)
        out[solver] = problem.solve(max_iterations=100, solver=solver)
    return out


def test_csqp_plan_holds_the_margins_the_penalty_plan_breaks(robot, plans):
    csqp, fddp = plans["csqp"], plans["fddp"]
    assert csqp.converged and fddp.converged
    held, broken = margins_on(robot, csqp), margins_on(robot, fddp)
    assert held.min() > -TOLERANCE, held.min()
    assert held.min() < TOLERANCE  # active: the constraint shapes the plan
    # the penalty plan leaves the pyramid by newtons (negative control of the check above)
    assert broken.min() < -5.0, broken.min()


def test_csqp_plan_obeys_the_dynamics_and_reaches_the_goal(robot, plans):
    plan = plans["csqp"]
    # CSQP moves the knots by its QP's steps along the chart, which cannot carry the base's
    # sideways offset: the knots keep a 10 um gap in y (FDDP's rollout keeps 1e-8).
    assert knot_defects(robot, plan, plan.tau) < 1e-4
    assert knot_defects(robot, plan, plan.tau + 1.0) > 1e-3  # negative control
    c = robot.coordinates(plan.q[-1])
    assert abs(c["x0"] - 0.05) < 2e-3 and abs(c["psi"]) < 1e-4


def wheel_limit(robot):
    """[N m]: :data:`WHEEL_LIMIT` on the two wheels, 100 N m (inactive) on the others."""
    limit = np.full(robot.n_torques, 100.0)
    limit[:2] = WHEEL_LIMIT
    return limit


def drive(robot, q0, solver, limit=None, ground=False):
    """The fixture's 5 cm drive, with the torque limit and the ground margins as asked."""
    problem = ocp.Problem(robot, q0, horizon=0.8, dt=0.05, torque_limit=limit)
    problem.drive_to(x=0.05, y=0.0, heading=0.0)
    if ground:
        problem.ground_margins(MIN_NORMAL, MU)
    return problem.solve(max_iterations=100, solver=solver)


def test_torque_limit_rows_are_the_torques(robot, q0):
    dyn = ocp.RollingDynamics(robot)
    limit = wheel_limit(robot)
    model = ocp.DifferentialActionModelRolling(ocp.RollingState(dyn, q0), constraints=ocp.TorqueLimits(dyn, limit))
    assert model.ng == robot.n_torques
    assert np.array_equal(model.g_lb, -limit) and np.array_equal(model.g_ub, limit)
    x, tau = a_state(model)
    data = model.createData()
    model.calc(data, x, tau)
    assert np.array_equal(np.array(data.g), tau)
    errors = jacobian_errors(model, x, tau)
    assert max(errors) < 1e-8, errors
    # stacked under the ground rows: the ground rows' Jacobians first, then the torques'
    both = ocp.ConstraintStack([GroundConstraints(dyn, MIN_NORMAL, MU), ocp.TorqueLimits(dyn, limit)])
    stacked = ocp.DifferentialActionModelRolling(ocp.RollingState(dyn, q0), constraints=both)
    assert stacked.ng == 3 * robot.n_wheels + 2 + robot.n_torques
    assert max(jacobian_errors(stacked, x, tau)) < 1e-5


def test_csqp_knots_carry_the_rows_and_the_terminal_none(robot, q0):
    """The running knots stack ground and torque rows; the terminal knot (no torques) has none."""
    problem = ocp.Problem(robot, q0, horizon=0.1, dt=0.05, torque_limit=wheel_limit(robot))
    shooting = problem.ground_margins(MIN_NORMAL, MU).shooting_problem("csqp")
    ng = 3 * robot.n_wheels + 2 + robot.n_torques
    assert [m.ng for m in shooting.runningModels] == [ng, ng]
    assert shooting.terminalModel.ng == 0 and shooting.terminalModel.ng_T == 0
    assert [m.ng for m in problem.shooting_problem("fddp").runningModels] == [0, 0]


def test_csqp_plan_holds_the_torque_limit_the_free_plan_breaks(robot, q0):
    limit = wheel_limit(robot)
    free = drive(robot, q0, "csqp")
    # negative control: unlimited, the 5 cm drive asks 21 N m of the wheels
    assert (np.abs(free.tau) - limit).max() > 5.0
    held = drive(robot, q0, "csqp", limit)
    assert held.converged
    excess = np.abs(held.tau) - limit
    assert excess.max() < TORQUE_TOLERANCE, excess.max()
    assert excess.max() > -TORQUE_TOLERANCE  # active
    # a peer: box-FDDP under the same box finds the same plan
    box = drive(robot, q0, "fddp", limit)
    assert np.abs(held.tau - box.tau).max() < 0.01  # 6e-4 N m measured
    assert abs(held.cost - box.cost) < 1e-4 * box.cost
    assert knot_defects(robot, held, held.tau) < 1e-4


def test_csqp_plan_holds_the_margins_and_the_torque_limit_together(robot, q0, plans):
    limit = wheel_limit(robot)
    # negative control: the margins alone ask more of the wheels than the limit
    assert (np.abs(plans["csqp"].tau) - limit).max() > 0.5
    plan = drive(robot, q0, "csqp", limit, ground=True)
    assert plan.converged
    excess = np.abs(plan.tau) - limit
    assert excess.max() < TORQUE_TOLERANCE, excess.max()
    assert excess.max() > -TORQUE_TOLERANCE  # active
    held = margins_on(robot, plan)
    assert held.min() > -TOLERANCE, held.min()
    c = robot.coordinates(plan.q[-1])
    assert abs(c["x0"] - 0.05) < 2e-3 and abs(c["psi"]) < 1e-4


def test_bad_solver_and_constraints_are_refused(robot, q0):
    problem = ocp.Problem(robot, q0, horizon=0.1, dt=0.05)
    with pytest.raises(InvalidInputError, match="solver"):
        problem.solve(solver="ipopt")
    dyn = ocp.RollingDynamics(robot)
    with pytest.raises(InvalidTypeError, match="constraints"):
        ocp.DifferentialActionModelRolling(ocp.RollingState(dyn, q0), constraints="normal")
    with pytest.raises(InvalidInputError, match="limit"):
        ocp.TorqueLimits(dyn, np.zeros(robot.n_torques))
    with pytest.raises(InvalidInputError, match="limit"):
        ocp.TorqueLimits(dyn, np.ones(3))
    with pytest.raises(InvalidInputError, match="parts"):
        ocp.ConstraintStack([])
    with pytest.raises(InvalidTypeError, match="parts"):
        ocp.ConstraintStack([ocp.TorqueLimits(dyn, wheel_limit(robot)), "normal"])


def test_csqp_plan_replays_on_the_plant(robot, plans):
    """The CSQP plan with its solver's gains (``SolverCSQP.K``) through ``simulate``: no event, and
    the plant ends where the plan does."""
    plan = plans["csqp"]
    result = plan.replay()
    assert result.ok, result.explain()
    end = robot.coordinates(result.q[-1])
    planned = robot.coordinates(plan.q[-1])
    assert abs(end["x0"] - planned["x0"]) < 2e-3 and abs(end["psi"] - planned["psi"]) < 1e-3
