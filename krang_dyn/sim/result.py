"""The result of a run and its one file schema (``.npz``; the same as a table, ``.parquet``; ``.csv`` for spreadsheets).

:data:`SERIES` lists every time series once: its name, the columns it has and
how they are named.  :meth:`SimulationResult.save_npz`, :meth:`~SimulationResult.to_dataframe`,
:meth:`~SimulationResult.save_parquet`, :meth:`~SimulationResult.save_csv`,
:func:`load_result` (``.npz`` and ``.parquet``) and the viewer
(:func:`krang_dyn.viz.playback.load_result`) all read it from there.
"""

from __future__ import annotations

import csv
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from krang_dyn import checks, extras
from krang_dyn.errors import InvalidInputError, InvalidTypeError
from krang_dyn.files import atomic_write
from krang_dyn.model.rolling_base import NORMALIZATION_TOLERANCE
from krang_dyn.sim.events import EVENT_KINDS, Event

SCHEMA = "krang-dyn simulation result"
SCHEMA_VERSION = 3
"""Written into every ``.npz`` (``schema``, ``schema_version``); :func:`load_result` refuses other files.

What a file may hold is what :meth:`SimulationResult.save_npz` writes and :func:`load_result`
reads, the same checks both ways (:func:`check_result`): every series of :data:`SERIES` finite
(``friction_ratio`` may be ``+inf``, on lift-off), one ground-force column per wheel of
``wheel_names``, times increasing up to ``duration``, names and events' texts of any length
(written at their own width, never cut), without NUL characters (NumPy's text arrays would
drop trailing ones)."""

