"""The whole-body tick's terms (krang_dyn.control.wbc.state) against a plain reference assembly.

The reference is written out here from the robots' public terms (``A``, ``C u + Q``, ``B(q)``,
``S(q)``), the per-wheel contact code (``rim_contacts``, ``contact_rates``: not the vectorised
contacts the cores use) and, for the ground forces, the least-norm solve of the force
equations by a pseudo-inverse at every call: the straightforward assembly the fast paths
(the cores' caches on ``q``, the constant solve of a rigidly hung axle, Pinocchio's KKT on the
general path) must reproduce, to 1e-12 of each term's size.  A negative control shows the
comparison fails when a term is wrong.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
import scipy.linalg

import krang
from krang_dyn.control.wbc.controller import WholeBodyController
from krang_dyn.control.wbc.state import RANK_TOLERANCE
from krang_dyn.model.contacts import contact_rates, cross, rim_contacts, skew
from krang_dyn.model.ground_forces import DETERMINED
from tests.third_party import UPKIE_CROUCH, load_upkie

TOLERANCE = 1e-12


def reference_force_map(robot, q, u):
    """``(D_udot, D_tau, d)``: the ground forces' affine map, assembled plainly (see the module)."""
    model = robot.model
    data = model.createData()
    nv, S = model.nv, robot.speed_map(q)
    wheels = robot.core.wheels if hasattr(robot.core, "wheels") else robot.core.rims
    contacts = rim_contacts(model, data, wheels, q)
    kin = contact_rates(model, data, wheels, contacts, q, S @ u)
    G = np.vstack([c.rows for c in contacts])
    # Sdot u from d/dt (G_R S) = 0 on the kept rows (zero for a constant S)
    S_dot_u = np.zeros(nv)
    if hasattr(robot.core, "kept_rows"):
        kept, dependent = robot.core.kept_rows, robot.core.dependent_velocity
        S_dot_u[dependent] = -np.linalg.solve(G[np.ix_(kept, dependent)], (kin.jacobian_rate @ S @ u)[kept])
    com = pin.centerOfMass(model, data, q, False).copy()
    mass = float(data.mass[0])
    W = np.zeros((6, 3 * len(contacts)))
    for k, c in enumerate(contacts):
        axes = c.frame.T
        W[:3, 3 * k : 3 * k + 3] = axes
        W[3:, 3 * k : 3 * k + 3] = np.column_stack([cross(c.point - com, axes[:, i]) for i in range(3)])
    if model.joints[1].nv == 3:
        root = data.oMi[1]
        R, o = root.rotation, root.translation
        to_root = np.zeros((6, 6))
        to_root[:3, :3], to_root[3:, :3], to_root[3:, 3:] = R.T, R.T @ skew(com - o), R.T
        rows = to_root[[2, 3]]
    else:
        rows = np.zeros((0, 6))
    solve = np.linalg.pinv(np.vstack((G.T, rows @ W)), rcond=DETERMINED)
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    centroidal = pin.computeCentroidalMap(model, data, q)
    v = S @ u
    h = pin.rnea(model, data, q, v, S_dot_u)
    hdot = pin.computeCentroidalMomentumTimeVariation(model, data, q, v, S_dot_u)
    rates = np.concatenate((hdot.linear, hdot.angular))
    rates[:3] -= mass * model.gravity.linear
    d = solve @ np.concatenate((h, rows @ rates))
    D_udot = solve @ (np.vstack((M, rows @ centroidal)) @ S)
    D_tau = -solve[:, :nv] @ robot.full_input_matrix
    return D_udot, D_tau, d, G, kin.drift, S_dot_u


