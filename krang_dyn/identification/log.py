r"""A log of motion for identification: ``t``, ``q``, ``u``, ``tau`` (and ``udot`` where known), and its accelerations.

Sources (:func:`read_log`): a :class:`~krang_dyn.sim.result.SimulationResult`; a result file
(``.npz`` of :meth:`~krang_dyn.sim.result.SimulationResult.save_npz`); a plain ``.npz`` with
arrays ``t`` ``(N,)``, ``q`` ``(N, nq)`` (or ``coordinates`` ``(N, n_coordinates)``), ``u``
``(N, n_speeds)``, ``tau`` ``(N, n_torques)`` and optionally ``udot`` ``(N, n_speeds)``; a CSV
with a header row as :meth:`~krang_dyn.sim.result.SimulationResult.save_csv` writes it: ``t``,
the coordinate names, ``u_<speed>``, the torque names, optionally ``udot_<speed>``.

**Differentiation.**  Where the log has no ``udot`` it is estimated in one of two ways:

- :class:`ZeroOrderHold` (the default of :func:`~.estimate.identify`): the torques are held
  from each sample to the next, as :func:`~krang_dyn.sim.simulate.simulate` records them and a
  digital controller commands them.  Inside a sample interval ``[t_k, t_k+1]`` the torque is
  the constant ``tau_k`` and the motion is smooth; the acceleration jumps only at the
  intervals' ends.  So each interval gives one sample at its midpoint: the configuration halfway
  (``pinocchio.interpolate``), ``u = (u_k + u_k+1) / 2``, ``udot = (u_k+1 - u_k) / (t_k+1 - t_k)``
  and ``tau = tau_k``.  The equation ``A udot + C u + Q = B tau`` holds there to second order in
  the interval (no filter reaches across a jump); ``N`` samples give ``N - 1``.
- :class:`Filter` (Savitzky-Golay) for torques sampled from a continuous signal: the
  accelerations are the first derivative of a Savitzky-Golay filter of ``u``
  (:func:`scipy.signal.savgol_filter`, a least-squares polynomial of degree ``order`` over
  ``window`` samples around each, ``mode="interp"`` at the ends), and ``u`` and ``tau`` are
  smoothed by the same filter (degree 0 derivative) so that the three series see the same
  window: the equation then holds for the window's averages to second order in its length.
  Across held torques' jumps it does not.

The filter needs samples uniform in time; the hold takes any increasing times.
"""

from __future__ import annotations

import csv
import os
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
import scipy.signal

from krang_dyn import checks
from krang_dyn.errors import InvalidInputError, InvalidTypeError
from krang_dyn.model.robot import WheeledRobot
from krang_dyn.sim.result import SimulationResult, load_result


@dataclass(frozen=True)
class Filter:
    """The Savitzky-Golay filter of the accelerations: ``window`` samples (odd), polynomial ``order``."""

    window: int = 21
    order: int = 4


@dataclass(frozen=True)
class ZeroOrderHold:
    """Torques held from each sample to the next: one sample per interval, at its midpoint (see the module)."""


Differentiation = Filter | ZeroOrderHold
"""How :func:`accelerations` estimates ``udot``."""


@dataclass(frozen=True)
class Log:
    """Samples of a motion.

    Attributes:
        t: times [s], shape ``(N,)``, increasing.
        q: configurations, shape ``(N, nq)``.
        u: speeds, shape ``(N, n_speeds)``.
        tau: actuator torques, shape ``(N, n_torques)`` [N m].
        udot: accelerations, shape ``(N, n_speeds)``, or None (then :func:`accelerations` estimates them).
    """

    t: np.ndarray
    q: np.ndarray
    u: np.ndarray
    tau: np.ndarray
    udot: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.t)

    def select(self, rows: np.ndarray | slice) -> Log:
        """The log of the samples ``rows``."""
        return Log(
            self.t[rows], self.q[rows], self.u[rows], self.tau[rows], None if self.udot is None else self.udot[rows]
        )


