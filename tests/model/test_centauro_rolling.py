"""Centauro (example-robot-data) on four wheels with krang_dyn.model.rolling_contacts."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from tests import third_party
from tests.rolling_reference import world_contact_terms

RIMS = {f"j_wheel_{k}": (f"wheel_{k}", 0.124) for k in range(1, 5)}  # collision cylinders of centauro.urdf
GRAVITY = 9.81


@pytest.fixture(scope="module")
def cart():
    return third_party.load_centauro(lock_legs=True)


@pytest.fixture(scope="module")
def legged():
    return third_party.load_centauro(lock_legs=False)


def axle_inertias(robot):
    """Each wheel body's inertia about its own axle [kg m^2]."""
    values = []
    for wheel in robot.base.wheels:
        inertia = robot.model.inertias[wheel.joint_id]
        lever = inertia.lever - wheel.axis * (inertia.lever @ wheel.axis)
        values.append(wheel.axis @ inertia.inertia @ wheel.axis + inertia.mass * lever @ lever)
    return np.array(values)


def test_rigid_cart_has_one_speed_and_the_closed_form_inertia(cart):
    assert cart.speed_names == ("x",)
    q = cart.reference_configuration
    mass = pin.computeTotalMass(cart.model)
    radius = cart.base.wheels[0].radius
    assert cart.mass_matrix(q)[0, 0] == pytest.approx(mass + axle_inertias(cart).sum() / radius**2, rel=1e-12)
    forces = cart.contact_forces(q, np.zeros(1), np.zeros(cart.n_torques)).reshape(4, 3)
    # four wheels on flat ground: only the total normal force is determined; it carries the weight
    assert forces[:, 2].sum() == pytest.approx(mass * GRAVITY, rel=1e-9)
    assert np.abs(forces[:, :2]).max() < 1e-9


def test_free_legs_forward_dynamics_match_pinocchio_kkt(legged):
    rng = np.random.default_rng(7)
    model, data = legged.model, legged.model.createData()
    home = {
        name: third_party.CENTAURO_HOME[name] for name in legged.coordinate_names if name in third_party.CENTAURO_HOME
    }
    standing = legged.coordinates(legged.reference_configuration)
    for _ in range(10):
        coordinates = {name: value + rng.uniform(-0.1, 0.1) for name, value in home.items()}
        coordinates["z"] = standing["z"]
        coordinates["yaw"] = rng.uniform(-np.pi, np.pi)
        q = legged.on_ground(legged.configuration(coordinates))
        u = legged.admissible_speeds(q, 0.3 * rng.standard_normal(legged.n_speeds))
        tau = rng.uniform(-5, 5, legged.n_torques)
        v = legged.velocity(q, u)
        G_w, gamma_w, points = world_contact_terms(legged, q, v, RIMS)
        assert np.abs(points[:, 2]).max() < 1e-11
        assert np.abs(G_w @ v).max() < 1e-11
        vdot = pin.forwardDynamics(model, data, q, v, legged.full_input_matrix @ tau, G_w, gamma_w, 0.0)
        udot = legged.forward_dynamics(q, u, tau)
        assert np.abs(udot - vdot[legged.speed_velocity_indices]).max() < 1e-9 * max(1.0, np.abs(vdot).max())


def test_on_ground_finds_the_least_change_for_free_legged_stances(legged):
    """Random free-legged stances (each leg joint up to 0.3 rad off home): on_ground puts every wheel
    on the ground within the joint limits, by a change no larger than an independent constrained
    least-squares solution (scipy's SLSQP on the same entries) finds."""
    import pinocchio as pin
    import scipy.optimize

    rng = np.random.default_rng(11)
    model = legged.model
    movable = [
        int(i)
        for i in legged.core.dependent_velocity
        if i not in {model.joints[w.joint_id].idx_v for w in legged.base.wheels}
    ]
    for _ in range(6):
        coordinates = {
            name: third_party.CENTAURO_HOME[name] + rng.uniform(-0.3, 0.3)
            for name in legged.speed_names
            if name in third_party.CENTAURO_HOME
        }
        q = legged.configuration(coordinates)
        grounded = legged.on_ground(q)
        assert np.abs(legged.contact_heights(grounded)).max() < 1e-10
        inside = (grounded >= model.lowerPositionLimit - 1e-12) | ~np.isfinite(model.lowerPositionLimit)
        assert inside.all()
        ours = np.linalg.norm(pin.difference(model, q, grounded))

        def heights(x):
            step = np.zeros(model.nv)
            step[movable] = x
            return legged.contact_heights(pin.integrate(model, q, step))

        reference = scipy.optimize.minimize(
            lambda x: x @ x,
            np.zeros(len(movable)),
            method="SLSQP",
            constraints={"type": "eq", "fun": heights},
            options={"ftol": 1e-14, "maxiter": 200},
        )
        if reference.success:
            assert ours <= np.linalg.norm(reference.x) * 1.05 + 1e-9
