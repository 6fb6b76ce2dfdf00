"""Planning with krang_dyn.ocp.Problem and replaying the plan on the plant.

References this code did not produce: the robot's own forward dynamics and integration (the plan's
knots must obey them, step by step), the simulator's run of the plan (judged with Pinocchio's
forward kinematics), and deliberately wrong torques or goals as negative controls.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("crocoddyl")

from krang_dyn import ocp  # noqa: E402
from krang_dyn.errors import InvalidInputError  # noqa: E402


@pytest.fixture(scope="module")
def short_plan(robot, q0):
    """A short drive: 5 cm in 0.8 s, knots of 50 ms."""
    problem = ocp.Problem(robot, q0, horizon=0.8, dt=0.05)
    problem.drive_to(x=0.05, y=0.0, heading=0.0)
    return problem.solve(max_iterations=60)


def rk4_step(robot, q, u, tau, dt):
    """One classical RK4 step of the rolling dynamics, by the robot's own forward dynamics and integrate."""
    f = lambda q_, u_: robot.forward_dynamics(q_, u_, tau)
    u1, a1 = u, f(q, u)
    q2, u2 = robot.integrate(q, u1, dt / 2), u + dt / 2 * a1
    a2 = f(q2, u2)
    q3, u3 = robot.integrate(q, u2, dt / 2), u + dt / 2 * a2
    a3 = f(q3, u3)
    q4, u4 = robot.integrate(q, u3, dt), u + dt * a3
    a4 = f(q4, u4)
    return robot.integrate(q, (u1 + 2 * u2 + 2 * u3 + u4) / 6, dt), u + dt / 6 * (a1 + 2 * a2 + 2 * a3 + a4)


def knot_defects(robot, plan, tau):
    """Largest gap between each knot and the RK4 step from the previous one (coordinates and speeds)."""
    gaps = []
    for k in range(len(tau)):
        q_next, u_next = rk4_step(robot, plan.q[k], plan.u[k], tau[k], plan.dt)
        coordinates = robot.coordinate_series(np.array([q_next, plan.q[k + 1]]))
        gaps.append(max(np.abs(coordinates[0] - coordinates[1]).max(), np.abs(u_next - plan.u[k + 1]).max()))
    return max(gaps)


def test_the_plan_obeys_the_robots_dynamics(robot, short_plan):
    plan = short_plan
    assert plan.converged
    assert plan.q.shape == (17, robot.model.nq) and plan.u.shape == (17, robot.n_speeds)
    assert plan.tau.shape == (16, robot.n_torques) and plan.gains.shape == (16, robot.n_torques, 2 * robot.n_speeds)
    assert np.allclose(plan.t, 0.05 * np.arange(17))
    assert knot_defects(robot, plan, plan.tau) < 1e-8
    # negative control: other torques do not give these knots
    assert knot_defects(robot, plan, plan.tau + 1.0) > 1e-4


def test_the_plan_reaches_its_goal_and_ends_at_rest(robot, q0, short_plan):
    c = robot.coordinates(short_plan.q[-1])
    assert abs(c["x0"] - 0.05) < 2e-3 and abs(c["y0"]) < 1e-4 and abs(c["psi"]) < 1e-4
    assert np.abs(short_plan.u[-1]).max() < 0.02


def end_error(plan, result):
    """Largest chart error between the plan's last knot and the plant's last sample."""
    return np.abs(
        plan.state.diff(np.concatenate([plan.q[-1], plan.u[-1]]), np.concatenate([result.q[-1], result.u[-1]]))
    ).max()


def test_the_replay_on_the_plant_reaches_the_goal(robot, short_plan):
    result = short_plan.replay(dt=1e-3)
    assert result.ok, result.explain()
    assert result.t[-1] == pytest.approx(short_plan.t[-1])
    x, y = result.coordinate("x0"), result.coordinate("y0")
    assert np.hypot(x[-1] - 0.05, y[-1]) < 0.02
    assert abs(result.coordinate("psi")[-1]) < 0.01
    assert end_error(short_plan, result) < 5e-3


def test_the_replay_without_feedback_strays(robot, short_plan):
    """Negative control: the feedforward alone (gains zeroed) leaves the plan."""
    from dataclasses import replace

    result = replace(short_plan, gains=0 * short_plan.gains).replay(dt=1e-3, stop_on=())
    assert end_error(short_plan, result) > 2e-2


def test_a_reach_goal_at_a_time_is_a_running_knot(robot, q0):
    problem = ocp.Problem(robot, q0, horizon=0.4, dt=0.05)
    problem.reach("left", [0.5, 0.3, 0.9], at=0.2)
    problem.base_height(0.0)
    shooting = problem.shooting_problem()
    assert shooting.T == 8
    differential = [m.differential for m in shooting.runningModels]
    with_goal = [i for i, d in enumerate(differential) if any(isinstance(t, ocp.FrameTranslation) for t in d.terms)]
    assert with_goal == [4]
    assert any(isinstance(t, ocp.FrameTranslation) for t in shooting.terminalModel.differential.terms)


def test_bad_input_is_named(robot, q0):
    with pytest.raises(InvalidInputError, match="dt"):
        ocp.Problem(robot, q0, horizon=1.0, dt=0.3)
    with pytest.raises(InvalidInputError, match="weights"):
        ocp.Problem(robot, q0, weights={"no_such": 1.0})
    with pytest.raises(InvalidInputError, match="torque_limit"):
        ocp.Problem(robot, q0, torque_limit=0.0)
    with pytest.raises(InvalidInputError, match="horizon"):
        ocp.Problem(robot, q0, horizon=-1.0)
    problem = ocp.Problem(robot, q0, horizon=1.0, dt=0.1)
    with pytest.raises(InvalidInputError, match="at"):
        problem.reach("left", [0.5, 0.3, 0.9], at=2.0)
    with pytest.raises(InvalidInputError, match="drive_to"):
        problem.drive_to()
    with pytest.raises(InvalidInputError, match="max_iterations"):
        problem.solve(max_iterations=0)
    with pytest.raises(InvalidInputError, match="q0"):
        ocp.Problem(robot, np.zeros(3))


# -- the scenarios (minutes: slow) -------------------------------------------------------------


@pytest.mark.slow
@pytest.mark.parametrize("name", ["drive", "reach", "upkie-crouch"])  # minutes each (Upkie's: some 30 s here, 80 knots)
def test_scenario_meets_its_goals_on_the_plant(name):
    from krang import plan_scenarios

    if name == "upkie-crouch":
        pytest.importorskip("upkie_description")
    outcome = plan_scenarios.RUNNERS[name](False)
    assert outcome.passed, outcome.verdict
