r"""A log of motion for identification: ``t``, ``q``, ``u``, ``tau`` (and ``udot`` where known), and its accelerations.

Sources (:func:`read_log`): a :class:`~krang_dyn.sim.result.SimulationResult`; a result file
(``.npz`` of :meth:`~krang_dyn.sim.result.SimulationResult.save_npz`); a plain ``.npz`` with
arrays ``t`` ``(N,)``, ``q`` ``(N, nq)`` (or ``coordinates`` ``(N, n_coordinates)``), ``u``
``(N, n_speeds)``, ``tau`` ``(N, n_torques)`` and optionally ``udot`` ``(N, n_speeds)``; a CSV
with a header row as :meth:`~krang_dyn.sim.result.SimulationResult.save_csv` writes it: ``t``,
the coordinate names, ``u_<speed>``, the torque names, optionally ``udot_<speed>``.

**The filter.**  Without ``udot`` the accelerations are the first derivative of a
Savitzky-Golay filter of ``u`` (:func:`scipy.signal.savgol_filter`, a least-squares polynomial
of degree ``order`` over ``window`` samples around each, ``mode="interp"`` at the ends), and
``u`` and ``tau`` are smoothed by the same filter (degree 0 derivative) so that the three
series see the same window: the equation ``A udot + C u + Q = B tau`` then holds for the
window's averages to second order in its length.  The samples must be uniform in time.
"""

from __future__ import annotations

import csv
import os
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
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


def accelerations(log: Log, filter: Filter = Filter()) -> Log:
    """``log`` with ``udot`` (kept if given, else the Savitzky-Golay derivative of ``u``; see the module).

    Where it is estimated, ``u`` and ``tau`` are replaced by the same filter's smoothed values.

    Raises:
        InvalidInputError: non-uniform sample times, a window longer than the log or not odd,
            an order not below the window.
    """
    if log.udot is not None:
        return log
    window, order = filter.window, filter.order
    if not isinstance(window, int) or window % 2 == 0 or window < 3 or window > len(log):
        raise InvalidInputError("filter.window", f"an odd int in [3, {len(log)}]", repr(window))
    if not isinstance(order, int) or not 1 <= order < window:
        raise InvalidInputError("filter.order", f"an int in [1, {window - 1}]", repr(order))
    steps = np.diff(log.t)
    dt = float(steps.mean())
    if np.abs(steps - dt).max() > 1e-6 * dt:
        raise InvalidInputError("log['t']", "uniform sample times (the filter assumes them)", "varying steps")
    udot = scipy.signal.savgol_filter(log.u, window, order, deriv=1, delta=dt, axis=0)
    u = scipy.signal.savgol_filter(log.u, window, order, axis=0)
    tau = scipy.signal.savgol_filter(log.tau, window, order, axis=0)
    return replace(log, u=u, tau=tau, udot=udot)
