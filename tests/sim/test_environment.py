"""Environment elements in the simulator (a wall) and a payload held by a hand."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import krang
from krang_dyn.sim.environment import Wall
from krang_dyn.errors import InvalidInputError
from krang_dyn.sim.simulate import simulate


def _hand(robot, q, frame="right_ee"):
    return robot.frame_placement(q, frame).translation


def test_wall_is_a_spring_damper_that_only_pushes(robot):
    q = robot.configuration(krang.POSES["home"])
    u = np.zeros(robot.n_speeds)
    hand = _hand(robot, q)
    normal = np.array([-1.0, 0.0, 0.0])
    inside = Wall(hand + 0.01 * normal, 2 * normal, stiffness=1000.0, damping=50.0, frames=["right_ee"])
    wrench = inside.wrenches(robot, 0.0, q, u)["right_ee"]
    np.testing.assert_allclose(wrench, [-10.0, 0, 0, 0, 0, 0], atol=1e-9)  # k d along the unit normal
    outside = Wall(hand - 0.01 * normal, normal, stiffness=1000.0, damping=50.0, frames=["right_ee"])
    assert outside.wrenches(robot, 0.0, q, u) == {}
    # Moving out of the wall fast enough, the damper would pull: the wall gives nothing instead.
    u_out = np.zeros(robot.n_speeds)
    u_out[0] = -1.0  # the base, and the hand with it, moves back (out of a wall in front)
    assert inside.wrenches(robot, 0.0, q, u_out) == {}


def test_a_frictionless_undamped_wall_conserves_energy_and_is_recorded(robot):
    """The robot, unpowered, rolls at 0.5 m/s into a wall 1 cm in front of its torso: the
    wall's work is external work, so E - E0 = W_external to integration accuracy."""
    from krang_dyn.analysis.equilibrium import find_equilibrium

    q0 = find_equilibrium(robot, krang.POSES["home"]).q
    u0 = np.zeros(robot.n_speeds)
    u0[0] = 0.5
    torso = robot.frame_placement(q0, "torso").translation
    wall = Wall(torso + [0.01, 0, 0], [-1.0, 0.0, 0.0], stiffness=2e4, damping=0.0, frames=["torso"])
    result = simulate(robot, q0, u0, duration=0.3, dt=5e-4, environment=[wall], progress=False)
    force = result.environment_wrenches["torso"]
    assert force.shape == (len(result.t), 6) and force[:, 0].min() < -50.0
    assert np.abs(result.work_external).max() > 1.0
    assert np.abs(result.energy_balance_error).max() < 1e-4 * np.abs(result.work_external).max() + 1e-6
    np.testing.assert_allclose(result.external_force[:, 0], force[:, 0], atol=1e-9)


def test_environment_element_without_wrenches_is_rejected(robot):
    with pytest.raises(TypeError):
        simulate(robot, robot.configuration(), duration=0.01, environment=[object()], progress=False)


def test_wall_bad_input(robot):
    with pytest.raises(InvalidInputError) as error:
        Wall([0, 0, 0], [0, 0, 0], 1000.0, 1.0)
    assert error.value.argument == "normal"
    with pytest.raises(InvalidInputError) as error:
        Wall([0, 0, 0], [1, 0, 0], 1000.0, -1.0)
    assert error.value.argument == "damping"


def test_payload_adds_its_mass_where_the_hand_holds_it(robot):
    q = robot.configuration(krang.POSES["home"])
    com_in_hand = np.array([0.0, 0.0, 0.05])
    loaded = robot.with_payload("left_ee", 5.0, com=com_in_hand, inertia=np.diag([0.01, 0.02, 0.03]))
    mass = sum(inertia.mass for inertia in robot.model.inertias)
    assert sum(inertia.mass for inertia in loaded.model.inertias) == pytest.approx(mass + 5.0)
    point = robot.frame_placement(q, "left_ee").act(com_in_hand)
    expected = (mass * robot.center_of_mass(q) + 5.0 * point) / (mass + 5.0)
    np.testing.assert_allclose(loaded.center_of_mass(q), expected, atol=1e-12)
    # The reduced terms come from the rebuilt speed model: its mass matrix is the full model's projection.
    data = loaded.model.createData()
    M = pin.crba(loaded.model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    np.testing.assert_allclose(
        loaded.mass_matrix(q),
        loaded.speed_map(loaded.configuration()).T @ M @ loaded.speed_map(loaded.configuration()),
        atol=1e-9,
    )
    assert not np.allclose(loaded.mass_matrix(q), robot.mass_matrix(q))
    # The original robot is untouched.
    assert sum(inertia.mass for inertia in robot.model.inertias) == pytest.approx(mass)


def test_payload_bad_input(robot):
    for inertia in (
        -np.eye(3),
        np.diag([0.0, 0.0, 1.0]),
        np.diag([0.01, 0.01, 0.03]),  # off the triangle
        np.array([[1.0, 0.5, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]),
        np.full((3, 3), np.nan),
    ):
        with pytest.raises(InvalidInputError) as error:
            robot.with_payload("left_ee", 1.0, inertia=inertia)
        assert error.value.argument == "inertia"
    robot.with_payload("left_ee", 1.0, inertia=np.diag([0.01, 0.01, 0.02]))  # a thin disc: at the edge, taken
    with pytest.raises(InvalidInputError) as error:
        robot.with_payload("left_ee", 0.0)
    assert error.value.argument == "mass"
    with pytest.raises(InvalidInputError) as error:
        robot.with_payload("nowhere", 1.0)
    assert error.value.argument == "frame"
