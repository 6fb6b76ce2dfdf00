"""Events: the moments a run leaves what the rolling model can describe.

The model assumes every wheel on the ground, rolling without slip, and the
robot upright above them; it knows neither joint stops nor contacts of other
bodies.  Each watch below tests one assumption on every recorded sample (every
``dt``), over every wheel or joint, and locates the crossing in time by
linear interpolation of its indicator between the sample before and the sample
where it is detected:

* ``lift_off``: a wheel's normal force below zero (indicator ``N``);
* ``slip``: the tangential force beyond ``mu`` times the normal force
  (indicator ``mu N - |f_t|``); also where ideal rolling cannot go on at all (a
  wheel lying flat, the wheels that cannot be put back on the ground, the speeds
  that only an impulse would put back on the rolling rows: the model raises
  :class:`~krang_dyn.errors.RollingContactError`; located at that evaluation or
  step, subject the wheel of the rows concerned);
* ``fall``: the pitch (``robot.pitch_coordinate``: the motor mount joint's angle,
  or a free flyer's pitch; no test for a robot without one) beyond ``max_pitch``
  in magnitude, or an extremity below the ground plane (indicator: the lowest
  height of ``robot.extremity_frame_ids``, the end-effector frames and the
  origins of the leaf joints that are not wheels, the points that reach
  furthest; testing every body would cost more than the rest of the step);
* ``joint_limit``: a one-coordinate joint below the root (``robot.joint_coordinate_ids``)
  past its lower or upper limit (``model.lowerPositionLimit`` / ``upperPositionLimit``,
  where ``lower < upper``: equal bounds mean none) by more than a tolerance (a joint
  held at its limit does not chatter);
* ``diverged``: a non-finite state, or a speed beyond ``max_speed`` (a runaway
  that would end in a NaN): detected after the step, located at its end.

A wheel is named by :func:`wheel_labels`: ``"left"``, ``"right"`` on a
two-wheeled base, else its joint's name.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from krang_dyn.errors import RollingContactError
from krang_dyn.model.robot import WheeledRobot

EVENT_KINDS = ("lift_off", "slip", "fall", "joint_limit", "diverged")
"""Every kind of :class:`Event`; each one means the rolling model no longer holds."""

DEFAULT_STOP = EVENT_KINDS
"""Kinds that end a run by default (all of them).  ``diverged`` always ends it."""

SIDES = ("left", "right")
"""The two wheels of a two-wheeled base, in wheel order."""


def wheel_labels(robot: WheeledRobot) -> tuple[str, ...]:
    """How events and results name the wheels: (left, right) on a two-wheeled base, else the wheel names."""
    if robot.n_wheels == 2 and robot.position_coordinates == ("x0", "y0"):  # the two-wheeled base's coordinates
        return SIDES
    return tuple(robot.wheel_names)


@dataclass(frozen=True)
class Event:
    """One event of a run.

    Attributes:
        kind: one of :data:`EVENT_KINDS`.
        t: when it happened [s], interpolated within the step that detected it.
        detail: what happened, in words.
        subject: what it happened to: the wheel (:func:`wheel_labels`; ``"contacts"`` where
            ideal rolling fails on several), the coordinate name, ``"pitch"`` or ``"body"``,
            or ``"state"``.
        value: the offending quantity at detection: normal force [N], friction
            ratio, pitch [rad], lowest height [m], coordinate [rad or m], the
            largest speed, or the :class:`~krang_dyn.errors.RollingContactError`'s value.
    """

    kind: str
    t: float
    detail: str
    subject: str = ""
    value: float = math.nan


def crossing_time(t0: float, t1: float, before: float, after: float) -> float:
    """Time in ``[t0, t1]`` where an indicator crosses zero, by linear interpolation.

    The indicator goes from ``before`` (>= 0) at ``t0`` to ``after`` (< 0) at ``t1``.
    """
    if not (before > 0.0 and math.isfinite(before) and math.isfinite(after)):
        return t1
    return t0 + (t1 - t0) * before / (before - after)


class ContactWatch:
    """``lift_off`` and ``slip`` from the recorded ground forces, one entry per wheel.

    Args:
        mu: friction coefficient.
        labels: the wheels' names (:func:`wheel_labels`).
    """

    def __init__(self, mu: float, labels: tuple[str, ...]) -> None:
        self.mu = mu
        self.labels = labels
        self._forces: list[list[float]] = [[0.0, 0.0, 0.0] for _ in labels]  # the last sample's

    def check(self, t0: float, t1: float, forces: list[list[float]]) -> list[Event]:
        """Events of the sample at ``t1`` (the previous one at ``t0``).

        ``forces``: one ``[forward, lateral, normal]`` row per wheel [N] (``robot.contact_forces``).
        """
        before, self._forces = self._forces, forces
        mu = self.mu
        for forward, lateral, normal in forces:  # every sample: nothing to report, nothing built
            if normal < 0.0 or mu * normal - math.hypot(forward, lateral) < 0.0:
                return self._events(t0, t1, before, forces)
        return []

    def _events(self, t0: float, t1: float, before: list[list[float]], forces: list[list[float]]) -> list[Event]:
        mu, labels = self.mu, self.labels
        before_normal = [row[2] for row in before]
        before_grip = [mu * row[2] - math.hypot(row[0], row[1]) for row in before]
        normal = [row[2] for row in forces]
        tangential = [math.hypot(row[0], row[1]) for row in forces]
        grip = [mu * n - f for n, f in zip(normal, tangential, strict=True)]
        events = []
        if min(normal) < 0.0:  # lift-off makes the friction ratio meaningless: report it alone
            for k, value in enumerate(normal):
                if value < 0.0:
                    events.append(
                        Event(
                            "lift_off",
                            crossing_time(t0, t1, before_normal[k], value),
                            f"{labels[k]} wheel's normal force {value:.6g} N < 0",
                            labels[k],
                            float(value),
                        )
                    )
            return events
        for k, value in enumerate(grip):
            if value < 0.0:
                ratio = tangential[k] / normal[k] if normal[k] > 0 else math.inf
                events.append(
                    Event(
                        "slip",
                        crossing_time(t0, t1, before_grip[k], value),
                        f"{labels[k]} wheel needs a friction ratio {ratio:.6g} > mu = {self.mu}",
                        labels[k],
                        float(ratio),
                    )
                )
        return events


def contact_loss(t: float, error: RollingContactError, labels: tuple[str, ...]) -> Event:
    """The ``slip`` event of a state where ideal rolling cannot go on (``error``, at ``t``)."""
    wheels = sorted({row // 3 for row in error.rows if 0 <= row // 3 < len(labels)})
    subject = labels[wheels[0]] if len(wheels) == 1 else "contacts"
    return Event("slip", t, str(error), subject, float(error.value))


class FallWatch:
    """``fall``: pitch beyond ``max_pitch`` or an extremity below the ground."""

    def __init__(self, max_pitch: float) -> None:
        self.max_pitch = max_pitch
        self._margin = self._height = 0.0

    def check(self, t0: float, t1: float, pitch: float, lowest: float) -> list[Event]:
        """Events of the sample at ``t1``: ``pitch`` [rad] (0 if none), ``lowest`` extremity height [m] (inf: none)."""
        margin = self.max_pitch - abs(pitch)
        before_margin, before_height = self._margin, self._height
        self._margin, self._height = margin, lowest
        if margin < 0.0:
            return [
                Event(
                    "fall",
                    crossing_time(t0, t1, before_margin, margin),
                    f"pitch {pitch:.6g} rad beyond +-{self.max_pitch:.6g} rad",
                    "pitch",
                    pitch,
                )
            ]
        if lowest < 0.0:
            return [
                Event(
                    "fall",
                    crossing_time(t0, t1, before_height, lowest),
                    f"an extremity {-lowest:.6g} m below the ground",
                    "body",
                    lowest,
                )
            ]
        return []


class JointLimitWatch:
    """``joint_limit``: joints with one coordinate and a range (``lower < upper``), vectorised."""

    def __init__(self, robot: WheeledRobot, tolerance: float) -> None:
        model = robot.model
        # Read once: each read of these attributes converts the whole vector or list.
        idx_qs, nqs = list(model.idx_qs), list(model.nqs)
        lower, upper = model.lowerPositionLimit.tolist(), model.upperPositionLimit.tolist()
        names, index, low, high = [], [], [], []
        for name, joint_id in robot.joint_coordinate_ids.items():
            k = idx_qs[joint_id]
            lo, hi = lower[k], upper[k]
            if nqs[joint_id] == 1 and lo < hi and (math.isfinite(lo) or math.isfinite(hi)):
                names.append(name)
                index.append(k)
                low.append(lo)
                high.append(hi)
        self.names = names
        self.index = np.array(index, dtype=int)
        self.low, self.high = np.array(low), np.array(high)
        self.tolerance = tolerance
        # Both margins of every joint at once, as sign * value - bound over 2 n entries: value - (low - tol)
        # for the first n, (high + tol) - value for the last n.  This runs every sample, where a numpy call
        # costs more than its arithmetic: one product and one minimum instead of two of each.
        n = len(names)
        self._index2 = np.concatenate((self.index, self.index))
        self._sign = np.concatenate((np.ones(n), -np.ones(n)))
        self._bound = np.concatenate((self.low - tolerance, -(self.high + tolerance)))
        self._inside = np.zeros(2 * n)  # the margins at the last sample

    def check(self, t0: float, t1: float, q: np.ndarray) -> list[Event]:
        """Events of the sample at ``t1``, configuration ``q`` (shape ``(model.nq,)``)."""
        if not self.names:
            return []
        margins = q.take(self._index2) * self._sign - self._bound
        before, self._inside = self._inside, margins
        if margins.min() >= 0.0:
            return []
        n = len(self.names)
        # Rows: the lower bound, the upper bound; columns: the joints.
        previous, inside, value = before.reshape(2, n), margins.reshape(2, n), q[self.index]
        # Only a fresh exit is an event: a joint already outside (the run not stopped) is not reported twice.
        events = []
        for bound, k in zip(*np.nonzero((inside < 0.0) & (previous >= 0.0)), strict=True):
            side, limit = ("lower", self.low[k]) if bound == 0 else ("upper", self.high[k])
            events.append(
                Event(
                    "joint_limit",
                    crossing_time(t0, t1, previous[bound, k], inside[bound, k]),
                    f"{self.names[k]} = {value[k]:.6g} past its {side} limit {limit:.6g}",
                    self.names[k],
                    float(value[k]),
                )
            )
        return events


def divergence(t: float, q: np.ndarray, u: np.ndarray, max_speed: float) -> Event | None:
    """A ``diverged`` event if the state is not finite or a speed exceeds ``max_speed``."""
    speed_squared = u.dot(u)
    if math.isfinite(q.dot(q)) and math.isfinite(speed_squared):
        if speed_squared <= max_speed * max_speed:  # no entry can exceed max_speed
            return None
        largest = float(np.abs(u).max())
        if largest <= max_speed:
            return None
        return Event("diverged", t, f"a speed reached {largest:.6g} > max_speed = {max_speed}", "state", largest)
    return Event("diverged", t, "the state is no longer finite", "state", math.nan)


GRIP_SLACK = 1e-12
"""Relative slack of the vectorised pre-test of ``slip`` and ``fall`` (:class:`Watches`): NumPy's ``hypot``
and ``arctan2`` may differ from ``math``'s in the last bit, so a sample within it is tested exactly."""


