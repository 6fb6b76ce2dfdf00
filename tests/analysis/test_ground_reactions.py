"""Ground reactions: rest, Pinocchio's multipliers, and the whole robot's momentum balance."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import krang
from krang_dyn.analysis.equilibrium import find_equilibrium
from krang_dyn.analysis.ground_reactions import ContactForces, contact_force_map, ground_reactions
from tests.conftest import random_state


def _weight(robot) -> float:
    return sum(inertia.mass for inertia in robot.model.inertias) * -robot.model.gravity.linear[2]


@pytest.mark.parametrize("pose", sorted(krang.POSES))
def test_at_rest_normals_carry_the_weight_and_tangential_vanish(robot, pose):
    equilibrium = find_equilibrium(robot, krang.POSES[pose])
    u = np.zeros(robot.n_speeds)
    udot = robot.forward_dynamics(equilibrium.q, u, equilibrium.torques)
    reactions = ground_reactions(robot, equilibrium.q, u, udot, equilibrium.torques)
    weight = _weight(robot)
    assert abs(reactions.normal.sum() - weight) <= 1e-9 * weight
    assert np.abs(reactions.multipliers).max() <= 1e-9 * weight
    assert not reactions.lift_off.any() and not reactions.slip.any()


def test_multipliers_are_pinocchios_constraint_forces(robot):
    rng = np.random.default_rng(7)
    for _ in range(3):
        q, u = random_state(robot, rng)
        tau = 20 * rng.standard_normal(robot.n_torques)
        model, data = robot.model, robot.model.createData()
        v = robot.velocity(q, u)
        pin.crba(model, data, q)
        pin.nonLinearEffects(model, data, q, v)
        pin.forwardDynamics(model, data, robot.full_input_matrix @ tau, robot.base.constraint_jacobian, np.zeros(3))
        udot = robot.forward_dynamics(q, u, tau)
        reactions = ground_reactions(robot, q, u, udot, tau)
        np.testing.assert_allclose(
            reactions.multipliers, data.lambda_c, rtol=1e-8, atol=1e-9 * np.abs(data.lambda_c).max()
        )


@pytest.mark.parametrize("push", [False, True])
def test_accelerating_reactions_match_momentum_balance(robot, push):
    """Sum of ground, gravity and push forces = m a_com; their moments about the CoM = dk_G/dt."""
    rng = np.random.default_rng(11 + push)
    model, data = robot.model, robot.model.createData()
    for _ in range(3):
        q, u = random_state(robot, rng, speed=0.5)
        tau = 30 * rng.standard_normal(robot.n_torques)
        wrenches = {"torso": np.concatenate((rng.normal(0, 40, 3), rng.normal(0, 5, 3)))} if push else None
        udot = robot.forward_dynamics(q, u, tau, wrenches)
        r = ground_reactions(robot, q, u, udot, tau, wrenches)
        v, a = robot.velocity(q, u), robot.speed_map(robot.configuration()) @ udot
        mass = sum(inertia.mass for inertia in model.inertias)
        com = pin.centerOfMass(model, data, q, v, a)
        com_acc = data.acom[0].copy()
        psi = np.arctan2(q[3], q[2])
        e_x, e_y = np.array([np.cos(psi), np.sin(psi), 0]), np.array([-np.sin(psi), np.cos(psi), 0])
        forces = [r.longitudinal[i] * e_x + r.lateral[i] * e_y + r.normal[i] * np.array([0, 0, 1]) for i in range(2)]
        total = sum(forces) + mass * model.gravity.linear
        moment = sum(np.cross(r.contact_points[i] - com, forces[i]) for i in range(2))
        if push:
            pin.framesForwardKinematics(model, data, q)
            point = data.oMf[model.getFrameId("torso")].translation
            total = total + wrenches["torso"][:3]
            moment = moment + np.cross(point - com, wrenches["torso"][:3]) + wrenches["torso"][3:]
        scale = mass * 9.81
        np.testing.assert_allclose(total, mass * com_acc, rtol=0, atol=1e-9 * scale)
        pin.computeCentroidalMomentumTimeVariation(model, data, q, v, a)
        # Pitch and yaw rows are not used to compute the normals: independent checks.
        np.testing.assert_allclose(moment, data.dhg.angular, rtol=0, atol=1e-9 * scale)
        ratio = r.lateral / r.normal
        assert abs(ratio[0] - ratio[1]) <= 1e-12 * max(1.0, np.abs(ratio).max())


def test_lift_off_and_slip_flags(robot):
    equilibrium = find_equilibrium(robot, krang.POSES["home"])
    q, u = equilibrium.q, np.zeros(robot.n_speeds)
    lift = {"torso": np.array([0.0, 0.0, 2.0 * _weight(robot), 0.0, 0.0, 0.0])}
    udot = robot.forward_dynamics(q, u, equilibrium.torques, lift)
    r = ground_reactions(robot, q, u, udot, equilibrium.torques, lift)
    assert r.lift_off.all() and r.slip.all() and np.isinf(r.friction_ratio).all()
    tau = equilibrium.torques.copy()
    tau[:2] = 40.0
    udot = robot.forward_dynamics(q, u, tau)
    r = ground_reactions(robot, q, u, udot, tau, mu=1e-3)
    assert not r.lift_off.any() and r.slip.all()
    assert not ground_reactions(robot, q, u, udot, tau, mu=5.0).slip.any()


def test_bad_input(robot):
    q = robot.configuration({})
    z = np.zeros(robot.n_speeds)
    with pytest.raises(ValueError, match="mu"):
        ground_reactions(robot, q, z, z, np.zeros(robot.n_torques), mu=-1)
    with pytest.raises(ValueError, match="wrenches"):
        ground_reactions(robot, q, z, z, np.zeros(robot.n_torques), {"nose": np.zeros(6)})
    with pytest.raises(ValueError, match="udot"):
        ground_reactions(robot, q, z, z[:3], np.zeros(robot.n_torques))


# -- the affine map of (udot, tau) -------------------------------------------------------


def _rows(forces):
    """(normal (2,), longitudinal (2,), lateral total) of the map's (6,) rows."""
    wheels = forces.reshape(2, 3)
    return wheels[:, 2], wheels[:, 0], wheels[:, 1].sum()


