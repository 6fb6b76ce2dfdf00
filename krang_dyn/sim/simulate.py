"""``simulate``: validate once, then step, record and watch for events.

Controllers are callables ``controller(t, q, u) -> tau`` (shape
``(n_torques,)``) sampled every ``control_period`` seconds and held in between
(zero-order hold).  External wrenches are ``{key: f(t) -> (6,)}`` with key an
end-effector side (``"left"``, ``"right"``) or any model frame (e.g.
``"torso"``): (force [N]; torque [N m]) in world axes at the frame origin.
Environment elements have ``wrenches(robot, t, q, u) -> {frame name: (6,)}``
in the same convention, evaluated at every integrator stage.

Every robot runs through the same loop: on a two-wheeled base the speed map
is constant; on the general path (wheels anywhere: Upkie, Centauro) it is
evaluated at every stage and each step ends by putting the wheels back on the
ground (:mod:`krang_dyn.sim.integrators`).

Every sample is watched for the events of :mod:`krang_dyn.sim.events`; by
default the first one ends the run, and the result keeps every sample up to
and including the one where it was detected (``result.ok`` is then ``False``).
Where ideal rolling cannot go on (:mod:`krang_dyn.sim.integrators`) the run ends with a
``slip`` event at that evaluation, whatever ``stop_on`` says; the result keeps the samples
before it.  Where the code the run calls (controller, wrench functions, environment)
raises or returns what the run cannot use, or the adaptive integrator fails, the run
ends with a :class:`~krang_dyn.errors.SimulationError` that carries the time, the
cause (chained) and the result up to the last good sample.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Collection, Mapping, Sequence
from typing import NamedTuple

import numpy as np

from krang_dyn import checks
from krang_dyn.analysis.ground_reactions import DEFAULT_FRICTION
from krang_dyn.errors import InvalidInputError, InvalidTypeError, RollingContactError, SimulationError
from krang_dyn.model.robot import WheeledRobot
from krang_dyn.sim import actuators
from krang_dyn.sim.events import (
    DEFAULT_STOP,
    EVENT_KINDS,
    ContactWatch,
    Event,
    FallWatch,
    JointLimitWatch,
    Watches,
    contact_loss,
    divergence,
    wheel_labels,
)
from krang_dyn.sim.integrators import (
    CallFailure,
    ContactLoss,
    Dynamics,
    WrenchFunction,
    adaptive_step,
    constrain,
    plain_rk4_step,
    rk4_step,
)
from krang_dyn.sim.recording import Recorder
from krang_dyn.sim.result import SimulationResult

Controller = Callable[[float, np.ndarray, np.ndarray], np.ndarray]

PROGRESS_AFTER = 3.0
"""Wall time [s] a run must be expected to exceed for a progress bar to appear (``progress=None``)."""
MAX_SAMPLES = 10_000_000
"""Largest number of samples a run may record (``duration / dt``): about 4 GB of series for Krang."""
DEFAULT_MAX_PITCH = math.pi / 2
"""Default pitch bound of a ``fall`` [rad]: the body lying flat."""
DEFAULT_MAX_SPEED = 1e3
"""Default speed beyond which a run has ``diverged`` [m/s or rad/s]."""
DEFAULT_DT = 1e-3
"""Step [s] of ``simulate(..., dt=None)`` without a control period or a controller's ``period``."""
CONTROL_PERIOD_STEP_ERROR = 1e-9
"""Bound [m] on the distance of Krang's balanced 2 s drive stepped at its 2 ms control period (or at
1 ms) from a tight adaptive run of the same (``tests/sim/test_stepping.py``)."""
ADAPTIVE_METHODS = ("RK45", "RK23", "DOP853", "Radau", "BDF", "LSODA")
"""The ``solve_ivp`` methods ``adaptive_method`` may name."""
GROUND_TOLERANCE = 1e-9
"""Largest contact height [m] of a starting configuration (``robot.on_ground`` leaves 1e-12)."""