AXES = ("x", "y", "z")
WRENCH = ("fx", "fy", "fz", "mx", "my", "mz")
"""Column suffixes of a wrench (force [N]; torque [N m]) in the table."""
PARQUET_METADATA = b"krang_dyn.result"
"""Key of the JSON with everything of a result that is not a column, in a Parquet file's metadata."""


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

    def save_npz(self, path: str | os.PathLike) -> Path:
        """Write the result to ``path`` and return the path written.

        ``.npz`` is appended if missing, as numpy does.  Read it back with :func:`load_result`:
        every array and text comes back equal.  The file is replaced atomically
        (:func:`krang_dyn.files.atomic_write`): a failed save (a full disk, say) leaves the
        file that was there.

        Raises:
            InvalidTypeError: ``path`` is not a path (``None``, a number, ...).
            InvalidInputError: ``path`` is a folder; or the result holds what a file may not
                (see :data:`SCHEMA_VERSION`), ``argument`` naming the field.
        """
        path = result_path(path)
        if path.suffix != ".npz":
            path = result_path(path.with_name(path.name + ".npz"))
        check_result(self)
        path.parent.mkdir(parents=True, exist_ok=True)
        arrays: dict[str, Any] = {series.name: getattr(self, series.name) for series in SERIES}
        arrays.update({name: np.array(getattr(self, name), dtype=str) for name in NAMES})
        frames = list(self.environment_wrenches)
        arrays["environment_frames"] = np.array(frames, dtype=str)
        arrays["environment_wrenches"] = (
            np.stack([self.environment_wrenches[f] for f in frames]) if frames else np.zeros((0, len(self.t), 6))
        )
        arrays["events"] = np.array(
            [(e.kind, e.t, e.detail, e.subject, e.value) for e in self.events], dtype=_event_dtype(self.events)
        )
        with atomic_write(path) as stream:
            np.savez_compressed(
                stream,
                schema=SCHEMA,
                schema_version=SCHEMA_VERSION,
                duration=self.duration,
                wall_time=self.wall_time,
                method=self.method,
                **arrays,
            )
        return path

    def save_csv(self, path: str | os.PathLike) -> Path:
        """Write one row per sample, named columns (speeds prefixed ``u_``), to ``path``; returns it.

        Replaced atomically, as :meth:`save_npz`.

        Raises:
            InvalidTypeError, InvalidInputError: as :meth:`save_npz`.
        """
        path = result_path(path)
        check_result(self)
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
        with atomic_write(path, "w", newline="", encoding="utf-8") as stream:
            writer = csv.writer(stream)
            writer.writerow(columns)
            writer.writerows(np.column_stack(list(columns.values())).tolist())
        return path

    def to_dataframe(self) -> Any:
        """The result as a ``pandas.DataFrame``: one row per sample, one column per entry of every series.

        The columns, in :data:`SERIES` order: ``t`` [s]; ``q[0]`` ... ``q[nq-1]`` (Pinocchio's
        configuration); the coordinates by name; ``u_<speed>``; the torques by name; ``kinetic``,
        ``potential``, ``work_actuators``, ``work_external``; ``com_x`` ...; ``normal_left``,
        ``normal_right``, ...; ``external_force_x`` ...; then, for each frame of
        ``environment_wrenches``, ``environment[<frame>]_fx`` ... ``_mz``.  The CSV has the same
        names (without ``q`` and the environment).  What is not a column (the names, the events,
        ``duration``, ``wall_time``, ``method``, the schema) is in ``DataFrame.attrs``.  This is the
        table :meth:`save_parquet` writes.  Needs pandas (the ``sweep`` extra).

        Raises:
            MissingExtraError: pandas is not installed.
            InvalidInputError, InvalidTypeError: as :meth:`save_npz`; ``argument="names"`` when two
                columns would have one name (a coordinate named like a torque, say).
        """
        extras.require("sweep", "SimulationResult.to_dataframe", ("pandas",))
        import pandas as pd

        check_result(self)
        frame = pd.DataFrame(dict(_table_columns(self)))
        frame.attrs.update(_metadata(self))
        return frame

    def save_parquet(self, path: str | os.PathLike) -> Path:
        """Write :meth:`to_dataframe`'s table, and its ``attrs``, to ``path`` (Parquet); returns the path.

        ``.parquet`` is appended if missing.  Read it back with :func:`load_result` (every array and
        text equal, as from :meth:`save_npz`), or as a table with ``pandas.read_parquet`` or any
        Parquet reader.  Replaced atomically, as :meth:`save_npz`.  Needs pyarrow (the ``sweep`` extra).

        Raises:
            MissingExtraError: pyarrow is not installed.
            InvalidTypeError, InvalidInputError: as :meth:`to_dataframe`.
        """
        extras.require("sweep", "SimulationResult.save_parquet", ("pyarrow",))
        import pyarrow as pa
        import pyarrow.parquet as pq

        path = result_path(path)
        if path.suffix != ".parquet":
            path = result_path(path.with_name(path.name + ".parquet"))
        check_result(self)
        columns = _table_columns(self)
        table = pa.table(
            {label: column for label, column in columns},
            metadata={PARQUET_METADATA: json.dumps(_metadata(self)).encode()},
        )
        path.parent.mkdir(parents=True, exist_ok=True)
        with atomic_write(path) as stream:
            pq.write_table(table, stream)
        return path


_EVENT_FIELDS = ("kind", "t", "detail", "subject", "value")
_EVENT_TEXTS = ("kind", "detail", "subject")


def _event_dtype(events: list[Event]) -> list[tuple[str, Any]]:
    """The events' structured dtype, each text as wide as its longest (NumPy's texts have one width)."""

    def width(name: str) -> int:
        return max([1, *(len(getattr(event, name)) for event in events)])

    return [(name, f"U{width(name)}" if name in _EVENT_TEXTS else float) for name in _EVENT_FIELDS]


def _column_labels(result: SimulationResult, series: Series) -> list[str]:
    return _labels(series, {name: getattr(result, name) for name in NAMES}, len(result.q[0]))


