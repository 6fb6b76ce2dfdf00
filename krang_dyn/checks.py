"""Input checks shared by the public API.

Every public function validates what it is given before it reaches Pinocchio,
so that a wrong shape or a NaN fails loudly with the argument's name instead of
being broadcast or propagated.  The checks are written to be cheap: they run on
every call of the hot paths (mass matrix, forward dynamics).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from krang_dyn.errors import InvalidInputError, InvalidTypeError

_FLOAT64 = np.dtype(np.float64)

MAGNITUDE_LIMIT = 1e100
"""Largest magnitude an array entry may have.  No robot quantity in SI units comes near it, and
every term of the dynamics stays finite below it: the largest are products of two speeds
(``C u``), at most 1e200 times the robot's masses and lengths, far from float64's 1.8e308.  Finite
entries beyond it (1e154 gives inf, then NaN, out of the velocity products) are refused by name.
The compiled edge (``krang_dyn/model/_edge.c``) holds the same limit."""
_SQUARED_LIMIT = MAGNITUDE_LIMIT**2

_REAL_KINDS = frozenset("iuf")
"""numpy dtype kinds that are real numbers: signed and unsigned integers, floats (not bool ``b``,
complex ``c``, timedelta ``m``, datetime ``M``, object ``O``, text ``U``/``S``, records ``V``)."""


def vector(value: Any, size: int, name: str) -> np.ndarray:
    """Return ``value`` as a float64 vector of shape ``(size,)``, or raise.

    Raises:
        InvalidTypeError: ``value`` is not array-like of real numbers (``None``, text,
            a mapping, a masked array, or of dtype bool, complex, datetime,
            timedelta, object, ...).
        InvalidInputError: wrong shape, or an entry is NaN, infinite or beyond
            :data:`MAGNITUDE_LIMIT` in magnitude.
    """
    if type(value) is not np.ndarray or value.dtype is not _FLOAT64:  # any other dtype object: convert
        value = _as_float_array(value, name)
    if value.shape != (size,):
        raise InvalidInputError(name, f"shape ({size},)", f"shape {value.shape}")
    # One dot product is far cheaper than an entry-wise test on small vectors:
    # it is at most the squared limit when every entry is within the limit, and
    # NaN, inf or larger otherwise (or when many entries near the limit add up,
    # which the exact test then clears).
    if not value.dot(value) <= _SQUARED_LIMIT:
        _check_entries(value, name)
    return value


def matrix(value: Any, shape: tuple[int, int], name: str) -> np.ndarray:
    """Return ``value`` as a float64 array of exactly ``shape``, or raise (as :func:`vector`)."""
    value = _as_float_array(value, name)
    if value.shape != shape:
        raise InvalidInputError(name, f"shape {shape}", f"shape {value.shape}")
    _check_entries(value, name)
    return value


def _check_entries(value: np.ndarray, name: str) -> None:
    """Raise if an entry of ``value`` is not finite or beyond :data:`MAGNITUDE_LIMIT`."""
    bad = ~(np.abs(value) <= MAGNITUDE_LIMIT)  # NaN compares False: caught too
    if bad.any():
        index = tuple(int(i) for i in np.argwhere(bad)[0])
        at = index[0] if len(index) == 1 else index
        entry = value[index]
        if np.isfinite(entry):
            raise InvalidInputError(
                name,
                f"entries of magnitude at most {MAGNITUDE_LIMIT:g} (beyond it the dynamics overflow)",
                f"{entry} at index {at}",
            )
        raise InvalidInputError(name, "finite entries", f"{entry} at index {at}")


def positive(value: Any, name: str) -> float:
    """Return ``value`` as a finite float > 0, or raise."""
    number = real(value, name)
    if number <= 0.0:
        raise InvalidInputError(name, "a number > 0", number)
    return number


def real(value: Any, name: str) -> float:
    """Return ``value`` as a finite float of magnitude at most :data:`MAGNITUDE_LIMIT`, or raise."""
    # numpy counts timedelta64 among its integers; a duration is no plain number
    if isinstance(value, (bool, np.bool_, np.timedelta64)) or not isinstance(
        value, (int, float, np.integer, np.floating)
    ):
        raise InvalidTypeError(name, "a real number", type(value).__name__)
    try:
        number = float(value)
    except OverflowError:  # a Python int beyond the float range
        raise InvalidInputError(name, "a finite number", f"an integer of {int(value).bit_length()} bits") from None
    if not math.isfinite(number):
        raise InvalidInputError(name, "a finite number", number)
    if abs(number) > MAGNITUDE_LIMIT:
        raise InvalidInputError(name, f"a number of magnitude at most {MAGNITUDE_LIMIT:g}", number)
    return number


def choice(value: Any, allowed: tuple[str, ...], name: str) -> str:
    """Return ``value`` if it is one of ``allowed``, or raise."""
    if not isinstance(value, str):
        raise InvalidTypeError(name, f"one of {allowed}", type(value).__name__)
    if value not in allowed:
        raise InvalidInputError(name, f"one of {allowed}", repr(value))
    return value


def mapping(value: Any, name: str) -> Mapping:
    """Return ``value`` if it is a mapping, or raise TypeError."""
    if not isinstance(value, Mapping):
        raise InvalidTypeError(name, "a mapping", type(value).__name__)
    return value


def _as_float_array(value: Any, name: str) -> np.ndarray:
    if isinstance(value, (str, bytes, Mapping)) or value is None:
        raise InvalidTypeError(name, "an array of real numbers", type(value).__name__)
    if isinstance(value, np.ma.MaskedArray):  # np.asarray would drop the mask and use the hidden values
        raise InvalidTypeError(name, "an array of real numbers (not masked)", type(value).__name__)
    try:
        array = np.asarray(value)
    except (TypeError, ValueError) as error:  # ragged nested sequences
        raise InvalidTypeError(name, "an array of real numbers", f"a ragged sequence ({error})") from None
    if array.dtype.kind not in _REAL_KINDS:  # np.issubdtype(timedelta64, np.integer) holds: test the kind
        raise InvalidTypeError(name, "an array of real numbers", f"dtype {array.dtype}")
    # ascontiguousarray would turn a 0-d array into shape (1,): a silent broadcast.
    array = np.asarray(array, dtype=np.float64)
    return array if array.flags.c_contiguous else array.copy(order="C")
