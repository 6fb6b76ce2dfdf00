"""The result of a run and its one file schema (``.npz``; ``.csv`` for spreadsheets).

:data:`SERIES` lists every time series once: its name, the columns it has and
how they are named.  :meth:`SimulationResult.save_npz`, :meth:`~SimulationResult.save_csv`,
:func:`load_result` and the viewer (:func:`krang_dyn.viz.playback.load_result`)
all read it from there.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from krang_dyn import checks
from krang_dyn.errors import InvalidInputError
from krang_dyn.sim.events import EVENT_KINDS, Event

SCHEMA = "krang-dyn simulation result"
SCHEMA_VERSION = 3
"""Written into every ``.npz`` (``schema``, ``schema_version``); :func:`load_result` refuses other files."""

AXES = ("x", "y", "z")


@dataclass(frozen=True)
class Series:
    """One time series of the schema.

    Attributes:
        name: attribute of :class:`SimulationResult` and key in the ``.npz``.
        columns: what its columns are: ``""`` (shape ``(N,)``), ``"nq"``
            (configuration entries, not in the CSV), ``"coordinates"``,
            ``"speeds"``, ``"torques"``, ``"axes"`` (x, y, z) or ``"wheels"`` (one per wheel,
            named ``wheel_names``).
        unit: SI unit, for the reader.
    """

    name: str
    columns: str
    unit: str


SERIES = (
    Series("t", "", "s"),
    Series("q", "nq", "Pinocchio configuration"),
    Series("coordinates", "coordinates", "m or rad"),
    Series("u", "speeds", "m/s or rad/s"),
    Series("tau", "torques", "N m"),
    Series("kinetic", "", "J"),
    Series("potential", "", "J"),
    Series("work_actuators", "", "J"),
    Series("work_external", "", "J"),
    Series("com", "axes", "m"),
    Series("normal", "wheels", "N"),
    Series("longitudinal", "wheels", "N"),
    Series("lateral", "wheels", "N"),
    Series("friction_ratio", "wheels", "1"),
    Series("contact_drift", "", "m"),
    Series("external_force", "axes", "N"),
)
NAMES = ("coordinate_names", "speed_names", "torque_names", "wheel_names")


@dataclass
class SimulationResult:
    """Time series of a run: ``N`` samples, one every ``dt``.

    The times are ``t``, the last one at ``duration`` or where the run stopped.

    Attributes:
        t: shape ``(N,)`` [s].
        q: configurations, shape ``(N, model.nq)``.
        coordinates: shape ``(N, n_coordinates)``, columns ``coordinate_names``
            (angles unwrapped in time, so wheel angles and heading accumulate).
        u: speeds, shape ``(N, n_speeds)``.
        tau: torques applied from each sample on, shape ``(N, n_torques)`` [N m].
        kinetic, potential: Pinocchio's kinetic (``0.5 u^T A u``) and potential energy [J], shape ``(N,)``.
        work_actuators: ``int u^T B tau dt`` since the start [J], shape ``(N,)``.
        work_external: work of the external wrenches (and the environment's) since the start [J], ``(N,)``.
        com: total centre of mass, world, shape ``(N, 3)`` [m].
        normal, longitudinal, lateral: the ground's force on each wheel (columns
            ``wheel_names``) at its contact point, shape ``(N, n_wheels)`` [N]: along world z,
            the wheel's forward and lateral directions (``robot.contact_forces``; on a
            two-wheeled base the heading frame, the lateral total split by load).
        friction_ratio: ``|tangential| / normal``, shape ``(N, n_wheels)`` (``inf`` on lift-off).
        contact_drift: the largest contact height [m] put back to zero after the step that
            ended at each sample (``robot.core.constrain``; 0 on a two-wheeled base), shape ``(N,)``.
        external_force: sum of the external forces, world, shape ``(N, 3)`` [N].
        environment_wrenches: frame name -> shape ``(N, 6)``, the environment elements'
            wrenches on that frame (force [N]; torque [N m], world axes, at the frame origin),
            summed over elements.
        events: the :class:`~krang_dyn.sim.events.Event` list, in time order.
        coordinate_names, speed_names, torque_names: column names.
        wheel_names: the wheels' columns: ``("left", "right")`` on a two-wheeled base, else
            the wheel joints' names.
        duration: the simulated time that was asked for [s].
        wall_time: seconds of computing; ``method``: the integrator.
    """

    t: np.ndarray
    q: np.ndarray
    coordinates: np.ndarray
    u: np.ndarray
    tau: np.ndarray
    kinetic: np.ndarray
    potential: np.ndarray
    work_actuators: np.ndarray
    work_external: np.ndarray
    com: np.ndarray
    normal: np.ndarray
    longitudinal: np.ndarray
    lateral: np.ndarray
    friction_ratio: np.ndarray
    contact_drift: np.ndarray
    external_force: np.ndarray
    coordinate_names: tuple[str, ...]
    speed_names: tuple[str, ...]
    torque_names: tuple[str, ...]
    wheel_names: tuple[str, ...]
    events: list[Event] = field(default_factory=list)
    environment_wrenches: dict[str, np.ndarray] = field(default_factory=dict)
    duration: float = math.nan
    wall_time: float = 0.0
    method: str = "rk4"

    @property
    def ok(self) -> bool:
        """``True`` if no event happened: the rolling model held for the whole run."""
        return not self.events

    @property
    def stopped(self) -> bool:
        """``True`` if the run ended before ``duration`` (at an event that stops it)."""
        return bool(self.t[-1] < self.duration - 1e-12 * max(1.0, self.duration))

    @property
    def energy(self) -> np.ndarray:
        """Total mechanical energy [J], shape ``(N,)``."""
        return self.kinetic + self.potential

    @property
    def energy_balance_error(self) -> np.ndarray:
        """``E - E_0 - W_actuators - W_external`` [J], shape ``(N,)``: zero for exact integration."""
        return self.energy - self.energy[0] - self.work_actuators - self.work_external

    def explain(self) -> str:
        """One line per event (``"ok"`` if there is none), for a person."""
        if not self.events:
            return "ok: the rolling model held for the whole run"
        lines = [f"{e.kind} at t = {e.t:.4f} s: {e.detail}" for e in self.events]
        if self.stopped:
            lines.append(f"the run stopped at t = {self.t[-1]:.4f} s of {self.duration:.4f} s")
        return "\n".join(lines)

    def coordinate(self, name: str) -> np.ndarray:
        """One coordinate's time series, shape ``(N,)``."""
        checks.choice(name, self.coordinate_names, "name")
        return self.coordinates[:, self.coordinate_names.index(name)]

    def speed(self, name: str) -> np.ndarray:
        """One speed's time series, shape ``(N,)``."""
        checks.choice(name, self.speed_names, "name")
        return self.u[:, self.speed_names.index(name)]

    # -- files ---------------------------------------------------------------------------

    def save_npz(self, path: str | Path) -> Path:
        """Write the result to ``path`` and return the path written.

        ``.npz`` is appended if missing, as numpy does.  Read it back with :func:`load_result`.
        """
        path = Path(path)
        if path.suffix != ".npz":
            path = path.with_name(path.name + ".npz")
        path.parent.mkdir(parents=True, exist_ok=True)
        arrays: dict[str, Any] = {series.name: getattr(self, series.name) for series in SERIES}
        arrays.update({name: np.array(getattr(self, name), dtype=str) for name in NAMES})
        frames = sorted(self.environment_wrenches)
        arrays["environment_frames"] = np.array(frames, dtype=str)
        arrays["environment_wrenches"] = (np.stack([self.environment_wrenches[f] for f in frames]) if frames
                                          else np.zeros((0, len(self.t), 6)))
        arrays["events"] = np.array([(e.kind, e.t, e.detail, e.subject, e.value) for e in self.events],
                                    dtype=_EVENT_DTYPE)
        np.savez_compressed(path, schema=SCHEMA, schema_version=SCHEMA_VERSION, duration=self.duration,
                            wall_time=self.wall_time, method=self.method, **arrays)
        return path

    def save_csv(self, path: str | Path) -> Path:
        """Write one row per sample, named columns (speeds prefixed ``u_``), to ``path``; returns it."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        columns = {}
        for series in SERIES:
            if series.columns == "nq":
                continue
            values = getattr(self, series.name)
            if values.ndim == 1:
                columns[series.name] = values
            else:
                for label, column in zip(_column_labels(self, series), values.T, strict=True):
                    columns[label] = column
        columns["energy"] = self.energy
        with path.open("w", newline="") as stream:
            writer = csv.writer(stream)
            writer.writerow(columns)
            writer.writerows(np.column_stack(list(columns.values())).tolist())
        return path


_EVENT_DTYPE = [("kind", "U16"), ("t", float), ("detail", "U200"), ("subject", "U64"), ("value", float)]


def _column_labels(result: SimulationResult, series: Series) -> list[str]:
    if series.columns == "coordinates":
        return list(result.coordinate_names)
    if series.columns == "speeds":
        return [f"u_{name}" for name in result.speed_names]
    if series.columns == "torques":
        return list(result.torque_names)
    suffixes = AXES if series.columns == "axes" else result.wheel_names
    return [f"{series.name}_{suffix}" for suffix in suffixes]


def _width(series: Series, names: dict[str, tuple[str, ...]], nq: int) -> int | None:
    return {"": None, "nq": nq, "coordinates": len(names["coordinate_names"]),
            "speeds": len(names["speed_names"]), "torques": len(names["torque_names"]),
            "axes": 3, "wheels": len(names["wheel_names"])}[series.columns]


def load_result(path: str | Path) -> SimulationResult:
    """Read a result written by :meth:`SimulationResult.save_npz`.

    Raises:
        InvalidInputError: ``argument="path"``: no such file; not a readable ``.npz``
            (truncated, corrupted); another schema or version; an array missing, of the
            wrong shape or not finite where it must be.
    """
    path = Path(path)

    def refuse(expected: str, got: str) -> InvalidInputError:
        return InvalidInputError("path", expected, got, detail=str(path))

    if not path.is_file():
        raise refuse("an existing result file", "no file there")
    try:
        with np.load(path, allow_pickle=False) as archive:
            contents = {key: archive[key] for key in archive.files}
    except Exception as error:  # noqa: BLE001 -- damaged bytes make zipfile and numpy raise many kinds
        raise refuse("a readable .npz file", f"{type(error).__name__}: {error}") from None
    if str(contents.get("schema", "")) != SCHEMA or contents.get("schema_version", -1) != SCHEMA_VERSION:
        raise refuse(f"schema {SCHEMA!r} version {SCHEMA_VERSION}",
                     f"schema {str(contents.get('schema', 'none'))!r} "
                     f"version {contents.get('schema_version', 'none')}")
    required = [s.name for s in SERIES] + list(NAMES) + ["environment_frames", "environment_wrenches", "events",
                                                         "duration", "wall_time", "method"]
    missing = [key for key in required if key not in contents]
    if missing:
        raise refuse("every array of the schema", f"missing {missing}")
    try:
        names = {name: tuple(str(x) for x in _array(contents[name], name, 1, text=True)) for name in NAMES}
        t = _array(contents["t"], "t", 1)
        n = len(t)
        if n == 0 or (np.diff(t) <= 0).any() or not np.isfinite(t).all():
            raise ValueError("t must be a non-empty, finite, increasing series")
        q = _array(contents["q"], "q", 2)
        values: dict[str, Any] = {}
        for series in SERIES:
            array = _array(contents[series.name], series.name, 1 if series.columns == "" else 2)
            width = _width(series, names, q.shape[1])
            shape = (n,) if width is None else (n, width)
            if array.shape != shape:
                raise ValueError(f"{series.name} has shape {array.shape}, expected {shape}")
            values[series.name] = array
        frames = tuple(str(x) for x in _array(contents["environment_frames"], "environment_frames", 1, text=True))
        environment = _array(contents["environment_wrenches"], "environment_wrenches", 3)
        if environment.shape != (len(frames), n, 6):
            raise ValueError(f"environment_wrenches has shape {environment.shape}, expected {(len(frames), n, 6)}")
        events_array = contents["events"]
        if events_array.dtype.names != tuple(name for name, _ in _EVENT_DTYPE) or events_array.ndim != 1:
            raise ValueError(f"events has dtype {events_array.dtype}, expected {_EVENT_DTYPE}")
        events = [Event(str(e["kind"]), float(e["t"]), str(e["detail"]), str(e["subject"]), float(e["value"]))
                  for e in events_array]
        if any(e.kind not in EVENT_KINDS for e in events):
            raise ValueError(f"an event kind is not one of {EVENT_KINDS}")
        duration, wall_time = float(contents["duration"]), float(contents["wall_time"])
        method = str(contents["method"])
    except (ValueError, TypeError) as error:
        raise refuse(f"arrays of schema {SCHEMA!r}", str(error)) from None
    return SimulationResult(**values, coordinate_names=names["coordinate_names"], speed_names=names["speed_names"],
                            torque_names=names["torque_names"], wheel_names=names["wheel_names"], events=events,
                            environment_wrenches={f: environment[i] for i, f in enumerate(frames)},
                            duration=duration, wall_time=wall_time, method=method)


def _array(value: np.ndarray, name: str, ndim: int, text: bool = False) -> np.ndarray:
    if value.ndim != ndim:
        raise ValueError(f"{name} has {value.ndim} dimensions, expected {ndim}")
    if text:
        if value.dtype.kind != "U":
            raise ValueError(f"{name} must hold text, has dtype {value.dtype}")
        return value
    if value.dtype.kind not in "fi":
        raise ValueError(f"{name} must hold real numbers, has dtype {value.dtype}")
    return value.astype(np.float64, copy=False)