def read_log(robot: WheeledRobot, log: Any) -> Log:
    """``log`` (see the module) as a checked :class:`Log` of ``robot``.

    Raises:
        InvalidTypeError: ``log`` is none of the sources.
        InvalidInputError: a file that is missing or unreadable, an array of the wrong shape or not
            finite, times not increasing, a configuration off the manifold.
    """
    if isinstance(log, Log):
        arrays: dict[str, np.ndarray] = {k: v for k, v in vars(log).items() if v is not None}
    elif isinstance(log, SimulationResult):
        arrays = {"t": log.t, "q": log.q, "u": log.u, "tau": log.tau}
    elif isinstance(log, str | os.PathLike):
        path = Path(log)
        if not path.is_file():
            raise InvalidInputError("log", "an existing .npz or .csv file", str(path))
        arrays = _read_csv(robot, path) if path.suffix.lower() == ".csv" else _read_npz(path, robot)
    elif isinstance(log, dict):
        arrays = dict(log)
    else:
        raise InvalidTypeError(
            "log", "a SimulationResult, a Log, a dict of arrays or an .npz/.csv path", type(log).__name__
        )
    for key in ("t", "u", "tau"):
        if key not in arrays:
            raise InvalidInputError("log", f"an array {key!r}", f"keys {sorted(arrays)}")
    if "q" not in arrays:
        if "coordinates" not in arrays:
            raise InvalidInputError("log", "an array 'q' or 'coordinates'", f"keys {sorted(arrays)}")
        coordinates = np.asarray(arrays["coordinates"], dtype=float)
        names = robot.coordinate_names
        if coordinates.ndim != 2 or coordinates.shape[1] != len(names):
            raise InvalidInputError("log['coordinates']", f"shape (N, {len(names)})", f"shape {coordinates.shape}")
        arrays["q"] = np.array([robot.configuration(dict(zip(names, row, strict=True))) for row in coordinates])
    t = np.asarray(arrays["t"], dtype=float)
    if t.ndim != 1 or len(t) < 2:
        raise InvalidInputError("log['t']", "shape (N,), N >= 2", f"shape {t.shape}")
    n = len(t)
    checks.vector(t, n, "log['t']")
    if not (np.diff(t) > 0).all():
        raise InvalidInputError("log['t']", "increasing times", "a step <= 0")
    q = checks.matrix(arrays["q"], (n, robot.model.nq), "log['q']")
    for i in range(0, n, max(1, n // 50)):
        robot.check_configuration(q[i], f"log['q'][{i}]")
    u = checks.matrix(arrays["u"], (n, robot.n_speeds), "log['u']")
    tau = checks.matrix(arrays["tau"], (n, robot.n_torques), "log['tau']")
    udot = arrays.get("udot")
    if udot is not None:
        udot = checks.matrix(udot, (n, robot.n_speeds), "log['udot']")
    return Log(t, q, u, tau, udot)


def _read_npz(path: Path, robot: WheeledRobot) -> dict[str, np.ndarray]:
    try:
        with np.load(path, allow_pickle=False) as contents:
            files = set(contents.files)
            if "schema" in files:  # a simulation result file: its own reader and checks
                result = load_result(path, robot.model)
                return {"t": result.t, "q": result.q, "u": result.u, "tau": result.tau}
            return {key: np.asarray(contents[key]) for key in files}
    except (OSError, ValueError) as error:
        raise InvalidInputError("log", "a readable .npz file", str(path), detail=str(error)) from error


def _read_csv(robot: WheeledRobot, path: Path) -> dict[str, np.ndarray]:
    with path.open(newline="", encoding="utf-8") as stream:
        rows = list(csv.reader(stream))
    if len(rows) < 3:
        raise InvalidInputError("log", "a CSV file with a header and >= 2 rows", f"{len(rows)} rows in {path}")
    header, body = rows[0], rows[1:]
    try:
        table = np.array(body, dtype=float)
    except ValueError as error:
        raise InvalidInputError("log", "numbers below the CSV header", str(path), detail=str(error)) from error
    index = {name: i for i, name in enumerate(header)}

    def columns(names: list[str], required: bool = True) -> np.ndarray | None:
        missing = [name for name in names if name not in index]
        if missing:
            if required:
                raise InvalidInputError("log", f"CSV columns {missing}", f"header {header}")
            return None
        return table[:, [index[name] for name in names]]

    arrays = {
        "t": table[:, index["t"]] if "t" in index else columns(["t"]),
        "coordinates": columns(list(robot.coordinate_names)),
        "u": columns([f"u_{name}" for name in robot.speed_names]),
        "tau": columns(list(robot.torque_names)),
    }
    udot = columns([f"udot_{name}" for name in robot.speed_names], required=False)
    if udot is not None:
        arrays["udot"] = udot
    return arrays  # type: ignore[return-value]


def accelerations(log: Log, filter: Differentiation = ZeroOrderHold(), robot: WheeledRobot | None = None) -> Log:
    """``log`` with ``udot``: kept if given, else estimated by ``filter`` (see the module).

    Args:
        log: the samples.
        filter: :class:`ZeroOrderHold` (the default, as :func:`~.estimate.identify`'s; then
            ``robot`` is needed, for the midpoints on its configuration manifold) or :class:`Filter`.
        robot: the robot of ``log``.

    Returns:
        Where ``udot`` is estimated, a log of ``N - 1`` interval midpoints (:class:`ZeroOrderHold`)
        or of the ``N`` samples with ``u`` and ``tau`` replaced by the filter's smoothed values
        (:class:`Filter`).

    Raises:
        InvalidInputError: fewer than 2 samples; for :class:`Filter` non-uniform sample times, a
            window longer than the log or not odd, an order not below the window;
            :class:`ZeroOrderHold` without ``robot``.
        InvalidTypeError: ``filter`` is neither.
    """
    if log.udot is not None:
        return log
    if not isinstance(filter, Filter | ZeroOrderHold):
        raise InvalidTypeError("filter", "a Filter or a ZeroOrderHold", type(filter).__name__)
    if len(log) < 2:
        raise InvalidInputError("log", "at least 2 samples to differentiate", f"{len(log)}")
    steps = np.diff(log.t)
    if isinstance(filter, ZeroOrderHold):  # each interval its own step: any increasing times
        if robot is None:
            raise InvalidInputError("robot", "the log's WheeledRobot (ZeroOrderHold's midpoints)", "None")
        model = robot.model
        q = np.array([pin.interpolate(model, a, b, 0.5) for a, b in zip(log.q[:-1], log.q[1:], strict=True)])
        return Log(
            0.5 * (log.t[1:] + log.t[:-1]),
            q,
            0.5 * (log.u[1:] + log.u[:-1]),
            log.tau[:-1].copy(),
            np.diff(log.u, axis=0) / steps[:, None],
        )
    dt = float(steps.mean())
    if np.abs(steps - dt).max() > 1e-6 * dt:
        raise InvalidInputError("log['t']", "uniform sample times (the filter assumes them)", "varying steps")
    window, order = filter.window, filter.order
    if not isinstance(window, int) or window % 2 == 0 or window < 3 or window > len(log):
        raise InvalidInputError("filter.window", f"an odd int in [3, {len(log)}]", repr(window))
    if not isinstance(order, int) or not 1 <= order < window:
        raise InvalidInputError("filter.order", f"an int in [1, {window - 1}]", repr(order))
    udot = scipy.signal.savgol_filter(log.u, window, order, deriv=1, delta=dt, axis=0)
    u = scipy.signal.savgol_filter(log.u, window, order, axis=0)
    tau = scipy.signal.savgol_filter(log.tau, window, order, axis=0)
    return replace(log, u=u, tau=tau, udot=udot)
