"""Checks of the raw samples and tolerances the fitters take, raising ``InvalidArgumentError``."""

from __future__ import annotations

import math

import numpy as np

from player.animation.keyed import refuse_too_close
from player.animation.validation import as_float_array, as_key_times
from player.errors import InvalidArgumentError
from player.maths import quaternion as quat


def sample_times(times: object) -> np.ndarray:
    """Raw sample times as a 1-D float64 array: at least one, finite, strictly increasing, and
    not so close that a span's 1/dt overflows (the fit went NaN and blamed its tangents)."""
    array = as_key_times(times, "times", "sample")
    refuse_too_close(array, "times", "sample")
    return array


#: Largest raw sample magnitude fitted: the least-squares sums square values and times, and
#: beyond ~1e154 those squares overflow float64 (1e100 leaves room for the sums and tolerances).
MAX_MAGNITUDE = 1e100


def sample_values(values: object, count: int, field: str = "values") -> tuple[np.ndarray, bool]:
    """Raw values (S,) or (S, D) as a finite (S, D) array, and whether they were scalars."""
    array = as_float_array(values, field)
    scalar = array.ndim == 1
    if scalar:
        array = array[:, None]
    if array.ndim != 2 or array.shape[0] != count or array.shape[1] == 0:
        raise InvalidArgumentError(
            f"{field} must have shape ({count},) or ({count}, D) to match the times, got {np.shape(values)}",
            field=field,
        )
    if array.size and np.abs(array).max() > MAX_MAGNITUDE:
        key = int(np.argmax(np.abs(array).max(axis=1) > MAX_MAGNITUDE))
        raise InvalidArgumentError(
            f"{field} beyond ±{MAX_MAGNITUDE:g} cannot be fitted (sample {key}): the fit's squared "
            "errors would overflow",
            field=field,
            key=key,
        )
    return array, scalar


def unit_quaternions(quaternions: object, count: int) -> np.ndarray:
    """Raw quaternions (S, 4), x, y, z, w, scaled to unit length; zero length is an error."""
    array, _ = sample_values(quaternions, count, "quaternions")
    if array.shape[1] != 4 or np.ndim(quaternions) != 2:
        raise InvalidArgumentError(
            f"quaternions must have shape ({count}, 4), got {np.shape(quaternions)}", field="quaternions"
        )
    zero = ~array.any(axis=1)
    if np.any(zero):
        key = int(np.argmax(zero))
        raise InvalidArgumentError(f"quaternion {key} has zero length", field="quaternions", key=key)
    return quat.normalize(array)  # scaled where a plain norm's squares underflow (1e-200 long)


def positive(value: object, field: str) -> float:
    """A finite number > 0 (a tolerance, a rate, a ratio)."""
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise InvalidArgumentError(f"{field} must be a number, got {value!r}", field=field)
    number = float(value)
    if not math.isfinite(number) or number <= 0.0:
        raise InvalidArgumentError(f"{field} must be finite and > 0, got {value!r}", field=field)
    return number


def optional_ratio(value: object, field: str = "cut_ratio") -> float | None:
    """``None`` (feature off) or a finite number > 1."""
    if value is None:
        return None
    number = positive(value, field)
    if number <= 1.0:
        raise InvalidArgumentError(f"{field} must be > 1 (or None), got {value!r}", field=field)
    return number


def optional_function(value: object, field: str, what: str) -> object:
    """``None`` or a callable (``what`` it must be, for the message)."""
    if value is not None and not callable(value):
        raise InvalidArgumentError(f"{field} must be {what} or None, got {value!r}", field=field)
    return value


def optional_source(value: object, field: str = "source") -> object:
    """``None`` (the samples played straight between them) or a callable: times → values."""
    return optional_function(value, field, "a function of times (a channel's evaluate)")


def optional_knots(value: object, field: str = "knots") -> np.ndarray | None:
    """``None`` or the times (finite numbers, any order) where a source may bend or jump."""
    if value is None:
        return None
    array = as_float_array(value, field)
    if array.ndim != 1:
        raise InvalidArgumentError(f"{field} must be a list of times, got shape {array.shape}", field=field)
    return array
