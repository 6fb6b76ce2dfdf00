"""The one angle wrap and the one heading rotation, against the standard library and Pinocchio."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from krang_dyn.model.planar import heading_rotation, wrap_angle


@pytest.mark.parametrize("angle", [0.0, 0.3, -0.3, 3.0, -3.0, 7.0, -7.0, 100.0, -1e3])
def test_wrap_angle_is_the_same_direction_in_range(angle):
    wrapped = wrap_angle(angle)
    assert isinstance(wrapped, float)
    assert -math.pi <= wrapped < math.pi
    assert math.isclose(math.cos(wrapped), math.cos(angle), abs_tol=1e-12)
    assert math.isclose(math.sin(wrapped), math.sin(angle), abs_tol=1e-12)
    assert math.isclose(wrapped, math.remainder(angle, 2 * math.pi), abs_tol=1e-12)  # away from +-pi


def test_wrap_angle_of_arrays_keeps_the_shape():
    angles = np.linspace(-20.0, 20.0, 12).reshape(3, 4)
    wrapped = wrap_angle(angles)
    assert wrapped.shape == (3, 4)
    assert np.allclose(wrapped, [[wrap_angle(float(a)) for a in row] for row in angles])


def test_wrap_angle_of_a_number_rounds_as_the_array_path():
    # Numbers take a path without numpy (the controllers call it every period): the same bits.
    angles = np.concatenate((np.linspace(-50.0, 50.0, 2001), np.arange(-8, 9) * math.pi, [-0.0, 1e-300, 1e6 + 0.1]))
    assert [wrap_angle(float(a)) for a in angles] == wrap_angle(angles).tolist()


@pytest.mark.parametrize("psi", [0.0, 0.8, -2.5, math.pi])
def test_heading_rotation_is_pinocchios_yaw(psi):
    rotation = heading_rotation(psi)
    assert np.allclose(rotation, pin.rpy.rpyToMatrix(0.0, 0.0, psi))
    assert np.allclose(rotation[:, 0], [math.cos(psi), math.sin(psi), 0.0])