def _labels(series: Series, names: dict[str, Any], nq: int) -> list[str]:
    """The table's (and the CSV's) column names of a series with columns (see :meth:`SimulationResult.to_dataframe`)."""
    if series.columns == "nq":
        return [f"{series.name}[{i}]" for i in range(nq)]
    if series.columns == "coordinates":
        return list(names["coordinate_names"])
    if series.columns == "speeds":
        return [f"u_{name}" for name in names["speed_names"]]
    if series.columns == "torques":
        return list(names["torque_names"])
    suffixes = AXES if series.columns == "axes" else names["wheel_names"]
    return [f"{series.name}_{suffix}" for suffix in suffixes]


def _environment_labels(frame: str) -> list[str]:
    return [f"environment[{frame}]_{suffix}" for suffix in WRENCH]


def _table_columns(result: SimulationResult) -> list[tuple[str, np.ndarray]]:
    """Every column of the table, in order; refused if two would have one name."""
    names = {name: getattr(result, name) for name in NAMES}
    columns: list[tuple[str, np.ndarray]] = []
    for series in SERIES:
        values = np.asarray(getattr(result, series.name), dtype=np.float64)
        if series.columns == "":
            columns.append((series.name, values))
        else:
            columns += zip(_labels(series, names, values.shape[1]), values.T, strict=True)
    for frame, wrench in result.environment_wrenches.items():
        columns += zip(_environment_labels(frame), np.asarray(wrench, dtype=np.float64).T, strict=True)
    seen: set[str] = set()
    twice: set[str] = set()
    for label, _ in columns:
        (twice if label in seen else seen).add(label)
    if twice:
        raise InvalidInputError(
            "names", "coordinate, speed, torque and frame names that give distinct columns", f"{sorted(twice)} twice"
        )
    return columns


def _metadata(result: SimulationResult) -> dict[str, Any]:
    """What the table of a result does not hold in its columns (JSON-able)."""
    return {
        "schema": SCHEMA,
        "schema_version": SCHEMA_VERSION,
        "nq": int(np.shape(result.q)[1]),
        **{name: list(getattr(result, name)) for name in NAMES},
        "environment_frames": list(result.environment_wrenches),
        "events": [
            {"kind": e.kind, "t": float(e.t), "detail": e.detail, "subject": e.subject, "value": float(e.value)}
            for e in result.events
        ],
        "duration": float(result.duration),
        "wall_time": float(result.wall_time),
        "method": result.method,
    }


def _width(series: Series, names: dict[str, tuple[str, ...]], nq: int) -> int | None:
    return {
        "": None,
        "nq": nq,
        "coordinates": len(names["coordinate_names"]),
        "speeds": len(names["speed_names"]),
        "torques": len(names["torque_names"]),
        "axes": 3,
        "wheels": len(names["wheel_names"]),
    }[series.columns]


def load_result(path: str | os.PathLike, model: pin.Model | None = None) -> SimulationResult:
    """Read a result written by :meth:`SimulationResult.save_npz` or :meth:`~SimulationResult.save_parquet`.

    The format is told by the file's first bytes, not its name (Parquet's need pyarrow, the
    ``sweep`` extra); both hold the one schema and pass the same checks.

    Args:
        path: the ``.npz`` or ``.parquet`` file.
        model: the Pinocchio model the run was of, or ``None``; with it, ``q`` must have
            ``model.nq`` columns and every row be a configuration (its (cos, sin) pairs of unit norm).

    Raises:
        InvalidTypeError: ``argument="path"``: not a path (``None``, a number, ...).
        InvalidInputError: ``argument="path"``: no such file, a folder, not a readable ``.npz`` or
            Parquet file (truncated, corrupted), another schema or version, an array missing;
            ``argument="path['<field>']"``: that field of the wrong type, shape or content
            (not finite, not increasing, an unnormalized configuration: see :data:`SCHEMA_VERSION`).
        MissingExtraError: a Parquet file without pyarrow installed.
    """
    path = result_path(path)

    def refuse(expected: str, got: str) -> InvalidInputError:
        return InvalidInputError("path", expected, got, detail=str(path))

    if not path.is_file():
        raise refuse("an existing result file", "a folder" if path.is_dir() else "no file there")
    try:
        contents = _read_parquet(path, refuse) if is_parquet(path) else _read_npz(path, refuse)
        result = _from_arrays(contents)
        _check(result, model)
    except _Fault as fault:
        raise InvalidInputError(f"path[{fault.field!r}]", fault.expected, fault.got, detail=str(path)) from None
    return result