def simulate(
    robot: WheeledRobot,
    q0: np.ndarray,
    u0: np.ndarray | None = None,
    duration: float = 1.0,
    dt: float | None = 1e-3,
    controller: Controller | None = None,
    control_period: float | None = None,
    wrenches: Mapping[str, WrenchFunction] | None = None,
    method: str = "rk4",
    rtol: float = 1e-9,
    atol: float = 1e-11,
    adaptive_method: str = "DOP853",
    mu: float = DEFAULT_FRICTION,
    limit_tolerance: float = 1e-3,
    progress: bool | None = None,
    *,
    environment: Sequence = (),
    stop_on: Collection[str] = DEFAULT_STOP,
    max_pitch: float = DEFAULT_MAX_PITCH,
    max_speed: float = DEFAULT_MAX_SPEED,
    torque_limits: np.ndarray | None = None,
) -> SimulationResult:
    """Simulate from ``(q0, u0)`` for ``duration`` seconds.

    Args:
        q0: initial configuration, shape ``(model.nq,)``, every wheel on the ground
            (``robot.on_ground``).  u0: initial speeds, shape ``(n_speeds,)`` (default zero).
        duration: simulated time [s], > 0.  The last step is shortened if
            ``duration`` is not a multiple of ``dt``, so the run ends at ``duration``.
        dt: step (``"rk4"``) or sample interval (``"adaptive"``) [s], > 0; also the
            recording interval.  ``None``: the control period (``control_period``, else the
            controller's ``period``, else :data:`DEFAULT_DT`): one RK4 step per held torque (no
            step straddles a change of it).  Krang's balance controller at 2 ms driving to
            0.5 m/s and turning for 2 s stays within :data:`CONTROL_PERIOD_STEP_ERROR` of a
            tight adaptive run (``tests/sim/test_stepping.py``; measured 1.9e-11 m, 2.5e-11 m
            with 1 ms steps) at half the cost of 1 ms steps.  A wrench that switches within a
            control period (a push) is sampled at the stages: there the error is first order in
            the step, 9.5e-5 m at 2 ms against 4.7e-5 m at 1 ms for the README's push.
        controller: ``(t, q, u) -> tau``; default: no torques.
        control_period: hold interval of the controller [s], a multiple of ``dt``;
            default the controller's own ``period`` attribute if it has one, else ``dt``.
        wrenches: ``{side or frame: f(t) -> (6,)}``, world-aligned at the frame origin.
        method: ``"rk4"`` or ``"adaptive"``; ``rtol``, ``atol``, ``adaptive_method``
            configure the latter (``solve_ivp``; the method one of :data:`ADAPTIVE_METHODS`
            or a ``scipy.integrate.OdeSolver`` subclass).
        mu: friction coefficient of the ``slip`` event and the recorded ratios.
        limit_tolerance: how far past a joint limit a coordinate must go to be
            an event [rad or m] (a joint held exactly at its limit does not chatter).
        progress: tqdm bar; ``None``: only if the run is expected to take more
            than :data:`PROGRESS_AFTER` seconds of wall time.
        environment: elements with ``wrenches(robot, t, q, u) -> {frame name: (6,)}``
            (world-aligned at the frame origin), evaluated at every stage and
            recorded in ``result.environment_wrenches``.
        stop_on: event kinds that end the run (default all of
            :data:`~krang_dyn.sim.events.EVENT_KINDS`); the others are only recorded.
            ``diverged`` always ends it.
        max_pitch: pitch magnitude of a ``fall`` [rad] (robots with ``robot.pitch_coordinate``).
            max_speed: speed of ``diverged``.
        torque_limits: saturating actuators, shape ``(n_torques,)`` [N m], each > 0 (``inf``:
            unlimited), e.g. :func:`~krang_dyn.sim.actuators.effort_limits` (the URDF's): the
            plant gets every controller output clipped to ``[-limits, limits]``, and that is
            what ``result.tau`` records.  Default: the controller's torques as they come.

    Raises:
        InvalidInputError, InvalidTypeError: an argument of the wrong shape, type or value;
            a ``q0`` whose wheels are off the ground, a ``u0`` off the rolling rows that carry
            force there (more than the core's ``impulse_tolerance``).
        SimulationError: the controller, a wrench function or an environment element raised
            (its exception is the ``__cause__``) or returned a value of the wrong shape, type
            or value (the cause an :class:`~krang_dyn.errors.InvalidInputError` naming it, with
            the time); or the adaptive integrator failed.  ``t`` is the time of the call,
            ``result`` the run up to the last good sample (``None`` if none was recorded).
    """
    if not isinstance(robot, WheeledRobot):
        raise InvalidTypeError("robot", "a WheeledRobot", type(robot).__name__)
    q = start_configuration(robot, q0, "q0")
    u = np.zeros(robot.n_speeds) if u0 is None else start_speeds(robot, q, u0, "u0")
    checks.choice(method, ("rk4", "adaptive"), "method")
    if not _is_ode_solver(adaptive_method):
        checks.choice(adaptive_method, ADAPTIVE_METHODS, "adaptive_method")
    if controller is not None and not callable(controller):
        raise InvalidTypeError("controller", "a callable (t, q, u) -> tau", type(controller).__name__)
    options = run_options(
        robot,
        duration,
        dt,
        getattr(controller, "period", None),
        control_period,
        mu,
        limit_tolerance,
        stop_on,
        max_pitch,
        max_speed,
    )
    duration, hold, mu, limit_tolerance, stopping, max_pitch, max_speed, times = options
    wrench_functions = _wrench_functions(robot, wrenches)
    environment = _environment(environment)
    rtol, atol = checks.positive(rtol, "rtol"), checks.positive(atol, "atol")
    saturation = None if torque_limits is None else actuators.torque_limits(robot, torque_limits)
    if progress is not None and not isinstance(progress, bool):
        raise InvalidTypeError("progress", "True, False or None", type(progress).__name__)

    dynamics = Dynamics(robot, wrench_functions, environment)
    recorder = watched_recorder(robot, options)
    labels = wheel_labels(robot)
    events = recorder.events
    work = external_work = drift = 0.0
    steps = len(times) - 1
    bar = None
    start = time.perf_counter()
    zero_tau = np.zeros(robot.n_torques)
    plain = method == "rk4" and dynamics.plain
    limit = max_speed * max_speed

    def end(event: Event) -> None:
        """End the run with ``event`` (found while stepping), unless a sample before it already ended it."""
        if not recorder.flush():
            events.append(event)

    sample_times = times.tolist()  # Python floats: the loop's time arithmetic is cheaper on them
    try:
        for i in range(steps + 1):
            t = sample_times[i]
            if i < steps and i % hold == 0:
                try:
                    tau = zero_tau if controller is None else controller(t, q.copy(), u.copy())
                    tau = checked_torques(tau, robot.n_torques, t)
                except Exception as error:  # the user's code raised, or returned what the run cannot use
                    raise CallFailure(t, "controller", error) from error
                dynamics.set_torques(tau if saturation is None else actuators.saturate(tau, saturation))
            try:
                stage = dynamics(t, q, u)
            except ContactLoss as loss:  # this state has no dynamics: the run ends before it
                if i == 0:
                    raise InvalidInputError("q0", "a start that ideal rolling can describe", str(loss.error)) from None
                end(contact_loss(loss.t, loss.error, labels))
                break
            if recorder.push(t, q, u, dynamics.tau, stage, work, external_work, drift) or i == steps:
                break
            h = sample_times[i + 1] - t
            try:
                if plain:
                    q_next, u_next, dw = plain_rk4_step(dynamics, q, u, h, stage)
                    de = 0.0
                elif method == "rk4":
                    q_next, u_next, dw, de, _ = rk4_step(dynamics, t, q, u, h, first=stage)
                else:
                    q_next, u_next, dw, de = adaptive_step(dynamics, t, q, u, h, adaptive_method, rtol, atol)
                speed_squared = u_next.dot(u_next)  # the divergence test, cheap where nothing diverges
                if not (speed_squared <= limit and math.isfinite(q_next.dot(q_next))):
                    diverged = divergence(sample_times[i + 1], q_next, u_next, max_speed)
                    if diverged is not None:  # keep the last finite sample; nothing non-finite reaches a check
                        end(diverged)
                        break
                if not plain:
                    q_next, u_next, drift = constrain(dynamics, t + h, q_next, u_next)
            except ContactLoss as loss:
                end(contact_loss(loss.t, loss.error, labels))
                break
            q, u = q_next, u_next
            work += dw
            external_work += de
            if bar is None and progress is not False and i == 49:
                expected = (time.perf_counter() - start) / 50 * steps
                if progress or expected > PROGRESS_AFTER:
                    from tqdm import tqdm

                    bar = tqdm(total=steps, initial=50, unit="step", desc="simulating", leave=False)
            elif bar is not None:
                bar.update(1)
    except (CallFailure, SimulationError) as failure:  # user code, or the adaptive integrator
        if recorder.flush():  # an event among the samples before it ended the run first
            return recorder.result(events, duration, time.perf_counter() - start, method)
        partial = recorder.result(events, duration, time.perf_counter() - start, method) if recorder.count else None
        if isinstance(failure, SimulationError):
            failure.result = partial
            raise
        raise SimulationError(failure.message, failure.t, partial) from failure.error
    finally:
        if bar is not None:
            bar.close()
    return recorder.result(events, duration, time.perf_counter() - start, method)


