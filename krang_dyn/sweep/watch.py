"""Stopping a run that has already failed: a fallen robot need not be simulated to the end.

:class:`Watchdog` wraps a controller and looks at the *true* state at each of
its calls: when the pitch has left ``upright_pitch +- fall_angle`` or a speed
exceeds ``speed_limit`` (or is not finite) it raises :class:`RunStopped`,
which ends :func:`~krang_dyn.sim.simulate.simulate`; the scenario's
failure verdict then reports the reason and the time.  This saves the time a
fallen run would spend diverging, and stops it before the numbers overflow.
"""

from __future__ import annotations

import numpy as np

from krang_dyn import checks
from krang_dyn.analysis.equilibrium import pitch_name
from krang_dyn.errors import SimulationError
from krang_dyn.model.planar import wrap_angle
from krang_dyn.model.robot import WheeledRobot
from krang_dyn.sim.simulate import Controller


class RunStopped(SimulationError):
    """A watched run stopped at ``t`` [s]; ``reason`` is ``"fall"`` or ``"diverged"``."""

    def __init__(self, reason: str, t: float) -> None:
        self.reason = reason
        super().__init__(f"run stopped: {reason}", t)


class Watchdog:
    """A controller that stops the run once it has failed (see the module).

    Args:
        controller: ``(t, q, u) -> tau``, called with the same arguments when all is well.
        robot: the plant.  upright_pitch: its balancing pitch [rad].
        fall_angle: pitch excursion that is a fall [rad] (> 0).
        speed_limit: largest ``|u_i|`` taken as sane [m/s or rad/s] (> 0).
    """

    def __init__(
        self,
        controller: Controller,
        robot: WheeledRobot,
        upright_pitch: float,
        fall_angle: float = 0.5,
        speed_limit: float = 50.0,
    ) -> None:
        self.controller = controller
        self.upright_pitch = checks.real(upright_pitch, "upright_pitch")
        self.fall_angle = checks.positive(fall_angle, "fall_angle")
        self.speed_limit = checks.positive(speed_limit, "speed_limit")
        # a joint of the tree (Krang's q_imu) or the free flyer's pitch (Upkie's)
        self._pitch = pitch_name(robot)
        self._coordinates = robot.base.coordinates

    def pitch(self, q: np.ndarray) -> float:
        """The pitch coordinate of ``q`` [rad] (``q`` a state of the simulator, already checked)."""
        return self._coordinates.value(q, self._pitch)

    def __call__(self, t: float, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The wrapped controller's torques, or :class:`RunStopped` if the run has failed."""
        if not (np.isfinite(u).all() and np.abs(u).max() <= self.speed_limit):
            raise RunStopped("diverged", t)
        if abs(wrap_angle(self.pitch(q) - self.upright_pitch)) > self.fall_angle:
            raise RunStopped("fall", t)
        return self.controller(t, q, u)