def is_parquet(path: Path) -> bool:
    """Whether the file at ``path`` starts as a Parquet file does (``PAR1``)."""
    with path.open("rb") as stream:
        return stream.read(4) == b"PAR1"


_REQUIRED = (
    [s.name for s in SERIES]
    + list(NAMES)
    + ["environment_frames", "environment_wrenches", "events", "duration", "wall_time", "method"]
)


def _read_npz(path: Path, refuse: Any) -> dict[str, np.ndarray]:
    """The arrays of a result ``.npz`` (its schema and version checked, none missing)."""
    try:
        with np.load(path, allow_pickle=False) as archive:
            contents = {key: archive[key] for key in archive.files}
    except Exception as error:  # noqa: BLE001 -- damaged bytes make zipfile and numpy raise many kinds
        raise refuse("a readable .npz file", f"{type(error).__name__}: {error}") from None
    schema, version = contents.get("schema"), contents.get("schema_version")
    if not (
        schema is not None
        and schema.shape == ()
        and schema.dtype.kind == "U"
        and str(schema) == SCHEMA
        and version is not None
        and version.shape == ()
        and version.dtype.kind in "iu"
        and int(version) == SCHEMA_VERSION
    ):
        raise refuse(
            f"schema {SCHEMA!r} version {SCHEMA_VERSION}",
            f"schema {'none' if schema is None else repr(schema.tolist())[:80]} "
            f"version {'none' if version is None else repr(version.tolist())[:40]}",
        )
    missing = [key for key in _REQUIRED if key not in contents]
    if missing:
        raise refuse("every array of the schema", f"missing {missing}")
    return contents


def _read_parquet(path: Path, refuse: Any) -> dict[str, np.ndarray]:
    """The arrays of a result Parquet file, as :func:`_read_npz` gives them (the table's columns stacked)."""
    extras.require("sweep", "load_result of a Parquet file", ("pyarrow",))
    import pyarrow.parquet as pq

    try:
        table = pq.read_table(path)
    except Exception as error:  # noqa: BLE001 -- damaged bytes make pyarrow raise many kinds
        raise refuse("a readable Parquet file", f"{type(error).__name__}: {error}") from None
    raw = (table.schema.metadata or {}).get(PARQUET_METADATA)
    try:
        meta = json.loads(raw) if raw is not None else None
    except ValueError:
        meta = None
    if not (
        isinstance(meta, dict)
        and meta.get("schema") == SCHEMA
        and meta.get("schema_version") == SCHEMA_VERSION
        and not isinstance(meta.get("schema_version"), bool)
    ):
        got = (
            f"schema {str(meta.get('schema', 'none'))[:80]!r} version {str(meta.get('schema_version'))[:40]}"
            if isinstance(meta, dict)
            else "no krang-dyn metadata"
        )
        raise refuse(f"schema {SCHEMA!r} version {SCHEMA_VERSION}", got)
    missing = [
        key
        for key in [*NAMES, "nq", "environment_frames", "events", "duration", "wall_time", "method"]
        if key not in meta
    ]
    if missing:
        raise refuse("every field of the schema", f"missing {missing}")
    names = {name: _json_texts(meta[name], name) for name in NAMES}
    frames = _json_texts(meta["environment_frames"], "environment_frames")
    nq = meta["nq"]
    if isinstance(nq, bool) or not isinstance(nq, int) or nq < 0:
        raise _Fault("nq", "a count >= 0", repr(nq))
    present = set(table.column_names)

    def column(label: str) -> np.ndarray:
        if label not in present:
            raise _Fault(label, "a column of the table", "missing")
        return table.column(label).to_numpy()

    n = table.num_rows
    contents: dict[str, Any] = {}
    for series in SERIES:
        if series.columns == "":
            contents[series.name] = column(series.name)
        else:
            labels = _labels(series, {name: tuple(names[name]) for name in NAMES}, nq)
            stacked = [column(label) for label in labels]
            contents[series.name] = np.column_stack(stacked) if stacked else np.zeros((n, 0))
    contents["environment_wrenches"] = (
        np.stack([np.column_stack([column(label) for label in _environment_labels(frame)]) for frame in frames])
        if len(frames)
        else np.zeros((0, n, 6))
    )
    contents.update(
        {name: names[name] for name in NAMES}, environment_frames=frames, events=_json_events(meta["events"])
    )
    for name in ("duration", "wall_time"):
        value = meta[name]
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise _Fault(name, "a number", type(value).__name__, type_error=True)
        contents[name] = np.array(float(value))
    if not isinstance(meta["method"], str):
        raise _Fault("method", "a text", type(meta["method"]).__name__, type_error=True)
    contents["method"] = np.array(meta["method"])
    return contents