def _is_ode_solver(method) -> bool:
    """``True`` for a ``scipy.integrate.OdeSolver`` subclass, which ``solve_ivp`` also takes as its method."""
    if not isinstance(method, type):
        return False
    import scipy.integrate

    return issubclass(method, scipy.integrate.OdeSolver)


def _sample_times(duration: float, dt: float) -> np.ndarray:
    """``0, dt, 2 dt, ...`` and ``duration`` last (a shorter last interval if need be)."""
    ratio = duration / dt
    if ratio > MAX_SAMPLES:
        raise InvalidInputError("duration", f"at most {MAX_SAMPLES} steps of dt = {dt}", duration)
    steps = round(ratio)
    if abs(steps - ratio) <= 1e-9 * max(1.0, ratio) and steps >= 1:
        return np.arange(steps + 1) * dt
    full = math.floor(ratio)
    return np.append(np.arange(full + 1) * dt, duration)


class RunOptions(NamedTuple):
    """The checked options of a run (:func:`run_options`)."""

    duration: float
    hold: int
    mu: float
    limit_tolerance: float
    stopping: frozenset[str]
    max_pitch: float
    max_speed: float
    times: np.ndarray


def run_options(
    robot: WheeledRobot,
    duration,
    dt,
    controller_period,
    control_period,
    mu,
    limit_tolerance,
    stop_on,
    max_pitch,
    max_speed,
) -> RunOptions:
    """Check the options :func:`simulate` and :func:`~krang_dyn.sim.batch.simulate_batch` share.

    ``controller_period``: the controller's ``period`` attribute, or None.  ``hold`` is the
    number of steps a torque is held; ``times`` the sample times.
    """
    duration = checks.positive(duration, "duration")
    if dt is None:  # one step per control period
        dt = control_period if control_period is not None else controller_period or DEFAULT_DT
    dt = checks.positive(dt, "dt")
    if control_period is None:
        control_period = controller_period or dt
    control_period = checks.positive(control_period, "control_period")
    hold = round(control_period / dt)
    if hold < 1 or abs(hold * dt - control_period) > 1e-9 * control_period:
        raise InvalidInputError("control_period", f"a positive multiple of dt = {dt}", control_period)
    mu = checks.positive(mu, "mu")
    limit_tolerance = checks.real(limit_tolerance, "limit_tolerance")
    if limit_tolerance < 0:
        raise InvalidInputError("limit_tolerance", "a number >= 0", limit_tolerance)
    max_pitch, max_speed = checks.positive(max_pitch, "max_pitch"), checks.positive(max_speed, "max_speed")
    stopping = _stop_kinds(stop_on)
    return RunOptions(duration, hold, mu, limit_tolerance, stopping, max_pitch, max_speed, _sample_times(duration, dt))


