"""The log-Cholesky map: onto consistent bodies only, inverse of itself, its Jacobian against differences."""

import numpy as np
import pinocchio as pin
import pytest

from krang_dyn.identification.consistency import (
    from_log_cholesky,
    is_consistent,
    log_cholesky_jacobian,
    nearest_consistent,
    pseudo_inertia,
    to_log_cholesky,
)


def random_body(rng):
    """A rigid body: a box of random sides and density, placed and turned at random (pin.Inertia.Random is not one)."""
    a, b, c = rng.uniform(0.05, 0.5, 3)
    mass = rng.uniform(0.5, 5.0)
    rotation = pin.Quaternion(*rng.standard_normal(4)).normalized().matrix()
    inertia = rotation @ np.diag(mass / 12 * np.array([b**2 + c**2, a**2 + c**2, a**2 + b**2])) @ rotation.T
    return pin.Inertia(mass, rng.uniform(-0.3, 0.3, 3), inertia).toDynamicParameters()


def test_round_trip_and_consistency():
    rng = np.random.default_rng(0)
    for _ in range(20):
        body = random_body(rng)
        assert is_consistent(body)
        assert np.abs(from_log_cholesky(to_log_cholesky(body)) - body).max() < 1e-12 * np.abs(body).max()
        theta = rng.standard_normal(10)
        assert is_consistent(from_log_cholesky(theta))  # every theta is a body
        # and Pinocchio agrees: a rigid body's rotational inertia about its centre of mass
        inertia = pin.Inertia.FromDynamicParameters(from_log_cholesky(theta))
        assert inertia.mass > 0 and np.linalg.eigvalsh(inertia.inertia).min() > -1e-12


def test_jacobian_matches_central_differences():
    theta = np.random.default_rng(1).standard_normal(10) * 0.5
    value, D = log_cholesky_jacobian(theta)
    numeric = np.column_stack(
        [(from_log_cholesky(theta + 1e-6 * e) - from_log_cholesky(theta - 1e-6 * e)) / 2e-6 for e in np.eye(10)]
    )
    assert np.abs(value - from_log_cholesky(theta)).max() < 1e-14
    assert np.abs(D - numeric).max() < 1e-7 * np.abs(numeric).max()


def test_an_inconsistent_body_is_refused_and_projected():
    rng = np.random.default_rng(2)
    body = random_body(rng)
    body[4] = -1.0  # a negative moment of inertia: no density gives it
    assert not is_consistent(body)
    with pytest.raises(np.linalg.LinAlgError):
        to_log_cholesky(body)
    fixed = nearest_consistent(body, float(np.trace(pseudo_inertia(random_body(rng)))))
    assert is_consistent(fixed)