def _json_texts(value: Any, name: str) -> np.ndarray:
    if not isinstance(value, list) or not all(isinstance(item, str) for item in value):
        raise _Fault(name, "a list of texts", repr(value)[:80], type_error=True)
    return np.array(value, dtype=str) if value else np.zeros(0, dtype="U1")


def _json_field_ok(name: str, value: Any) -> bool:
    if name in _EVENT_TEXTS:
        return isinstance(value, str)
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _json_events(value: Any) -> np.ndarray:
    """The events of a Parquet file's metadata as the structured array of a ``.npz``."""
    if not isinstance(value, list):
        raise _Fault("events", "a list of events", type(value).__name__, type_error=True)
    events = []
    for index, item in enumerate(value):
        fields = item if isinstance(item, dict) else {}
        if set(fields) != set(_EVENT_FIELDS) or not all(_json_field_ok(name, fields[name]) for name in _EVENT_FIELDS):
            raise _Fault(
                f"events[{index}]", f"an object of texts and numbers with the fields {_EVENT_FIELDS}", repr(item)[:80]
            )
        events.append(
            Event(fields["kind"], float(fields["t"]), fields["detail"], fields["subject"], float(fields["value"]))
        )
    return np.array([(e.kind, e.t, e.detail, e.subject, e.value) for e in events], dtype=_event_dtype(events))


def check_result(result: SimulationResult, model: pin.Model | None = None) -> None:
    """Refuse a result that a file may not hold (see :data:`SCHEMA_VERSION`).

    Args:
        result: the result.
        model: the model it is of, or ``None``: with it, ``q`` has ``model.nq``
            columns and its rows are configurations.

    Raises:
        InvalidInputError, InvalidTypeError: ``argument`` names the field (``"q"``, ``"events[2].t"``, ...).
    """
    try:
        _check(result, model)
    except _Fault as fault:
        error = InvalidTypeError if fault.type_error else InvalidInputError
        raise error(fault.field, fault.expected, fault.got) from None


class _Fault(Exception):
    """A field of a result that cannot be written or read: turned into the caller's named error."""

    def __init__(self, field: str, expected: str, got: Any, type_error: bool = False) -> None:
        self.field, self.expected, self.got, self.type_error = field, expected, got, type_error
        super().__init__(field)


def result_path(path: Any) -> Path:
    """``path`` as a ``Path`` if it can name a result file (not a folder).

    Raises:
        InvalidTypeError: ``argument="path"``: not a str or os.PathLike (``None``, a number, ...).
        InvalidInputError: ``argument="path"``: an existing folder.
    """
    if isinstance(path, bool) or not isinstance(path, (str, os.PathLike)):
        raise InvalidTypeError("path", "a file path (str or os.PathLike)", type(path).__name__)
    path = Path(path)
    if path.is_dir():
        raise InvalidInputError("path", "a file, not a folder", str(path))
    return path


