r"""Excitation trajectories: a finite Fourier series per joint, optimized for the regressor's conditioning.

Each actuated joint ``j`` (``robot.layout.joints``) follows

    q_j(t) = c_j + s(t) sum_{l=1}^{L} [a_jl sin(l w t) + b_jl cos(l w t)] / (l w),

``w = 2 pi / period`` the base frequency, ``s(t)`` a smooth ramp from 0 to 1 over ``ramp``
seconds (so that a robot at rest starts without a jump).  The coefficients minimize (the
best of seeded random designs scaled into the limits, optionally refined by L-BFGS-B) the
condition number of the column-scaled base regressor stacked along the trajectory (joints on
it, the base at rest at the centre pose's balancing pitch), over the base parameters the
joints' motion reaches, with penalties outside the joint limits (less ``margin``) and above
the speed limits; a joint centred on its limit less the margin stays at its centre.
:class:`ExcitationController` tracks the joints and moves the base (a heading and a forward
oscillation): on a balancing robot through its balance controller, which holds the pitch, on a
rigid chassis by a computed torque.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace

import numpy as np
import scipy.optimize

from krang_dyn import checks
from krang_dyn.analysis.equilibrium import Equilibrium, find_equilibrium, pitch_name
from krang_dyn.analysis.linearization import WHEEL_STATES, position_map
from krang_dyn.control.balance import BalanceController, Reference
from krang_dyn.errors import InvalidInputError, InvalidTypeError
from krang_dyn.identification.base_parameters import BaseParameters, base_parameters
from krang_dyn.model.planar import wrap_angle
from krang_dyn.model.robot import WheeledRobot


@dataclass(frozen=True)
class FourierTrajectory:
    """Joint trajectories as finite Fourier series (see the module).

    Attributes:
        joints: speed names of the joints, in ``robot.layout.joints`` order.
        center: ``c``, shape ``(n_joints,)`` [rad or m].
        a, b: coefficients, shape ``(n_joints, harmonics)`` [rad/s or m/s].
        period: ``2 pi / w`` [s].
        ramp: length of the start's ramp [s].
    """

    joints: tuple[str, ...]
    center: np.ndarray
    a: np.ndarray
    b: np.ndarray
    period: float
    ramp: float = 1.0

    def _series(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        w = 2 * np.pi / self.period
        harmonics = np.arange(1, self.a.shape[1] + 1)
        phase = harmonics * w * t
        lw = harmonics * w
        f = (self.a * np.sin(phase) + self.b * np.cos(phase)) @ (1 / lw)
        df = self.a @ np.cos(phase) - self.b @ np.sin(phase)
        ddf = (-self.a * np.sin(phase) - self.b * np.cos(phase)) @ lw
        return f, df, ddf

    def _ramp(self, t: float) -> tuple[float, float, float]:
        if self.ramp <= 0 or t >= self.ramp:
            return 1.0, 0.0, 0.0
        if t <= 0:
            return 0.0, 0.0, 0.0
        x = t / self.ramp  # smoothstep of degree 5: zero first and second derivatives at both ends
        s = x**3 * (10 - 15 * x + 6 * x**2)
        ds = 30 * x**2 * (1 - x) ** 2 / self.ramp
        dds = 60 * x * (1 - x) * (1 - 2 * x) / self.ramp**2
        return s, ds, dds

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(q, qdot, qddot)`` of the joints at ``t`` [s], shapes ``(n_joints,)``."""
        f, df, ddf = self._series(t)
        s, ds, dds = self._ramp(t)
        return self.center + s * f, ds * f + s * df, dds * f + 2 * ds * df + s * ddf


