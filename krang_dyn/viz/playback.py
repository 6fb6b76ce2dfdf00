"""Results to play: the time series a viewer shows, read from arrays or a result file, and sampled in time.

A *playback* is ``time`` (T,) [s] and ``q`` (T, nq) Pinocchio configurations,
optionally ``ground_reactions`` (T, n_wheels, 3) [N], the ground's force on each
wheel, in wheel order, as ``robot.contact_forces`` gives it (forward, lateral,
normal in the wheel's contact frame; on a two-wheeled base the heading frame
:math:`x_0` forward, :math:`y_0` left, :math:`z` up), and ``ee_wrenches``
(T, 2, 6), the (left, right) end-effector wrenches (force [N]; torque [N m]) in
world-aligned axes.

:func:`load_result` reads a simulation result file into one;
:func:`samples` interpolates it at a frame rate (configurations on the
manifold, loads linearly), which both the live viewer and the HTML export use.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterator
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from krang_dyn import checks
from krang_dyn.errors import InvalidInputError, InvalidTypeError
from krang_dyn.model.rolling_base import NORMALIZATION_TOLERANCE
from krang_dyn.sim import result as simulation_result


@dataclass(frozen=True)
class Playback:
    """A time series to show.

    Attributes:
        time: sample times [s], shape ``(T,)``, strictly increasing.
        q: Pinocchio configurations, shape ``(T, nq)``.
        ground_reactions: ground force on each wheel at its contact point, (forward,
            lateral, normal) [N], shape ``(T, n_wheels, 3)``, or None.
        ee_wrenches: (left, right) end-effector wrenches, world-aligned
            (force [N]; torque [N m]), shape ``(T, 2, 6)``, or None.
    """

    time: np.ndarray
    q: np.ndarray
    ground_reactions: np.ndarray | None = None
    ee_wrenches: np.ndarray | None = None

    @property
    def duration(self) -> float:
        """``time[-1] - time[0]`` [s]."""
        return float(self.time[-1] - self.time[0])


def make_playback(
    time_s: ArrayLike,
    q: ArrayLike,
    ground_reactions: ArrayLike | None = None,
    ee_wrenches: ArrayLike | None = None,
    nq: int | None = None,
) -> Playback:
    """Check and normalise arrays into a :class:`Playback`.

    Shapes are as documented there; ``(T, 6)`` ground reactions (two wheels) and ``(T, 12)``
    wrenches are accepted and reshaped.

    Raises:
        ValueError: wrong shapes, non-finite values, times not increasing.
        TypeError: non-numeric arrays.
    """
    times = _float_array(time_s, "time")
    if times.ndim != 1 or times.size < 1:
        raise InvalidInputError("time", "shape (T,) with T >= 1", f"shape {times.shape}")
    if times.size > 1 and not np.all(np.diff(times) > 0):
        raise InvalidInputError("time", "a strictly increasing series", "a series that is not")
    count = times.size
    configurations = _float_array(q, "q")
    if (
        configurations.ndim != 2
        or configurations.shape[0] != count
        or (nq is not None and configurations.shape[1] != nq)
    ):
        expected = f"({count}, {nq if nq is not None else 'nq'})"
        raise InvalidInputError("q", f"shape {expected}", f"shape {configurations.shape}")
    ground = (
        None
        if ground_reactions is None
        else _reshape_series(ground_reactions, count, _wheels_shape(ground_reactions, 1), "ground_reactions")
    )
    wrenches = None if ee_wrenches is None else _reshape_series(ee_wrenches, count, (2, 6), "ee_wrenches")
    return Playback(times, configurations, ground, wrenches)


def check_loads(
    ground_reactions: ArrayLike | None = None, ee_wrenches: ArrayLike | None = None
) -> tuple[np.ndarray | None, np.ndarray | None]:
    """Check and normalise the loads of one sample (one row of a :class:`Playback`).

    Args:
        ground_reactions: ground force on each wheel (forward, lateral, normal) [N],
            shape ``(n_wheels, 3)`` or ``(6,)`` (two wheels), or None.
        ee_wrenches: (left, right) end-effector wrenches, world-aligned
            (force [N]; torque [N m]), shape ``(2, 6)`` or ``(12,)``, or None.

    Returns:
        ``(ground_reactions (n_wheels, 3) or None, ee_wrenches (2, 6) or None)``.

    Raises:
        ValueError: wrong shapes, non-finite values.
        TypeError: non-numeric arrays.
    """
    ground = (
        None
        if ground_reactions is None
        else _reshape_series(
            np.asarray(ground_reactions)[None], 1, _wheels_shape(ground_reactions, 0), "ground_reactions"
        )[0]
    )
    wrenches = (
        None if ee_wrenches is None else _reshape_series(np.asarray(ee_wrenches)[None], 1, (2, 6), "ee_wrenches")[0]
    )
    return ground, wrenches


def load_result(path: str | os.PathLike, nq: int | None = None, model: pin.Model | None = None) -> Playback:
    """Read a result ``.npz`` (or ``.parquet``) into a :class:`Playback`.

    Either a simulation result (:meth:`krang_dyn.sim.result.SimulationResult.save_npz` or
    :meth:`~krang_dyn.sim.result.SimulationResult.save_parquet`, read
    through its schema, :func:`krang_dyn.sim.result.load_result`; the ground forces become
    ``ground_reactions``), or a plain file with the arrays ``time`` and ``q``, optionally
    ``ground_reactions`` (T, n_wheels, 3) and ``ee_wrenches`` (T, 2, 6).  Other arrays are ignored.

    Args:
        path: the file.
        nq: the width ``q`` must have, or ``None``.
        model: the model to show it on, or ``None``; with it, ``q`` has ``model.nq``
            columns and every row is a configuration ((cos, sin) pairs of unit norm).

    Raises:
        TypeError: (an :class:`~krang_dyn.errors.InvalidTypeError`) ``path`` is not a path.
        ValueError: (an :class:`~krang_dyn.errors.InvalidInputError`) missing, truncated or
            corrupted file, a folder, wrong schema, missing arrays, or bad shapes or content
            (see :func:`make_playback`, :func:`krang_dyn.sim.result.load_result`).
    """
    path = simulation_result.result_path(path)
    if model is not None:
        if nq is not None and nq != model.nq:
            raise InvalidInputError("nq", f"model.nq ({model.nq}) or None", nq)
        nq = model.nq
    if not path.is_file():
        raise InvalidInputError("path", "an existing result file", "no file there", detail=str(path))

    if simulation_result.is_parquet(path):  # a result saved as a table (SimulationResult.save_parquet)
        result = simulation_result.load_result(path, model)
        forces = np.stack([result.longitudinal, result.lateral, result.normal], axis=-1)  # (T, 2, 3)
        return make_playback(result.t, result.q, forces, None, nq=nq)

    def unreadable(error: Exception) -> InvalidInputError:
        return InvalidInputError("path", "a readable .npz file", f"{type(error).__name__}: {error}", detail=str(path))

    try:
        archive = np.load(path, allow_pickle=False)
        files = set(archive.files)
    except Exception as error:  # noqa: BLE001 -- damaged bytes make zipfile and numpy raise many kinds
        raise unreadable(error) from None
    with archive:
        if "schema" in files:
            result = simulation_result.load_result(path, model)
            forces = np.stack([result.longitudinal, result.lateral, result.normal], axis=-1)  # (T, n_wheels, 3)
            return make_playback(result.t, result.q, forces, None, nq=nq)
        missing = [key for key in ("time", "q") if key not in files]
        if missing:
            raise InvalidInputError("path", "arrays 'time' and 'q'", f"missing {missing}", detail=str(path))
        try:
            ground = archive["ground_reactions"] if "ground_reactions" in files else None
            wrenches = archive["ee_wrenches"] if "ee_wrenches" in files else None
            time_s, q = archive["time"], archive["q"]
        except Exception as error:  # noqa: BLE001 -- as above
            raise unreadable(error) from None
        playback = make_playback(time_s, q, ground, wrenches, nq=nq)
    if model is not None:
        normalized = [pin.isNormalized(model, row, NORMALIZATION_TOLERANCE) for row in playback.q]
        if not all(normalized):
            raise InvalidInputError(
                "path['q']",
                "configurations (their (cos, sin) pairs of unit norm)",
                f"sample {normalized.index(False)} is not",
                detail=str(path),
            )
    return playback


class Sample(NamedTuple):
    """One frame of a playback at a wall-clock instant (loads as in :class:`Playback`, one row)."""

    wall_time: float
    """Seconds [s] since the start of the showing."""
    q: np.ndarray
    """Configuration, shape ``(nq,)``."""
    ground_reactions: np.ndarray | None
    """Shape ``(n_wheels, 3)`` [N], (forward, lateral, normal), or None."""
    ee_wrenches: np.ndarray | None
    """Shape ``(2, 6)``, world-aligned (force [N]; torque [N m]), or None."""


MAX_FRAMES = 1_000_000
"""Most frames one showing may have (a day at 12 frames per second)."""


def samples(model: pin.Model, playback: Playback, speed: float = 1.0, fps: float = 30.0) -> Iterator[Sample]:
    """``playback`` at ``fps`` frames per second of showing, ``speed`` simulated seconds per wall-clock second.

    Configurations are interpolated on the manifold of ``model``
    (``pinocchio.interpolate``) between samples, loads linearly; the last
    frame is the last sample.

    Raises:
        InvalidInputError: ``speed`` or ``fps`` is not positive.
    """
    if not isinstance(playback, Playback):
        raise InvalidTypeError("playback", "a Playback", type(playback).__name__)
    speed = checks.positive(speed, "speed")
    fps = checks.positive(fps, "fps")
    times = playback.time
    frames = playback.duration / speed * fps
    if not frames <= MAX_FRAMES:  # a speed of 1e-9 would mean years of frames
        raise InvalidInputError(
            "speed, fps", f"at most {MAX_FRAMES} frames (duration / speed * fps)", f"{frames:.3g} frames"
        )
    count = max(1, int(math.floor(frames + 1e-9)) + 1)
    for k in range(count):
        t = min(times[0] + k * speed / fps, times[-1])
        i = min(max(int(np.searchsorted(times, t, side="right")) - 1, 0), len(times) - 1)
        if i + 1 < len(times):
            alpha = (t - times[i]) / (times[i + 1] - times[i])
            q = pin.interpolate(model, playback.q[i], playback.q[i + 1], alpha)
        else:
            alpha, q = 0.0, playback.q[i]
        yield Sample(k / fps, q, _lerp(playback.ground_reactions, i, alpha), _lerp(playback.ee_wrenches, i, alpha))


def _lerp(series: np.ndarray | None, i: int, alpha: float) -> np.ndarray | None:
    """``series[i]`` moved the fraction ``alpha`` in [0, 1) towards ``series[i + 1]``."""
    if series is None:
        return None
    if alpha == 0.0:
        return series[i]
    return (1 - alpha) * series[i] + alpha * series[i + 1]


def _float_array(value: ArrayLike, name: str) -> np.ndarray:
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InvalidTypeError(name, "an array of real numbers", type(value).__name__) from None
    if not np.isfinite(array).all():
        raise InvalidInputError(name, "finite entries", "a NaN or infinite entry")
    return array


def _wheels_shape(value: ArrayLike, axis: int) -> tuple[int, int]:
    """``(n_wheels, 3)`` of ground reactions whose wheels run along ``axis`` (two for a flat row)."""
    shape = np.shape(value)
    return (shape[axis], 3) if len(shape) == axis + 2 and shape[axis] >= 1 else (2, 3)


def _reshape_series(value: ArrayLike, count: int, shape: tuple[int, int], name: str) -> np.ndarray:
    array = _float_array(value, name)
    if array.shape == (count, shape[0] * shape[1]):
        array = array.reshape(count, *shape)
    if array.shape != (count, *shape):
        raise InvalidInputError(
            name, f"shape ({count}, {shape[0]}, {shape[1]}) or ({count}, {shape[0] * shape[1]})", f"shape {array.shape}"
        )
    return array