def _from_arrays(contents: dict[str, np.ndarray]) -> SimulationResult:
    """The arrays of a file as a result (types and dimensions checked; the content by :func:`_check`)."""
    names = {name: tuple(str(x) for x in _text_array(contents[name], name)) for name in NAMES}
    values = {
        series.name: _real_array(contents[series.name], series.name, 1 if series.columns == "" else 2)
        for series in SERIES
    }
    frames = tuple(str(x) for x in _text_array(contents["environment_frames"], "environment_frames"))
    environment = _real_array(contents["environment_wrenches"], "environment_wrenches", 3)
    if environment.shape[0] != len(frames):
        raise _Fault(
            "environment_wrenches",
            f"one (N, 6) series per frame of environment_frames ({len(frames)})",
            f"shape {environment.shape}",
        )
    events_array = contents["events"]
    if (
        events_array.ndim != 1
        or events_array.dtype.names != _EVENT_FIELDS
        or any(events_array.dtype[name].kind != ("U" if name in _EVENT_TEXTS else "f") for name in _EVENT_FIELDS)
    ):
        raise _Fault(
            "events",
            f"a 1-D structured array of fields {_EVENT_FIELDS} (texts and floats)",
            f"dtype {events_array.dtype}, {events_array.ndim} dimension(s)",
        )
    events = [
        Event(str(e["kind"]), float(e["t"]), str(e["detail"]), str(e["subject"]), float(e["value"]))
        for e in events_array
    ]
    scalars = {}
    for name in ("duration", "wall_time"):
        scalar = _real_array(contents[name], name, 0)
        scalars[name] = float(scalar)
    method = contents["method"]
    if method.ndim != 0 or method.dtype.kind != "U":
        raise _Fault("method", "a text", f"dtype {method.dtype}, shape {method.shape}")
    return SimulationResult(
        **values,
        coordinate_names=names["coordinate_names"],
        speed_names=names["speed_names"],
        torque_names=names["torque_names"],
        wheel_names=names["wheel_names"],
        events=events,
        environment_wrenches={f: environment[i] for i, f in enumerate(frames)},
        duration=scalars["duration"],
        wall_time=scalars["wall_time"],
        method=str(method),
    )


def _text_array(value: np.ndarray, name: str) -> np.ndarray:
    if value.ndim != 1 or value.dtype.kind != "U":
        raise _Fault(name, "a 1-D array of texts", f"dtype {value.dtype}, {value.ndim} dimension(s)")
    return value


def _real_array(value: Any, name: str, ndim: int) -> np.ndarray:
    array = np.asarray(value)
    if array.dtype.kind not in "fi":
        raise _Fault(name, "real numbers", f"dtype {array.dtype}", type_error=True)
    if array.ndim != ndim:
        raise _Fault(name, f"{ndim} dimension(s)", f"{array.ndim}")
    return array.astype(np.float64, copy=False)


def _first_bad(ok: np.ndarray) -> str:
    """Where the first ``False`` of ``ok`` is, in words (sample and column)."""
    index = np.unravel_index(int(np.argmin(ok)), ok.shape)
    where = f"sample {index[0]}" + (f", column {index[1]}" if len(index) > 1 else "")
    return f"{int(ok.size - ok.sum())} bad entries, the first at {where}"


def _check_text(value: Any, field: str) -> None:
    if not isinstance(value, str):
        raise _Fault(field, "a str", type(value).__name__, type_error=True)
    if "\x00" in value:
        raise _Fault(field, "text without NUL characters", repr(value[:60]))


