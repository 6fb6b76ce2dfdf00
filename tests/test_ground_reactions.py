"""Ground reactions: rest, Pinocchio's multipliers, and the whole robot's momentum balance."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import krang
from krang_dyn.analysis.equilibrium import find_equilibrium
from krang_dyn.analysis.ground_reactions import ground_reactions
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
        np.testing.assert_allclose(reactions.multipliers, data.lambda_c, rtol=1e-8,
                                   atol=1e-9 * np.abs(data.lambda_c).max())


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
