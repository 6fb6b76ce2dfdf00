"""Verdicts of a balance run: recovered or not, and why.

:func:`balance_verdict` judges a :class:`~krang_dyn.sim.result.SimulationResult`
after a disturbance over ``[start, end]``; :func:`failure_verdict` gives the
same keys for a run whose simulation stopped.  Metrics (all floats or bools,
NaN where a time does not exist):

* ``recovered``: not fallen, no lift-off, no slip, and settled before the end;
* ``peak_pitch``: largest ``|pitch - upright_pitch|`` from the disturbance's start on [rad];
* ``settling_time``: from the disturbance's end until ``|pitch - upright_pitch|``
  stays within ``tolerance`` to the end of the run [s] (NaN: never settled);
* ``energy``: actuator energy ``int sum_i |tau_i omega_i| dt`` over the run [J]
  (``omega = B^T u``, the actuated joints' speeds), trapezoidal on the samples;
* ``fallen``, ``fall_time``: the pitch left ``upright_pitch +- fall_angle``;
* ``lift_off``, ``lift_off_time``: a wheel's normal force reached zero (the
  rolling model stops holding there);
* ``slip``, ``slip_time``: a wheel's ``|tangential| / normal`` exceeded ``mu``;
* ``diverged``, ``diverged_time``: the simulator's ``diverged`` event, or a
  simulation that raised (:func:`failure_verdict`).

Lift-off, slip and fall are found both from the recorded state (normal forces,
friction ratios, pitch) and from the simulator's own events of those kinds; the
earlier wins (:func:`_first_event`).  A run the simulator stopped early (any
stopping event, a joint limit included) is not ``recovered``.
"""

from __future__ import annotations

import math

import numpy as np

from krang_dyn import checks
from krang_dyn.analysis.equilibrium import pitch_name
from krang_dyn.analysis.ground_reactions import DEFAULT_FRICTION
from krang_dyn.model.robot import WheeledRobot
from krang_dyn.sim.result import SimulationResult
from krang_dyn.sweep.watch import RunStopped

NAN = float("nan")

METRICS = (
    "recovered",
    "peak_pitch",
    "settling_time",
    "energy",
    "fallen",
    "fall_time",
    "lift_off",
    "lift_off_time",
    "slip",
    "slip_time",
    "diverged",
    "diverged_time",
)
"""The verdict's keys, in table order."""


def _first_time(t: np.ndarray, mask: np.ndarray) -> float:
    hits = np.flatnonzero(mask)
    return float(t[hits[0]]) if hits.size else NAN


def _first_event(result: SimulationResult, kind: str, mask: np.ndarray) -> float:
    """First time of a ``kind`` event [s], or NaN.

    The earlier of the simulator's own events of that kind (located within the
    step) and the first recorded sample where ``mask`` holds.
    """
    times = [event.t for event in result.events if getattr(event, "kind", None) == kind]
    times.append(_first_time(result.t, mask))
    times = [time for time in times if not math.isnan(time)]
    return float(min(times)) if times else NAN


def actuator_energy(result: SimulationResult, robot: WheeledRobot) -> float:
    """``int sum_i |tau_i omega_i| dt`` [J], ``omega = B^T u`` (shape ``(N, n_torques)``), trapezoidal."""
    power = np.abs(result.tau * (result.u @ robot.input_matrix(result.q[0]))).sum(axis=1)
    return float(np.sum(0.5 * (power[1:] + power[:-1]) * np.diff(result.t)))


def balance_verdict(
    result: SimulationResult,
    robot: WheeledRobot,
    *,
    upright_pitch: float,
    start: float,
    end: float,
    tolerance: float = 0.02,
    fall_angle: float = 0.5,
    mu: float = DEFAULT_FRICTION,
) -> dict[str, float | bool]:
    """Judge a balance run disturbed over ``[start, end]`` [s] (see the module for the metrics).

    Args:
        result: the run.  robot: the simulated robot.
        upright_pitch: the robot's balancing pitch [rad], what it should return to.
        tolerance: settled band around ``upright_pitch`` [rad].
        fall_angle: pitch excursion counted as a fall [rad].
        mu: friction coefficient of the slip test.
    """
    upright_pitch = checks.real(upright_pitch, "upright_pitch")
    start, end = checks.real(start, "start"), checks.real(end, "end")
    tolerance = checks.positive(tolerance, "tolerance")
    fall_angle = checks.positive(fall_angle, "fall_angle")
    mu = checks.positive(mu, "mu")
    t = result.t
    error = np.abs(result.coordinate(pitch_name(robot)) - upright_pitch)
    fall_time = _first_event(result, "fall", error > fall_angle)
    lift_off_time = _first_event(result, "lift_off", np.asarray((result.normal <= 0.0).any(axis=1)))
    slip_time = _first_event(result, "slip", np.asarray((result.friction_ratio > mu).any(axis=1)))
    after = t >= start
    outside = np.flatnonzero((t >= end) & (error > tolerance))
    if outside.size == 0:
        settling_time = 0.0
    elif outside[-1] == t.size - 1:
        settling_time = NAN
    else:
        settling_time = float(t[outside[-1] + 1] - end)
    diverged_time = _first_event(result, "diverged", np.zeros(t.size, dtype=bool))
    fallen, lift_off, slip, diverged = (not math.isnan(x) for x in (fall_time, lift_off_time, slip_time, diverged_time))
    # A run the simulator stopped (any event that ends it, a joint limit included) did not recover.
    stopped = not getattr(result, "ok", True)
    return {
        "recovered": bool(not (fallen or lift_off or slip or diverged or stopped) and not math.isnan(settling_time)),
        "peak_pitch": float(error[after].max()) if after.any() else NAN,
        "settling_time": settling_time,
        "energy": actuator_energy(result, robot),
        "fallen": fallen,
        "fall_time": fall_time,
        "lift_off": lift_off,
        "lift_off_time": lift_off_time,
        "slip": slip,
        "slip_time": slip_time,
        "diverged": diverged,
        "diverged_time": diverged_time,
    }


def failure_verdict(error: RuntimeError) -> dict[str, float | bool]:
    """The verdict of a run whose simulation stopped: not recovered, and why.

    A :class:`~krang_dyn.sweep.watch.RunStopped` for a fall gives ``fallen``
    at its time; any other stop is ``diverged`` (at the error's ``t`` if it has
    one).  Events the run did not live to show are reported as not seen.
    """
    t = float(getattr(error, "t", NAN))
    fell = isinstance(error, RunStopped) and error.reason == "fall"
    return {
        "recovered": False,
        "peak_pitch": NAN,
        "settling_time": NAN,
        "energy": NAN,
        "fallen": fell,
        "fall_time": t if fell else NAN,
        "lift_off": False,
        "lift_off_time": NAN,
        "slip": False,
        "slip_time": NAN,
        "diverged": not fell,
        "diverged_time": NAN if fell else t,
    }