def _check(result: SimulationResult, model: pin.Model | None) -> None:
    names: dict[str, tuple[str, ...]] = {}
    for name in NAMES:
        value = getattr(result, name)
        if isinstance(value, str) or not isinstance(value, (tuple, list)):
            raise _Fault(name, "a tuple of names", type(value).__name__, type_error=True)
        for index, item in enumerate(value):
            _check_text(item, f"{name}[{index}]")
        names[name] = tuple(value)
    t = _real_array(result.t, "t", 1)
    if t.size == 0:
        raise _Fault("t", "at least one sample", "none")
    if not np.isfinite(t).all():
        raise _Fault("t", "finite times", _first_bad(np.isfinite(t)))
    if (np.diff(t) <= 0).any():
        raise _Fault("t", "strictly increasing times", _first_bad(np.r_[True, np.diff(t) > 0]))
    q = _real_array(result.q, "q", 2)
    for series in SERIES:
        array = _real_array(getattr(result, series.name), series.name, 1 if series.columns == "" else 2)
        width = _width(series, names, q.shape[1])
        shape = (t.size,) if width is None else (t.size, width)
        if array.shape != shape:
            raise _Fault(series.name, f"shape {shape}", f"shape {array.shape}")
        if series.name == "friction_ratio":  # +inf where a wheel has lifted off
            ok = (array >= 0) & ~np.isnan(array)
            expected = "ratios >= 0 (+inf on lift-off)"
        else:
            ok = np.isfinite(array)
            expected = "finite numbers"
        if not ok.all():
            raise _Fault(series.name, expected, _first_bad(ok))
    if not isinstance(result.environment_wrenches, dict):
        raise _Fault(
            "environment_wrenches",
            "a dict frame -> (N, 6) series",
            type(result.environment_wrenches).__name__,
            type_error=True,
        )
    for frame, wrench in result.environment_wrenches.items():
        _check_text(frame, "environment_wrenches")
        array = _real_array(wrench, f"environment_wrenches[{frame!r}]", 2)
        if array.shape != (t.size, 6):
            raise _Fault(f"environment_wrenches[{frame!r}]", f"shape {(t.size, 6)}", f"shape {array.shape}")
        if not np.isfinite(array).all():
            raise _Fault(f"environment_wrenches[{frame!r}]", "finite numbers", _first_bad(np.isfinite(array)))
    if not isinstance(result.events, list):
        raise _Fault("events", "a list of Event", type(result.events).__name__, type_error=True)
    for index, event in enumerate(result.events):
        field = f"events[{index}]"
        if not isinstance(event, Event):
            raise _Fault(field, "an Event", type(event).__name__, type_error=True)
        for text in _EVENT_TEXTS:
            _check_text(getattr(event, text), f"{field}.{text}")
        if event.kind not in EVENT_KINDS:
            raise _Fault(f"{field}.kind", f"one of {EVENT_KINDS}", repr(event.kind))
        if not isinstance(event.t, (int, float)) or not math.isfinite(event.t):
            raise _Fault(f"{field}.t", "a finite time", repr(event.t))
        if not isinstance(event.value, (int, float)):  # NaN: no value; inf: a runaway speed
            raise _Fault(f"{field}.value", "a float", type(event.value).__name__, type_error=True)
    for name, low in (("duration", 0.0), ("wall_time", 0.0)):
        value = getattr(result, name)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise _Fault(name, "a float", type(value).__name__, type_error=True)
        if not (math.isfinite(value) and value >= low) or (name == "duration" and value == 0):
            raise _Fault(name, "finite and > 0" if name == "duration" else "finite and >= 0", repr(value))
    if t[-1] > result.duration * (1 + 1e-9) + 1e-12:
        raise _Fault("t", f"times up to duration ({result.duration} s)", f"the last at {t[-1]} s")
    _check_text(result.method, "method")
    if model is not None:
        if q.shape[1] != model.nq:
            raise _Fault("q", f"{model.nq} columns (model.nq)", f"{q.shape[1]}")
        normalized = np.array([pin.isNormalized(model, row, NORMALIZATION_TOLERANCE) for row in q])
        if not normalized.all():
            raise _Fault("q", "configurations (their (cos, sin) pairs of unit norm)", _first_bad(normalized))
