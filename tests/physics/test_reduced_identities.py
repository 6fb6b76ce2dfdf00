"""Physics identities of the reduced model A udot + C u + Q = B tau + J^T f."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import krang
from tests.conftest import random_state


def energy(robot, q, u) -> float:
    """Kinetic energy from Pinocchio's full-model velocity, plus potential energy."""
    data = robot.model.createData()
    kinetic = pin.computeKineticEnergy(robot.model, data, q, robot.velocity(q, u))
    return kinetic + pin.computePotentialEnergy(robot.model, data, q)


def rk4_step(robot, forward, q, u, tau, dt):
    """One classical RK4 step for (q, u); each stage's position moves with the previous stage's speeds."""
    k1 = forward(q, u, tau)
    u2 = u + 0.5 * dt * k1
    k2 = forward(robot.integrate(q, u, 0.5 * dt), u2, tau)
    u3 = u + 0.5 * dt * k2
    k3 = forward(robot.integrate(q, u2, 0.5 * dt), u3, tau)
    u4 = u + dt * k3
    k4 = forward(robot.integrate(q, u3, dt), u4, tau)
    mean_speed = (u + 2 * u2 + 2 * u3 + u4) / 6
    return robot.integrate(q, mean_speed, dt), u + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4), mean_speed


def simulate(robot, forward, q, u, tau, dt, steps):
    """Energies at each step and the work of the actuators by Simpson's rule on u^T B tau."""
    B = robot.input_matrix(robot.configuration())
    energies, powers = [energy(robot, q, u)], [u @ B @ tau]
    for _ in range(steps):
        q, u, _ = rk4_step(robot, forward, q, u, tau, dt)
        energies.append(energy(robot, q, u))
        powers.append(u @ B @ tau)
    powers = np.array(powers)
    work = dt / 3 * (powers[0] + powers[-1] + 4 * powers[1:-1:2].sum() + 2 * powers[2:-1:2].sum())
    return np.array(energies), work


def test_mass_matrix_is_symmetric_positive_definite_at_200_states(robot):
    rng = np.random.default_rng(10)
    for _ in range(200):
        q, _ = random_state(robot, rng)
        A = robot.mass_matrix(q)
        assert A.shape == (19, 19)
        np.testing.assert_allclose(A, A.T, rtol=0, atol=1e-12 * np.abs(A).max())
        assert np.linalg.eigvalsh(A).min() > 0.0


def test_kinetic_energy_is_half_u_A_u(robot):
    rng = np.random.default_rng(11)
    for _ in range(20):
        q, u = random_state(robot, rng)
        kinetic = pin.computeKineticEnergy(robot.model, robot.model.createData(), q, robot.velocity(q, u))
        assert 0.5 * u @ robot.mass_matrix(q) @ u == pytest.approx(kinetic, rel=1e-12)


def _skew_defect(robot, coriolis, q, u, h=1e-6) -> float:
    A_dot = (robot.mass_matrix(robot.integrate(q, u, h)) - robot.mass_matrix(robot.integrate(q, u, -h))) / (2 * h)
    N = A_dot - 2 * coriolis(q, u)
    return np.abs(N + N.T).max() / np.abs(A_dot).max()


def test_A_dot_minus_2C_is_skew_symmetric(robot):
    rng = np.random.default_rng(12)
    for _ in range(20):
        q, u = random_state(robot, rng)
        assert _skew_defect(robot, robot.coriolis_matrix, q, u) < 1e-7


def test_skew_check_catches_a_wrong_coriolis_matrix(robot):
    q, u = random_state(robot, np.random.default_rng(13))
    wrong = lambda q, u: 1.05 * robot.coriolis_matrix(q, u)  # (C^T would pass: C - C^T is skew too)
    assert _skew_defect(robot, wrong, q, u) > 1e-3


def test_coriolis_matrix_times_u_plus_Q_is_the_nonlinear_effects(robot):
    rng = np.random.default_rng(14)
    for _ in range(20):
        q, u = random_state(robot, rng)
        np.testing.assert_allclose(
            robot.coriolis_matrix(q, u) @ u + robot.gravity(q), robot.nonlinear_effects(q, u), rtol=1e-10, atol=1e-9
        )