def joint_limits(robot: WheeledRobot, margin: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Lower and upper position limits (less ``margin``) and speed limits of ``robot.layout.joints``."""
    model = robot.model
    low, high, speed = [], [], []
    for k in robot.layout.joints:
        joint = model.joints[robot.joint_coordinate_ids[robot.speed_names[k]]]
        lo, hi = model.lowerPositionLimit[joint.idx_q], model.upperPositionLimit[joint.idx_q]
        if joint.nq != 1 or not np.isfinite(lo) or not np.isfinite(hi) or hi - lo > 2 * np.pi:
            lo, hi = -np.pi, np.pi
        low.append(lo + margin)
        high.append(hi - margin)
        limit = model.velocityLimit[joint.idx_v]
        speed.append(limit if np.isfinite(limit) and limit > 0 else np.inf)
    return np.array(low), np.array(high), np.array(speed)


def excitation_trajectory(
    robot: WheeledRobot,
    pose: Mapping[str, float] | None = None,
    *,
    harmonics: int = 2,
    period: float = 8.0,
    amplitude: float = 0.3,
    max_speed: float = 1.0,
    margin: float = 0.1,
    samples: int = 40,
    restarts: int = 8,
    iterations: int = 0,
    seed: int = 0,
    base: BaseParameters | None = None,
) -> FourierTrajectory:
    """An optimized excitation around ``pose`` (joint coordinates; default 0).

    Args:
        harmonics: ``L``.  period: ``2 pi / w`` [s].
        amplitude: the largest excursion of each joint from its centre [rad or m] (a bound).
        max_speed: the largest joint speed [rad/s or m/s] (also the URDF's limits where lower).
        margin: distance kept from the joint limits [rad or m].
        samples: points along one period for the condition number.
        restarts: seeded random designs (each scaled into the limits) of which the best is kept.
        iterations: of L-BFGS-B from that design (numerical gradient: costly), 0 for none.

    Returns:
        a :class:`FourierTrajectory`; ``cond`` of its design is :func:`condition_number`.
    """
    if not isinstance(harmonics, int) or harmonics < 1:
        raise InvalidInputError("harmonics", "a positive int", repr(harmonics))
    layout = robot.layout
    names = tuple(robot.speed_names[k] for k in layout.joints)
    pose = dict(pose or {})
    center = np.array([pose.get(name, 0.0) for name in names])
    low, high, speed = joint_limits(robot, margin)
    speed = np.minimum(speed, max_speed)
    if ((center < low) | (center > high)).any():
        raise InvalidInputError("pose", "joint coordinates inside the limits less the margin", repr(pose))
    base = base if base is not None else base_parameters(robot)
    rng = np.random.default_rng(seed)
    n = len(names)
    times = np.linspace(0.0, period, samples, endpoint=False)

    def trajectory(x: np.ndarray) -> FourierTrajectory:
        a, b = x.reshape(2, n, harmonics)
        return FourierTrajectory(names, center, a, b, period, ramp=0.0)

    def cost(x: np.ndarray) -> float:
        path = trajectory(x)
        q_path = np.array([path(t)[0] for t in times])
        qd_path = np.array([path(t)[1] for t in times])
        penalty = np.sum(np.maximum(q_path - np.minimum(high, center + amplitude), 0) ** 2)
        penalty += np.sum(np.maximum(np.maximum(low, center - amplitude) - q_path, 0) ** 2)
        penalty += np.sum(np.maximum(np.abs(qd_path) - speed, 0) ** 2)
        return float(np.log(condition_number(robot, path, times, base, pose)) + 1e3 * penalty)

    room = np.minimum(np.minimum(high - center, center - low), amplitude)
    # A joint centred on its limit less the margin (or within a thousandth of the amplitude of it) has
    # no room: it stays at its centre, and the others keep theirs (one ratio over every joint would
    # scale them all down to that room).
    still = room <= 1e-3 * amplitude
    # q - c and qdot are trigonometric polynomials of degree L: by Bernstein's inequality
    # (|f'| <= L w max|f|) their maxima exceed those at N equally spaced samples by at most a
    # factor 1 / (1 - pi L / N), which the scaling includes, so the bounds hold at every instant of
    # the design's path (the ramp-in of the trajectory returned scales it by s(t) and adds s'(t) f to
    # the speeds: there the speed bound may be passed)
    dense = np.linspace(0.0, period, 200 * harmonics, endpoint=False)
    between = 1.0 / (1.0 - np.pi * harmonics / len(dense))

    def feasible(x: np.ndarray) -> np.ndarray:
        """``x`` scaled down until the trajectory keeps to the amplitude, the limits and the speeds."""
        x = x.reshape(2, n, harmonics).copy()
        x[:, still] = 0.0
        x = x.ravel()
        path = trajectory(x)
        q_path = np.array([path(t)[0] for t in dense])[:, ~still] - center[~still]
        qd_path = np.array([path(t)[1] for t in dense])
        ratio = between * max(
            float((np.abs(q_path) / room[~still]).max(initial=0.0)), float((np.abs(qd_path) / speed).max())
        )
        return x / ratio if ratio > 1 else x

    # multi-start: the best of `restarts` feasible random designs, then L-BFGS-B with the penalties
    candidates = [feasible(rng.uniform(-1, 1, size=2 * n * harmonics)) for _ in range(restarts)]
    costs = [cost(x) for x in candidates]
    x = candidates[int(np.argmin(costs))]
    if iterations:
        x = scipy.optimize.minimize(cost, x, method="L-BFGS-B", options={"maxiter": iterations}).x
        x = feasible(x)
    a, b = x.reshape(2, n, harmonics)
    return FourierTrajectory(names, center, a, b, period)


def condition_number(
    robot: WheeledRobot,
    trajectory: FourierTrajectory,
    times: np.ndarray,
    base: BaseParameters,
    pose: Mapping[str, float] | None = None,
) -> float:
    """Condition number of the column-scaled base regressor along ``trajectory`` at ``times``.

    Over the base parameters the joints' motion reaches (columns above 1e-8 of the largest);
    the base at rest at the centre pose, the pitch at its sampled value in ``pose`` (or 0).
    """
    layout = robot.layout
    rows = []
    for t in times:
        qj, qdj, qddj = trajectory(t)
        coordinates = dict(pose or {})
        coordinates.update(zip(trajectory.joints, qj, strict=True))
        q = robot.on_ground(robot.configuration(coordinates))
        u, udot = np.zeros(robot.n_speeds), np.zeros(robot.n_speeds)
        u[list(layout.joints)], udot[list(layout.joints)] = qdj, qddj
        rows.append(base.regressor(robot.regressor(q, u, udot)))
    W = np.vstack(rows)
    norms = np.linalg.norm(W, axis=0)
    live = norms > 1e-8 * norms.max()
    s = np.linalg.svd(W[:, live] / norms[live], compute_uv=False)
    return float(s[0] / max(s[-1], 1e-300))


BANDWIDTH = 20.0
"""Natural frequency [rad/s] of a rigid chassis's joint and base loops (critically damped)."""


class ExcitationController:
    r"""The joints tracking an excitation trajectory; the base balancing (a passive pitch) or driven (a rigid chassis).

    The base's excitation: a heading oscillation ``turn sin(2 pi t / turn_period)`` and a
    forward one ``drive sin(2 pi t / drive_period)`` along the starting heading, both ramped in as
    the joints (:meth:`FourierTrajectory._ramp`), so that the rotation about the vertical and the
    travel are excited too.

    * A balancing robot (``robot.layout.pitch``): wheel torques from
      :class:`~krang_dyn.control.balance.BalanceController`'s LQR at ``pose`` (by default the
      trajectory's centre; it holds the pitch and tracks the base's oscillations); joint torques: its gravity
      compensation and PD, with the target and rate of the trajectory at ``t``:
      ``tau_j = Q_j(q) + k_p (q_ref(t) - q_j) + k_d (qdot_ref(t) - u_j)``.
    * A rigid chassis (no pitch, every speed actuated: TIAGo): a computed torque on the
      robot's model, the torques of :meth:`~krang_dyn.model.robot.WheeledRobot.inverse_dynamics` at
      the accelerations :math:`\ddot r - \omega^2 e - 2 \omega \dot e` of the base (:math:`e` the
      distance to the target point along the heading and the heading error, :math:`\dot e` their
      rates' errors, :math:`\ddot r` the oscillations' accelerations) and
      :math:`\ddot q_{ref} + \omega^2 (q_{ref} - q) + 2 \omega (\dot q_{ref} - \dot q)` of the
      joints: every error a critically damped second-order system of natural frequency
      :math:`\omega` = :data:`BANDWIDTH` on the model.  The model's inertia couples the loops: a
      joint-space PD with gravity compensation alone leaves TIAGo's wrist, whose own inertia is
      tiny, errors larger than its excursion as the base and the arm accelerate.

    Args:
        robot: the robot, balancing or on a rigid chassis (a free heading either way).
        trajectory: a :class:`FourierTrajectory` of ``robot.layout.joints``.
        period: the control period [s].
        turn: amplitude [rad] of the heading oscillation; 0 for none.  turn_period: its period [s].
        drive: amplitude [m] of the forward oscillation; 0 for none.  drive_period: its period [s].
        pose: a balancing robot's joint coordinates the balance controller is designed at (default
            the trajectory's centre).  Upkie's legs apart (contact points more than
            :data:`~krang_dyn.model.speed_choice.SET_ASIDE_TOLERANCE` apart fore-aft) lock its
            heading, and the LQR designed there has the locked heading's eigenvalue 1, which
            ``BalanceController`` refuses: design it at the mirror-symmetric stance instead.
        heading: whether a balancing robot's wheels hold the heading; False zeroes the LQR's heading
            and heading-rate columns (``turn`` must then be 0): where the heading is locked, that
            loop only squeezes the wheels against the ground.

    Attributes:
        start: the configuration a run starts from, shape ``(model.nq,)``: the balanced
            equilibrium at the trajectory's centre, or the centre pose on the ground.
        balance: the :class:`~krang_dyn.control.balance.BalanceController`, ``None`` on a rigid chassis.

    Raises:
        InvalidInputError: ``trajectory`` names other joints than ``robot.layout.joints``; an
            amplitude or period is not a finite number (a period > 0); the robot has no free
            heading, or a rigid chassis with a speed no motor drives; ``pose`` or ``heading=False``
            on a rigid chassis; ``turn`` with ``heading=False``.
        InvalidTypeError: ``robot`` or ``trajectory`` of the wrong type; an amplitude or period
            not a real number.
    """

    def __init__(
        self,
        robot: WheeledRobot,
        trajectory: FourierTrajectory,
        period: float = 2e-3,
        turn: float = 0.0,
        turn_period: float = 5.0,
        drive: float = 0.0,
        drive_period: float = 7.0,
        pose: Mapping[str, float] | None = None,
        heading: bool = True,
    ) -> None:
        if not isinstance(robot, WheeledRobot):
            raise InvalidTypeError("robot", "a WheeledRobot", type(robot).__name__)
        if not isinstance(trajectory, FourierTrajectory):
            raise InvalidTypeError("trajectory", "a FourierTrajectory", type(trajectory).__name__)
        names = tuple(robot.speed_names[k] for k in robot.layout.joints)
        if trajectory.joints != names:
            raise InvalidInputError("trajectory", f"joints {names}", repr(trajectory.joints))
        if robot.layout.heading is None:
            raise InvalidInputError("robot", "a free heading (a base on two wheels)", f"{robot.name!r}")
        turn, drive = checks.real(turn, "turn"), checks.real(drive, "drive")
        turn_period = checks.positive(turn_period, "turn_period")
        drive_period = checks.positive(drive_period, "drive_period")
        if turn and not heading:
            raise InvalidInputError("turn", "0 where the heading is not held (heading=False)", repr(turn))
        self.robot = robot
        self.trajectory = trajectory
        self.period = checks.positive(period, "period")
        self._joints = list(robot.layout.joints)
        self._torques = list(robot.layout.joint_torques)
        centre = dict(zip(names, trajectory.center, strict=True))
        self.balance: BalanceController | None = None
        if robot.layout.pitch is None:
            if pose is not None or not heading:
                raise InvalidInputError("pose, heading", "their defaults on a rigid chassis (no balance)", "given")
            self.start = robot.on_ground(robot.configuration(centre))
            rank = np.linalg.matrix_rank(robot.input_matrix(self.start))
            if rank < robot.n_speeds:  # the computed torque needs every speed's
                raise InvalidInputError(
                    "robot", f"a rigid chassis with every speed actuated ({robot.n_speeds})", f"{rank} actuated"
                )
        else:
            design = centre if pose is None else dict(checks.mapping(pose, "pose"))
            self.balance = BalanceController(robot, design, period=self.period)
            self.start = self.balance.equilibrium.q if pose is None else find_equilibrium(robot, centre).q
            if not heading:
                gains = self.balance.gains
                wheel = gains.wheel.copy()
                wheel[:, [WHEEL_STATES.index("psi"), WHEEL_STATES.index("psidot")]] = 0.0
                self.balance.gains = replace(gains, wheel=wheel)
            # the PD's targets relative to the balance controller's own (its pose, 0 where it gives none)
            self._targets = np.array([design.get(name, 0.0) for name in names])
        coordinates = robot.coordinates(self.start) if self.balance is None else self.balance.equilibrium.coordinates
        self._origin = tuple(float(coordinates[name]) for name in robot.position_coordinates)
        self._heading0 = float(coordinates[robot.heading_coordinate])
        self._turn = _oscillation(turn, turn_period, trajectory)
        self._drive = _oscillation(drive, drive_period, trajectory)
        if self.balance is not None:
            if turn or drive:
                self.balance.reference = self._reference
            return
        layout = robot.layout
        self._base = [layout.forward, layout.heading]
        self._rates = position_map(robot, self.start)[self._base]

    @property
    def equilibrium(self) -> Equilibrium:
        """The balance controller's equilibrium at its design pose (its ``q`` is :attr:`start` by default).

        Raises:
            InvalidInputError: a rigid chassis (no equilibrium to balance at).
        """
        if self.balance is None:
            pitch_name(self.robot)  # raises: a rigid chassis
        assert self.balance is not None
        return self.balance.equilibrium

    def _target(self, t: float) -> tuple[tuple[float, float], tuple[float, float, float], tuple[float, float, float]]:
        """The base's target point [m], its (distance, speed, acceleration) and the heading's at ``t`` [s]."""
        drive, turn = self._drive(t), self._turn(t)
        x, y = self._origin
        if drive[0]:
            x, y = x + drive[0] * math.cos(self._heading0), y + drive[0] * math.sin(self._heading0)
        return (x, y), drive, (self._heading0 + turn[0], turn[1], turn[2])

    def _reference(self, t: float) -> Reference:
        """The balance controller's reference at ``t`` [s]: the base's oscillations."""
        position, drive, heading = self._target(t)
        return Reference(position=position, heading=heading[0], speed=drive[1], heading_rate=heading[1])

    def __call__(self, t: float, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Torques ``(n_torques,)`` [N m] at ``t`` [s], ``q``, ``u``."""
        q_ref, qd_ref, qdd_ref = self.trajectory(t)
        if self.balance is not None:
            tau = self.balance(t, q, u)
            gains = self.balance.gains.joints
            tau[self._torques] += gains.kp * (q_ref - self._targets) + gains.kd * qd_ref
            return tau
        robot = self.robot
        q = robot.check_configuration(q)
        u = checks.vector(u, robot.n_speeds, "u")
        (x_ref, y_ref), drive, heading_ref = self._target(t)
        heading = robot.coordinate(q, robot.heading_coordinate)
        x, y = (robot.coordinate(q, name) for name in robot.position_coordinates)
        error = np.array(
            [(x - x_ref) * math.cos(heading) + (y - y_ref) * math.sin(heading), wrap_angle(heading - heading_ref[0])]
        )
        rate_error = self._rates @ u - (drive[1], heading_ref[1])
        angles = np.array([robot.coordinate(q, name) for name in self.trajectory.joints])
        w = BANDWIDTH
        udot = np.zeros(robot.n_speeds)
        udot[self._base] = np.array([drive[2], heading_ref[2]]) - w**2 * error - 2 * w * rate_error
        udot[self._joints] = qdd_ref + w**2 * (q_ref - angles) + 2 * w * (qd_ref - u[self._joints])
        return robot.inverse_dynamics(q, u, udot).torques


def _oscillation(
    amplitude: float, period: float, trajectory: FourierTrajectory
) -> Callable[[float], tuple[float, float, float]]:
    """``t -> (value, rate, acceleration)`` of ``amplitude s(t) sin(2 pi t / period)``, ``s`` the trajectory's ramp."""
    w = 2 * np.pi / period

    def at(t: float) -> tuple[float, float, float]:
        if not amplitude:
            return 0.0, 0.0, 0.0
        s, ds, dds = trajectory._ramp(t)
        sin, cos = np.sin(w * t), np.cos(w * t)
        return (
            amplitude * s * sin,
            amplitude * (ds * sin + s * w * cos),
            amplitude * (dds * sin + 2 * ds * w * cos - s * w**2 * sin),
        )

    return at
