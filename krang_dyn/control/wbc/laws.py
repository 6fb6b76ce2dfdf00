"""The feedback laws the tasks follow: the base target of ``drive``, the balance LQR, a path.

:class:`DriveReference` is where the base is told to be (ramped speed and heading rate);
:class:`BalanceLaw` the discrete LQR on the wheel states whose pitch is the centre of mass's
lean about the axle (both the centre-of-mass and the drive task read its wheel torques);
:func:`minimum_jerk` the reach's path parameter.
"""

from __future__ import annotations

import math

import numpy as np

from krang_dyn.control.wbc.state import TickState
from krang_dyn.model.planar import wrap_angle


class DriveReference:
    """The base's moving target: world position and heading, advanced at the commanded rates.

    The commanded speed [m/s] and heading rate [rad/s] are approached at ``acceleration``
    [m/s^2, rad/s^2]; the target starts where the base is at the first tick.

    Attributes:
        position: world ``(X, Y)`` [m], shape ``(2,)``, or None before the first tick.
        heading: [rad].  speed, heading_rate: the ramped rates [m/s, rad/s].
    """

    def __init__(self, acceleration: float) -> None:
        self.acceleration = acceleration
        self.commanded = (0.0, 0.0)
        self.speed, self.heading_rate = 0.0, 0.0
        self.position: np.ndarray | None = None
        self.heading = 0.0
        self._last_t: float | None = None

    def advance(self, state: TickState) -> None:
        """Move the target to ``state.t``."""
        if self.position is None:
            self.position = state.base_position[:2].copy()
            self.heading = state.heading
        else:
            dt = max(0.0, state.t - (state.t if self._last_t is None else self._last_t))
            step = self.acceleration * dt
            speed, heading_rate = self.commanded
            self.speed += min(max(speed - self.speed, -step), step)
            self.heading_rate += min(max(heading_rate - self.heading_rate, -step), step)
            self.heading += self.heading_rate * dt
            distance = self.speed * dt
            x, y = self.position.tolist()  # plain floats: on 2-vectors numpy costs more than the arithmetic
            self.position = np.array((x + distance * math.cos(self.heading), y + distance * math.sin(self.heading)))
        self._last_t = state.t

    def errors(self, state: TickState) -> tuple[float, float, float, float]:
        """``(along, heading, speed, heading rate)`` errors of the base against the target [m, rad, m/s, rad/s].

        ``along``: the base's distance ahead of the target along its heading; the speed is the
        axle's along the heading (:attr:`TickState.forward_speed`).
        """
        assert self.position is not None  # advance() runs first every tick
        e_x, base, target = state.forward_axis, state.base_position, self.position
        along = float((base[0] - target[0]) * e_x[0] + (base[1] - target[1]) * e_x[1])
        return (
            along,
            wrap_angle(state.heading - self.heading),
            state.forward_speed - self.speed,
            state.heading_rate - self.heading_rate,
        )


def lean(state: TickState) -> tuple[float, float]:
    """The centre of mass's lean about the axle [rad] and its rate [rad/s].

    The angle from the vertical of the line from the axle (the wheel centres' mean) to the
    centre of mass, in the vertical plane of the heading, positive forward.
    """
    # Plain floats: on 3-vectors each numpy call costs more than its arithmetic.
    ex, ey = state.forward_axis[0], state.forward_axis[1]
    cx, cy, cz = state.com.tolist()
    ax, ay, az = state.axle.tolist()
    vx, vy, vz = state.com_velocity.tolist()
    dx, dz = (cx - ax) * ex + (cy - ay) * ey, cz - az
    ddx, ddz = vx * ex + vy * ey - state.forward_speed, vz - float(state.axle_velocity[2])
    return math.atan2(dx, dz), (dz * ddx - dx * ddz) / (dx * dx + dz * dz)


def measured_rates(state: TickState) -> np.ndarray:
    """Rates of the measured wheel states' positions: (forward speed, heading rate, lean rate), shape ``(3,)``."""
    return np.array([state.forward_speed, state.heading_rate, lean(state)[1]])