def start_speeds(robot: WheeledRobot, q: np.ndarray, u0, name: str) -> np.ndarray:
    """``u0`` checked (on the rolling rows that carry force at ``q``, to the impulse tolerance), a copy.

    Raises:
        InvalidInputError: speeds of the wrong shape, or that ideal rolling would change with an impulse.
    """
    u = checks.vector(u0, robot.n_speeds, name).copy()
    try:
        robot.core.constrain(q, u)
    except RollingContactError as error:
        raise InvalidInputError(
            name, "speeds on the rolling rows (robot.admissible_speeds(q0, u0) puts them there)", str(error)
        ) from None
    return u


def start_configuration(robot: WheeledRobot, q0, name: str) -> np.ndarray:
    """``q0`` checked (every wheel on the ground), a copy.

    Raises:
        InvalidInputError: a configuration whose wheels are off the ground, or where they have no contact.
    """
    q = robot.check_configuration(q0, name).copy()
    try:
        heights = robot.contact_heights(q)
    except RollingContactError as error:
        raise InvalidInputError(name, "a configuration with every wheel on the ground", str(error)) from None
    if np.abs(heights).max() > GROUND_TOLERANCE:
        raise InvalidInputError(
            name,
            f"every wheel on the ground (contact heights within {GROUND_TOLERANCE} m; robot.on_ground puts them there)",
            f"contact heights {heights.tolist()} m",
        )
    return q