def reference_tick(robot, q, u):
    """The tick's ``(T, t0, equality_matrix, equality_vector, F, f)`` without external wrenches."""
    A, bias, B = robot.mass_matrix(q), robot.nonlinear_effects(q, u), robot.input_matrix(q)
    D_udot, D_tau, d, G, drift, S_dot_u = reference_force_map(robot, q, u)
    n_speeds, n_torques = robot.n_speeds, robot.n_torques
    aside = getattr(robot.core, "set_aside_rows", np.zeros(0, dtype=int))
    E = G[aside] @ robot.speed_map(q)
    e = G[aside] @ S_dot_u + drift[aside]
    directions = None
    if len(E):
        left, sigma, right = np.linalg.svd(E, full_matrices=False)
        active = sigma > robot.core.rank_tolerance
        if active.any():
            directions, target = right[active], -(left[:, active].T @ e) / sigma[active]
    if directions is None:
        pseudo_inverse, unactuated = np.linalg.pinv(B), scipy.linalg.null_space(B.T).T
    else:
        extended = np.hstack((B, directions.T))
        left, sigma, right = np.linalg.svd(extended, full_matrices=True)
        rank = int((sigma > RANK_TOLERANCE * sigma[0]).sum())
        pseudo_inverse = (right[:rank, :n_torques].T / sigma[:rank]) @ left[:, :rank].T
        unactuated = left[:, rank:].T
    T, t0 = pseudo_inverse @ A, pseudo_inverse @ bias
    n_equalities = n_speeds - n_torques + len(E)
    equality_matrix, equality_vector = np.zeros((n_equalities, n_speeds)), np.zeros(n_equalities)
    k = len(unactuated)
    equality_matrix[:k], equality_vector[:k] = unactuated @ A, -unactuated @ bias
    if directions is not None:
        equality_matrix[k : k + len(directions)], equality_vector[k : k + len(directions)] = directions, target
    return T, t0, equality_matrix, equality_vector, D_udot + D_tau @ T, d + D_tau @ t0


def _worst(state, reference):
    ours = (
        state.torque_matrix,
        state.torque_offset,
        state.equality_matrix,
        state.equality_vector,
        state.force_matrix,
        state.force_offset,
    )
    return max(float(np.abs(a - b).max() / max(1.0, np.abs(b).max())) for a, b in zip(ours, reference, strict=True))


def _ticks(robot, controller, q, u, count=3, seed=0):
    """``count`` states near ``(q, u)`` (the robot put on the ground, admissible speeds)."""
    rng = np.random.default_rng(seed)
    for _ in range(count):
        q1 = robot.on_ground(
            pin.integrate(robot.model, q, robot.speed_map(q) @ (0.05 * rng.standard_normal(robot.n_speeds)))
        )
        yield q1, robot.admissible_speeds(q1, u + 0.2 * rng.standard_normal(robot.n_speeds))


@pytest.fixture(scope="module")
def upkie():
    return load_upkie()


def test_krang_tick_terms_are_the_plain_assembly(robot):
    controller = WholeBodyController(robot, posture=krang.POSES["home"])
    q0 = controller.equilibrium.q
    for q, u in _ticks(robot, controller, q0, np.zeros(robot.n_speeds)):
        controller(0.0, q, u)
        assert _worst(controller._state, reference_tick(robot, q, u)) < TOLERANCE


def test_upkie_tick_terms_are_the_plain_assembly(upkie):
    controller = WholeBodyController(upkie, posture=UPKIE_CROUCH, period=5e-3)
    q0 = controller.equilibrium.q
    bent = upkie.on_ground(upkie.configuration({**upkie.coordinates(q0), "left_knee": -1.0, "left_hip": 0.5}))
    for start in (q0, bent):
        for q, u in _ticks(upkie, controller, start, np.array([0.3, 0.2, 0.0, 0.3, -0.5, -0.3, 0.5])):
            controller(0.0, q, u)
            assert _worst(controller._state, reference_tick(upkie, q, u)) < TOLERANCE


def test_a_wrong_term_fails_the_comparison(upkie):
    """Negative control: the reference at a slightly different state is far from the tick's terms."""
    controller = WholeBodyController(upkie, posture=UPKIE_CROUCH, period=5e-3)
    q, u = next(_ticks(upkie, controller, controller.equilibrium.q, np.full(upkie.n_speeds, 0.2)))
    controller(0.0, q, u)
    moved = upkie.on_ground(pin.integrate(upkie.model, q, upkie.speed_map(q) @ np.full(upkie.n_speeds, 1e-4)))
    assert _worst(controller._state, reference_tick(upkie, moved, u)) > 1e-6