class BalanceLaw:
    """Wheel torques of a discrete LQR on the wheel states, computed once a tick.

    The state is the base's distance along the heading and its heading against the drive
    target, the centre of mass's *lean* about the axle against its target (:func:`lean`),
    and their rates: the wheel states of
    :data:`~krang_dyn.analysis.linearization.WHEEL_STATES` with the pitch replaced by the
    lean, so that moving an arm or a leg moves the balance point.  The expected external
    wrenches shift the target lean (their static moment about the contact line) and add a
    feed-forward wheel torque (the least one whose force on the forward speed balances
    their force along the heading).

    Args:
        gain: ``K``, shape ``(n_wheels, 6)``, on that measured state (the wheel-state model's
            gain through :func:`measured_gain`), sampled at the control period.
        reference: the drive target.
        mass: the robot's mass [kg].  gravity: ``g`` [m/s^2].
        forward_input: the generalized force on the forward speed of unit wheel torques,
            shape ``(n_wheels,)`` [1/m] (the forward row of ``B`` at the wheel torques).
    """

    def __init__(
        self, gain: np.ndarray, reference: DriveReference, mass: float, gravity: float, forward_input: np.ndarray
    ) -> None:
        self.gain = gain
        self.reference = reference
        self.weight = mass * gravity
        self._feed_forward = -forward_input / float(forward_input.dot(forward_input))
        self._tick = -1
        self.torques, self.lean, self.lean_target = np.zeros(len(gain)), math.nan, math.nan

    def __call__(self, state: TickState) -> np.ndarray:
        """Wheel torques (wheel order) [N m] at this tick; also sets :attr:`lean`, :attr:`lean_target` [rad]."""
        if state.tick == self._tick:
            return self.torques
        angle, rate = lean(state)
        ex, ey = state.forward_axis[0], state.forward_axis[1]
        # Static balance of the expected wrenches about the contact line: m g x_c + sum (r x F)_y + tau_y = 0,
        # with y = (-ey, ex, 0) the lateral axis.
        moment, force_along = 0.0, 0.0
        bx, by, bz = state.base_position.tolist()
        for name, wrench in state.wrenches.items():
            px, py, pz = state.position(state.model.getFrameId(name)).tolist()
            rx, ry, rz = px - bx, py - by, pz - bz
            fx, fy, fz, mx, my, _ = wrench.tolist()
            moment += -ey * (ry * fz - rz * fy + mx) + ex * (rz * fx - rx * fz + my)
            force_along += fx * ex + fy * ey
        height = float(state.com[2] - state.axle[2])
        lean_target = math.atan2(-moment / self.weight, height)
        along, heading, speed, heading_rate = self.reference.errors(state)
        error = np.array([along, heading, angle - lean_target, speed, heading_rate, rate])
        self.torques = force_along * self._feed_forward - self.gain.dot(error)
        self.lean, self.lean_target, self._tick = angle, lean_target, state.tick
        return self.torques


def measured_gain(gain: np.ndarray, rates: np.ndarray) -> np.ndarray:
    """A wheel-state gain (columns :data:`~krang_dyn.analysis.linearization.WHEEL_STATES`) on the measured state.

    Args:
        gain: ``K``, shape ``(n_inputs, 6)``, on a model's wheel states: three positions, then
            their rates.
        rates: ``P``, shape ``(3, 3)``: the measured positions' (:func:`measured_rates`)
            derivative along the model's, at the equilibrium (to first order the same for
            the rates).

    Returns:
        ``K diag(P, P)^{-1}``, shape ``(n_inputs, 6)``.
    """
    inverse = np.linalg.inv(rates)
    return np.hstack((gain[:, :3].dot(inverse), gain[:, 3:].dot(inverse)))


def minimum_jerk(time: float, duration: float) -> tuple[float, float, float]:
    """Path parameter, its rate [1/s] and its acceleration [1/s^2] of the minimum-jerk blend 0 -> 1."""
    if time >= duration:
        return 1.0, 0.0, 0.0
    s = max(time, 0.0) / duration
    return (
        s**3 * (10 - 15 * s + 6 * s**2),
        30 * s**2 * (1 - s) ** 2 / duration,
        60 * s * (1 - s) * (1 - 2 * s) / duration**2,
    )
