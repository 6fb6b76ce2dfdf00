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


def vector(value: Any, size: int, name: str) -> np.ndarray:
    """Return ``value`` as a float64 vector of shape ``(size,)``, or raise.

    Raises:
        InvalidTypeError: ``value`` is not array-like of real numbers (``None``, text,
            a mapping, a masked array, or of dtype bool, complex, object, ...).
        InvalidInputError: wrong shape, or an entry is NaN or infinite.
    """
    if type(value) is not np.ndarray or value.dtype is not _FLOAT64:  # any other dtype object: convert
        value = _as_float_array(value, name)
    if value.shape != (size,):
        raise InvalidInputError(name, f"shape ({size},)", f"shape {value.shape}")
    # One dot product is far cheaper than np.isfinite(...).all() on small
    # vectors; it is NaN or inf whenever an entry is (or on overflow, which the
    # exact check below then clears).
    if not math.isfinite(value.dot(value)) and not np.isfinite(value).all():
        bad = int(np.flatnonzero(~np.isfinite(value))[0])
        raise InvalidInputError(name, "finite entries", f"{value[bad]} at index {bad}")
    return value


def matrix(value: Any, shape: tuple[int, int], name: str) -> np.ndarray:
    """Return ``value`` as a finite float64 array of exactly ``shape``, or raise."""
    value = _as_float_array(value, name)
    if value.shape != shape:
        raise InvalidInputError(name, f"shape {shape}", f"shape {value.shape}")
    if not np.isfinite(value).all():
        raise InvalidInputError(name, "finite entries", "a NaN or infinite entry")
    return value


def positive(value: Any, name: str) -> float:
    """Return ``value`` as a finite float > 0, or raise."""
    number = real(value, name)
    if number <= 0.0:
        raise InvalidInputError(name, "a number > 0", number)
    return number


def real(value: Any, name: str) -> float:
    """Return ``value`` as a finite float, or raise."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise InvalidTypeError(name, "a real number", type(value).__name__)
    try:
        number = float(value)
    except OverflowError:  # a Python int beyond the float range
        raise InvalidInputError(name, "a finite number", f"an integer of {int(value).bit_length()} bits") from None
    if not math.isfinite(number):
        raise InvalidInputError(name, "a finite number", number)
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
    if array.dtype == np.bool_ or not (np.issubdtype(array.dtype, np.floating)
                                       or np.issubdtype(array.dtype, np.integer)):
        raise InvalidTypeError(name, "an array of real numbers", f"dtype {array.dtype}")
    # ascontiguousarray would turn a 0-d array into shape (1,): a silent broadcast.
    array = np.asarray(array, dtype=np.float64)
    return array if array.flags.c_contiguous else array.copy(order="C")
