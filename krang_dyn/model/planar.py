r"""Angles in the ground plane: the one angle wrap and the one heading rotation of the package.

The rolling base's heading :math:`\psi` turns the heading frame (:math:`x_0` forward,
:math:`y_0` left, :math:`z` up) about the world's vertical; every module that
rotates a heading-frame vector into the world, or compares two angles, uses
these two functions.
"""

from __future__ import annotations

import math
from typing import overload

import numpy as np


@overload
def wrap_angle(angle: float) -> float: ...
@overload
def wrap_angle(angle: np.ndarray) -> np.ndarray: ...
def wrap_angle(angle: float | np.ndarray) -> float | np.ndarray:
    r"""The angle (or each angle) moved by a multiple of :math:`2\pi` into :math:`[-\pi, \pi)` [rad].

    Args:
        angle: [rad], a number or an array of any shape.

    Returns:
        A float for a number, else an array of the same shape.
    """
    if isinstance(angle, (float, int)):
        # A number (a controller's error, every sample): Python's float % is fmod-based like
        # np.remainder (same sign rule, same bits) at a tenth of the cost of a 0-d array.
        return (float(angle) + math.pi) % (2 * math.pi) - math.pi
    wrapped = np.remainder(np.asarray(angle, dtype=np.float64) + math.pi, 2 * math.pi) - math.pi
    return float(wrapped) if wrapped.ndim == 0 else wrapped


def heading(q: np.ndarray) -> float:
    r"""Heading :math:`\psi` [rad] of a configuration whose planar root is ``q[:4] = (x, y, cos psi, sin psi)``."""
    return math.atan2(q[3], q[2])


def heading_rotation(psi: float) -> np.ndarray:
    r"""Rotation :math:`R_z(\psi)` from the heading frame to the world, shape ``(3, 3)``.

    Its first column is the heading direction :math:`(\cos\psi, \sin\psi, 0)`,
    its second the lateral direction :math:`y_0` in the world.

    Args:
        psi: heading :math:`\psi` [rad], measured from the world's x axis about z.
    """
    cosine, sine = math.cos(psi), math.sin(psi)
    return np.array([[cosine, -sine, 0.0], [sine, cosine, 0.0], [0.0, 0.0, 1.0]])
