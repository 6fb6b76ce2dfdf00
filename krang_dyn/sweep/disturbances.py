"""Disturbances of a sweep's runs: wrench functions ``f(t) -> (6,)`` for ``simulate(wrenches=...)``."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from krang_dyn import checks
from krang_dyn.errors import InvalidInputError


@dataclass(frozen=True)
class Push:
    """A horizontal force of constant size over ``[start, start + duration)``, zero otherwise.

    Attributes:
        force: size [N] (>= 0).
        direction: angle of the force in the world's horizontal plane from the
            world ``x`` axis, counter-clockwise seen from above [rad].
        start: [s].  duration: [s] (> 0).

    Calling it gives the wrench ``(fx, fy, 0, 0, 0, 0)`` [N, N m], world axes.
    """

    force: float
    direction: float
    start: float
    duration: float

    def __post_init__(self) -> None:
        if checks.real(self.force, "force") < 0:
            raise InvalidInputError("force", "a size >= 0 (the direction gives the sense)", self.force)
        checks.real(self.direction, "direction")
        checks.real(self.start, "start")
        checks.positive(self.duration, "duration")

    @property
    def end(self) -> float:
        """End of the push [s]."""
        return self.start + self.duration

    @property
    def impulse(self) -> float:
        """``force * duration`` [N s]."""
        return self.force * self.duration

    def __call__(self, t: float) -> np.ndarray:
        """The wrench at ``t`` [s], shape ``(6,)``."""
        if self.start <= t < self.end:
            return np.array(
                [self.force * math.cos(self.direction), self.force * math.sin(self.direction), 0.0, 0.0, 0.0, 0.0]
            )
        return np.zeros(6)