def _torso_push(rng):
    return {"torso": np.concatenate((rng.normal(0, 40, 3), rng.normal(0, 5, 3)))}


@pytest.mark.parametrize("evaluation", [None, "rolling-contacts"])
@pytest.mark.parametrize("push", [False, True])
def test_the_force_map_is_the_rnea_pass_of_the_dynamics(robot, push, evaluation):
    """Where udot is the forward dynamics' answer under tau: the map's rows are ContactForces's
    (Pinocchio's RNEA root force, split onto the wheels), on Krang's fast path and on the general
    evaluator of the same model."""
    model_robot = robot if evaluation is None else krang.load(evaluation)
    rng = np.random.default_rng(21 + push)
    scale = _weight(robot)
    for _ in range(4):
        q, u = random_state(robot, rng)
        tau = 30 * rng.standard_normal(robot.n_torques)
        wrenches = _torso_push(rng) if push else None
        udot = robot.forward_dynamics(q, u, tau, wrenches)
        D_udot, D_tau, d = contact_force_map(model_robot, q, u, wrenches)
        assert D_udot.shape == (6, robot.n_speeds) and D_tau.shape == (6, robot.n_torques) and d.shape == (6,)
        normal, longitudinal, lateral = _rows(D_udot @ udot + D_tau @ tau + d)
        n_l, n_r, f_l, f_r, lateral_total = ContactForces(robot)(q, u, udot, robot.frame_wrenches(wrenches))
        np.testing.assert_allclose(normal, [n_l, n_r], rtol=0, atol=1e-9 * scale)
        np.testing.assert_allclose(longitudinal, [f_l, f_r], rtol=0, atol=1e-9 * scale)
        assert abs(lateral - lateral_total) <= 1e-9 * scale


@pytest.mark.parametrize("push", [False, True])
def test_the_force_map_gives_the_ground_reactions_of_the_dynamics(robot, push):
    """Where udot is the forward dynamics' answer under tau: ground_reactions, the lateral force split equally."""
    rng = np.random.default_rng(31 + push)
    scale = _weight(robot)
    for _ in range(4):
        q, u = random_state(robot, rng, speed=0.5)
        tau = 30 * rng.standard_normal(robot.n_torques)
        wrenches = _torso_push(rng) if push else None
        udot = robot.forward_dynamics(q, u, tau, wrenches)
        reactions = ground_reactions(robot, q, u, udot, tau, wrenches)
        D_udot, D_tau, d = contact_force_map(robot, q, u, wrenches)
        forces = D_udot @ udot + D_tau @ tau + d
        normal, longitudinal, lateral = _rows(forces)
        np.testing.assert_allclose(normal, reactions.normal, rtol=0, atol=1e-9 * scale)
        np.testing.assert_allclose(longitudinal, reactions.longitudinal, rtol=0, atol=1e-9 * scale)
        assert abs(lateral - reactions.lateral_total) <= 1e-9 * scale
        assert forces[1] == pytest.approx(forces[4], rel=1e-12, abs=1e-12 * scale)  # an equal split