def test_forward_dynamics_solves_the_reduced_equation(robot):
    rng = np.random.default_rng(15)
    for _ in range(20):
        q, u = random_state(robot, rng)
        tau = rng.standard_normal(18) * 10
        wrenches = {"left": rng.standard_normal(6) * 5, "right": rng.standard_normal(6) * 5}
        udot = robot.forward_dynamics(q, u, tau, wrenches)
        lhs = robot.mass_matrix(q) @ udot + robot.nonlinear_effects(q, u)
        rhs = robot.input_matrix(q) @ tau + robot.wrench_forces(q, wrenches)
        np.testing.assert_allclose(lhs, rhs, rtol=1e-9, atol=1e-8)
        terms = robot.rhs_terms(q, tau, wrenches)
        Cu = robot.coriolis_matrix(q, u) @ u
        np.testing.assert_allclose(sum(terms.values()), robot.mass_matrix(q) @ udot + Cu, rtol=1e-9, atol=1e-8)


def test_inverse_dynamics_recovers_the_torques_of_a_forward_solution(robot):
    rng = np.random.default_rng(16)
    q, u = random_state(robot, rng)
    tau = rng.standard_normal(18) * 10
    udot = robot.forward_dynamics(q, u, tau)
    result = robot.inverse_dynamics(q, u, udot)
    np.testing.assert_allclose(result.torques, tau, rtol=1e-8, atol=1e-8)
    np.testing.assert_allclose(result.residual, 0.0, atol=1e-8)


def test_inverse_dynamics_reports_what_no_motor_can_do_on_the_pitch_row(robot):
    q, u = random_state(robot, np.random.default_rng(17))
    udot = np.zeros(19)  # hold everything still, whatever gravity says: not possible
    result = robot.inverse_dynamics(q, u, udot)
    pitch = robot.speed_names.index("q_imu")
    assert abs(result.residual[pitch]) > 1.0
    np.testing.assert_array_equal(np.delete(result.residual, pitch), 0.0)
    F = robot.mass_matrix(q) @ udot + robot.nonlinear_effects(q, u)
    np.testing.assert_allclose(result.generalized_forces, F, rtol=1e-10, atol=1e-9)
    np.testing.assert_allclose(
        robot.input_matrix(robot.configuration()) @ result.torques + result.residual, F, rtol=1e-10, atol=1e-9
    )


def test_energy_is_conserved_without_inputs(robot):
    rng = np.random.default_rng(18)
    q = robot.configuration({**krang.POSES["home"], "q_imu": 0.2, "q_w": 0.3})
    u = 0.5 * rng.standard_normal(19)
    energies, _ = simulate(robot, robot.forward_dynamics, q, u, np.zeros(18), dt=1e-3, steps=400)
    scale = np.abs(energies).max()
    assert np.abs(energies - energies[0]).max() / scale < 1e-8


def test_energy_check_catches_a_wrong_coriolis_term(robot):
    rng = np.random.default_rng(18)
    q = robot.configuration({**krang.POSES["home"], "q_imu": 0.2, "q_w": 0.3})
    u = 0.5 * rng.standard_normal(19)

    def wrong(q, u, tau):  # 2 % too much velocity-product force
        A = robot.mass_matrix(q)
        Cu = robot.nonlinear_effects(q, u) - robot.gravity(q)
        return robot.forward_dynamics(q, u, tau) - np.linalg.solve(A, 0.02 * Cu)

    energies, _ = simulate(robot, wrong, q, u, np.zeros(18), dt=1e-3, steps=400)
    assert np.abs(energies - energies[0]).max() / np.abs(energies).max() > 1e-6


def test_power_of_the_actuators_is_the_change_of_energy(robot):
    rng = np.random.default_rng(19)
    q = robot.configuration({**krang.POSES["home"], "q_imu": 0.1})
    u = 0.3 * rng.standard_normal(19)
    tau = 5.0 * rng.standard_normal(18)
    energies, work = simulate(robot, robot.forward_dynamics, q, u, tau, dt=1e-3, steps=400)
    assert energies[-1] - energies[0] == pytest.approx(work, rel=1e-6, abs=1e-7 * np.abs(energies).max())


def test_power_check_catches_a_wrong_wheel_torque_sign(robot):
    rng = np.random.default_rng(19)
    q = robot.configuration({**krang.POSES["home"], "q_imu": 0.1})
    u = 0.3 * rng.standard_normal(19)
    tau = 5.0 * rng.standard_normal(18)
    flipped = tau.copy()
    flipped[0] *= -1  # as if B had the wrong sign for tau_l: the motion and the bookkeeping disagree
    energies, work = simulate(robot, lambda q, u, _: robot.forward_dynamics(q, u, flipped), q, u, tau, 1e-3, 400)
    assert abs(energies[-1] - energies[0] - work) > 1e-3