def watched_recorder(robot: WheeledRobot, options: RunOptions) -> Recorder:
    """A :class:`Recorder` for ``options.times`` with every watch of a run."""
    recorder = Recorder(robot, len(options.times))
    recorder.watches = Watches(
        ContactWatch(options.mu, wheel_labels(robot)),
        FallWatch(options.max_pitch),
        JointLimitWatch(robot, options.limit_tolerance),
        options.stopping,
        recorder.pitch,
    )
    return recorder


def checked_torques(tau, n: int, t: float) -> np.ndarray:
    """A controller's output ``tau`` at time ``t`` as a fresh float64 array of shape ``(n,)``.

    Raises:
        InvalidInputError, InvalidTypeError: of the wrong shape, type or value (with the time).
    """
    if type(tau) is np.ndarray and tau.shape == (n,) and tau.dtype == np.float64 and math.isfinite(tau.dot(tau)):
        return tau.copy()
    try:
        return checks.vector(tau, n, "controller output").copy()
    except InvalidInputError as error:
        raise type(error)(error.argument, error.expected, error.got, detail=f"at t = {t:.6g} s") from None


def _wrench_functions(robot: WheeledRobot, wrenches) -> list[tuple[int, str, WrenchFunction]]:
    if wrenches is None:
        return []
    checks.mapping(wrenches, "wrenches")
    resolved = []
    for key, function in wrenches.items():
        frame = robot.end_effector_frames.get(key, key)
        if not isinstance(frame, str) or not robot.model.existFrame(frame):
            raise InvalidInputError(
                "wrenches",
                f"keys that are end-effector sides {list(robot.end_effector_frames)} or frame names of the model",
                repr(key),
            )
        if not callable(function):
            raise InvalidTypeError(
                f"wrenches[{key!r}]", "a function of time returning shape (6,)", type(function).__name__
            )
        resolved.append((robot.model.getFrameId(frame), str(key), function))
    return resolved


def _environment(environment) -> list:
    if isinstance(environment, (str, bytes, Mapping)) or not isinstance(environment, Sequence):
        raise InvalidTypeError(
            "environment", "a sequence of elements with wrenches(robot, t, q, u)", type(environment).__name__
        )
    for k, element in enumerate(environment):
        if not callable(getattr(element, "wrenches", None)):
            raise InvalidTypeError(
                f"environment[{k}]", "an element with wrenches(robot, t, q, u)", type(element).__name__
            )
    return list(environment)


def _stop_kinds(stop_on) -> frozenset[str]:
    if isinstance(stop_on, str) or not isinstance(stop_on, Collection):
        raise InvalidTypeError("stop_on", f"a collection of event kinds from {EVENT_KINDS}", type(stop_on).__name__)
    unknown = [kind for kind in stop_on if kind not in EVENT_KINDS]
    if unknown:
        raise InvalidInputError("stop_on", f"event kinds from {EVENT_KINDS}", repr(unknown))
    return frozenset(stop_on) | {"diverged"}