def test_the_force_map_is_the_derivative_of_the_reactions(robot):
    """Central differences of the reactions (ContactForces) of the dynamics' answer in tau:
    D_udot A^-1 B + D_tau."""
    rng = np.random.default_rng(41)
    q, u = random_state(robot, rng, speed=0.5)
    wrenches = _torso_push(rng)
    tau = 30 * rng.standard_normal(robot.n_torques)
    D_udot, D_tau, _ = contact_force_map(robot, q, u, wrenches)
    forces = ContactForces(robot)
    external = robot.frame_wrenches(wrenches)

    def map_five(matrix):  # (N_L, N_R, F_L, F_R, lateral total): ContactForces's order
        return np.vstack((matrix[2], matrix[5], matrix[0], matrix[3], matrix[1] + matrix[4]))

    def reactions(tau_):
        return np.array(forces(q, u, robot.forward_dynamics(q, u, tau_, wrenches), external))

    h = 1e-2
    by_tau = np.column_stack(
        [(reactions(tau + h * e) - reactions(tau - h * e)) / (2 * h) for e in np.eye(robot.n_torques)]
    )
    predicted = map_five(D_udot @ np.linalg.solve(robot.mass_matrix(q), robot.input_matrix(q)) + D_tau)
    np.testing.assert_allclose(predicted, by_tau, rtol=1e-6, atol=1e-6 * np.abs(by_tau).max())


def test_the_force_map_comparison_fails_on_a_wrong_model(robot):
    """Negative controls: the map that leaves out the push, or of the robot with a 5 kg payload
    in its hand, does not give the reactions."""
    rng = np.random.default_rng(51)
    q, u = random_state(robot, rng, speed=0.5)
    tau, wrenches = 30 * rng.standard_normal(robot.n_torques), _torso_push(rng)
    udot = robot.forward_dynamics(q, u, tau, wrenches)
    reactions = ground_reactions(robot, q, u, udot, tau, wrenches)
    tolerance = 1e-9 * _weight(robot)
    for model_robot, model_wrenches in ((robot, None), (robot.with_payload("left_ee", 5.0), wrenches)):
        D_udot, D_tau, d = contact_force_map(model_robot, q, u, model_wrenches)
        normal, _, _ = _rows(D_udot @ udot + D_tau @ tau + d)
        assert np.abs(normal - reactions.normal).max() > 1e3 * tolerance


def test_the_force_map_names_bad_input(robot):
    q, z = robot.configuration({}), np.zeros(robot.n_speeds)
    with pytest.raises(ValueError, match="u"):
        contact_force_map(robot, q, z[:3])
    with pytest.raises(ValueError, match="wrenches"):
        contact_force_map(robot, q, z, {"nose": np.zeros(6)})
    with pytest.raises(ValueError, match="q"):
        contact_force_map(robot, q[:-1], z)


def test_the_contact_condition_rows():
    """The pyramid's rows hold (>= 0) for forces inside it and fail for each one pushed out: a
    wheel's forward force past mu/sqrt(2) of its load, the lateral total past that of the total load;
    the normal rows pick the loads."""
    from krang_dyn.analysis.ground_reactions import friction_pyramid, normal_rows

    mu, slope = 0.8, 0.8 / np.sqrt(2.0)
    pyramid = friction_pyramid(mu, 3)
    assert pyramid.shape == (8, 9)
    forces = np.array([[0.5 * slope * 100, 10.0, 100.0], [-0.9 * slope * 50, -30.0, 50.0], [0.0, 5.0, 20.0]])
    assert (pyramid @ forces.ravel() >= 0).all()
    np.testing.assert_array_equal(forces.ravel()[normal_rows(3)], [100.0, 50.0, 20.0])
    for wheel, column, value in (
        (0, 0, 1.01 * slope * 100),
        (1, 0, -1.01 * slope * 50),
        (0, 1, 1.01 * slope * 170 + 25.0),
    ):
        out = forces.copy()
        out[wheel, column] = value
        assert (pyramid @ out.ravel() < 0).any(), (wheel, column)
    with pytest.raises(ValueError, match="mu"):
        friction_pyramid(0.0, 2)