class Watches:
    """Every watch over a block of recorded samples: a vectorised pre-test, the exact test where it may fire.

    The pre-test finds the samples where some indicator is negative or within :data:`GRIP_SLACK` of it;
    only those are tested by the per-sample watches (:class:`ContactWatch`, :class:`FallWatch`,
    :class:`JointLimitWatch`), each told the sample before as its previous one.  The events are
    therefore those of testing every sample in turn, in the same order.

    Args:
        contact, fall, limits: the watches.
        stopping: the kinds that end the run.
        pitch: ``q -> pitch`` [rad] as the per-sample watch reads it, or None (no pitch).
    """

    def __init__(
        self,
        contact: ContactWatch,
        fall: FallWatch,
        limits: JointLimitWatch,
        stopping: frozenset[str],
        pitch,
    ) -> None:
        self.contact, self.fall, self.limits = contact, fall, limits
        self.stopping = stopping
        self._pitch = pitch
        self._t: float | None = None  # the time of the last sample tested

    def block(
        self,
        t: list[float],
        q: np.ndarray,
        forces: np.ndarray,
        pitch: np.ndarray,
        lowest: list[float],
        events: list[Event],
    ) -> int | None:
        """Test the samples at times ``t``; append their events to ``events``.

        Args:
            t: the samples' times [s].  q: their configurations ``(B, nq)``.
            forces: their ground forces ``(B, n_wheels, 3)`` [N] (as ``robot.contact_forces``).
            pitch: their pitch ``(B,)`` [rad], vectorised (the exact test reads it again).
            lowest: their lowest extremity heights [m] (inf: none).
            events: where the events go.

        Returns:
            The index in the block of the sample whose event ends the run, or None.
        """
        contact, fall, limits = self.contact, self.fall, self.limits
        mu = contact.mu
        normal = forces[:, :, 2]
        grip = mu * normal - np.hypot(forces[:, :, 0], forces[:, :, 1])
        suspect = (normal < 0.0).any(axis=1) | (grip <= GRIP_SLACK * mu * np.abs(normal)).any(axis=1)
        suspect |= fall.max_pitch - np.abs(pitch) <= GRIP_SLACK * fall.max_pitch
        suspect |= np.asarray(lowest) < 0.0
        margins = None
        if limits.names:
            margins = q[:, limits._index2] * limits._sign - limits._bound
            suspect |= margins.min(axis=1) < 0.0
        previous = t[0] if self._t is None else self._t
        for j in np.flatnonzero(suspect).tolist():
            if j > 0:  # the sample before is the previous one of the exact test
                self._remember(j - 1, q, forces, lowest, margins)
            t0 = t[j - 1] if j > 0 else previous
            sample_pitch = self._pitch(q[j]) if self._pitch is not None else 0.0
            found = contact.check(t0, t[j], forces[j].tolist())
            found += fall.check(t0, t[j], sample_pitch, lowest[j])
            found += limits.check(t0, t[j], q[j])
            if found:
                events.extend(sorted(found, key=lambda e: e.t))
                if any(e.kind in self.stopping for e in found):
                    self._t = t[j]
                    return j
        self._remember(len(t) - 1, q, forces, lowest, margins)
        self._t = t[-1]
        return None

    def _remember(self, j: int, q: np.ndarray, forces: np.ndarray, lowest: list[float], margins) -> None:
        """Set every watch's previous sample to sample ``j`` of the block, as its own test would."""
        self.contact._forces = forces[j].tolist()
        pitch = self._pitch(q[j]) if self._pitch is not None else 0.0
        self.fall._margin, self.fall._height = self.fall.max_pitch - abs(pitch), lowest[j]
        if margins is not None:
            self.limits._inside = margins[j]
