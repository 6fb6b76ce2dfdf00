"""What a controller sees: its state measurement delayed and noisy.

:class:`Sensed` wraps a controller ``(t, q, u) -> tau``.  At each of its calls
(one per control period) it stores the true state, and hands the wrapped
controller the state measured ``delay`` calls ago, with Gaussian noise:

* on the configuration, in Pinocchio's tangent space:
  ``q_measured = integrate(q, n_q)``, ``n_q ~ N(0, diag(q_noise^2))``, shape ``(model.nv,)``
  (so the ``(cos, sin)`` pairs stay on the circle);
* on the speeds: ``u_measured = u + n_u``, ``n_u ~ N(0, diag(u_noise^2))``, shape ``(n_speeds,)``.

Until ``delay`` calls have happened the oldest stored state (the initial
one) is used.  The noise is drawn from the generator given, every call, for
every entry (zeros included), so a run's draws do not depend on which entries
are noisy.
"""

from __future__ import annotations

from collections import deque

import numpy as np
import pinocchio as pin

from krang_dyn import checks
from krang_dyn.errors import InvalidInputError
from krang_dyn.model.robot import WheeledRobot
from krang_dyn.sim.simulate import Controller


class Sensed:
    """A controller fed a delayed, noisy measurement of the state.

    Args:
        controller: ``(t, q, u) -> tau``, called with the measured state and the true time.
        robot: the plant (its model integrates the configuration noise).
        delay: whole control periods between a measurement and its use (>= 0).
        q_noise: standard deviations of the configuration noise, shape ``(model.nv,)``,
            Pinocchio's velocity order [rad or m].
        u_noise: standard deviations of the speed noise, shape ``(n_speeds,)`` [rad/s or m/s].
        rng: the generator of the noise.
    """

    def __init__(
        self,
        controller: Controller,
        robot: WheeledRobot,
        delay: int,
        q_noise: np.ndarray,
        u_noise: np.ndarray,
        rng: np.random.Generator,
    ) -> None:
        if isinstance(delay, (bool, np.bool_)) or not isinstance(delay, (int, np.integer)) or delay < 0:
            raise InvalidInputError("delay", "a whole number of control periods >= 0", repr(delay))
        self.q_noise = checks.vector(q_noise, robot.model.nv, "q_noise")
        self.u_noise = checks.vector(u_noise, robot.n_speeds, "u_noise")
        for name, values in (("q_noise", self.q_noise), ("u_noise", self.u_noise)):
            if (values < 0).any():
                raise InvalidInputError(name, "standard deviations >= 0", values.min())
        if not isinstance(rng, np.random.Generator):
            raise InvalidInputError("rng", "a numpy.random.Generator", type(rng).__name__)
        self.controller = controller
        self.model = robot.model
        self.delay = int(delay)
        self.rng = rng
        self._history: deque[tuple[np.ndarray, np.ndarray]] = deque(maxlen=self.delay + 1)

    def __call__(self, t: float, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Store ``(q, u)``, return the wrapped controller's torques for the measurement."""
        self._history.append((q, u))
        q_seen, u_seen = self._history[0]
        n_q = self.rng.standard_normal(self.q_noise.shape) * self.q_noise
        n_u = self.rng.standard_normal(self.u_noise.shape) * self.u_noise
        return self.controller(t, pin.integrate(self.model, q_seen, n_q), u_seen + n_u)
