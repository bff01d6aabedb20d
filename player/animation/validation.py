"""Checks shared by the channel classes: key times, value arrays, per-key rule lists."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numba
import numpy as np

from player.animation.direct_calls import Direct
from player.errors import InvalidArgumentError
from player.maths.numbers import one_number, real_array

#: Largest magnitude a float32 holds: what the GPU path and the renderer's rows can carry.
FLOAT32_MAX = float(np.finfo(np.float32).max)


@numba.njit(cache=True, nogil=True)
def _all_finite(values):  # pragma: no cover - compiled by numba
    """True when every value of a 1-D float64 array is finite: one pass, no temporary array.

    Per frame the sampler checks N times: this takes ~0.3 µs where ``np.isfinite(a).all()``
    takes ~1.5 (two calls and a temporary); on a million values both take about half a ms.
    """
    finite = True
    for value in values:
        finite &= math.isfinite(value)
    return finite


_DIRECT_ALL_FINITE = Direct(_all_finite)


def checked_cursors(cursors: object, shape: tuple[int, ...], what: str) -> np.ndarray:
    """``cursors``, refused unless a writable int64 ndarray of ``shape``: the compiled loops
    update them in place and do not check bounds (another dtype would also compile them anew)."""
    if (
        not isinstance(cursors, np.ndarray)
        or cursors.shape != shape
        or cursors.dtype != np.int64
        or not cursors.flags.writeable
    ):
        raise InvalidArgumentError(
            f"{what} must be writable int64 of shape {shape}, got "
            f"{getattr(cursors, 'dtype', type(cursors).__name__)} {getattr(cursors, 'shape', '')}",
            field="cursors",
        )
    return cursors


def finite_rows(values: np.ndarray) -> bool:
    """``all_finite`` of a new C-ordered (N,) float64 array (the sampler's per-frame times),
    without its ravel or numba's dispatch (``direct_calls``)."""
    return _DIRECT_ALL_FINITE(values)


def all_finite(values: np.ndarray) -> bool:
    """True when every value of a float64 array is finite (one compiled pass, no temporary):
    the checks on per-frame paths."""
    return bool(_all_finite(np.ravel(values)))


def as_float_array(data: object, field: str, allow_nan: bool = False) -> np.ndarray:
    """``data`` as a float64 array, refusing what is not numeric or not finite.

    With ``allow_nan`` NaN passes (it marks "not given", as for unused tangents); inf never does.
    """
    array = real_array(data, field)
    if all_finite(array):  # the common case, tested in one pass
        return array
    invalid = np.isinf(array) if allow_nan else ~np.isfinite(array)
    if invalid.any():
        bad = np.argwhere(invalid.reshape(len(array), -1) if array.ndim else invalid)
        key = int(bad[0][0]) if array.ndim and len(bad) else None
        raise InvalidArgumentError(f"{field} must be finite (found NaN or inf)", field=field, key=key)
    return array


def as_frame_array(data: object, field: str) -> np.ndarray:
    """A plain float64 array as it is (a per-frame path: whatever consumes it flags non-finite
    values), anything else (subclasses such as masked arrays too) through ``as_float_array``."""
    if type(data) is np.ndarray and data.dtype == np.float64:
        return data
    return as_float_array(data, field)


def per_instance(values: object, count: int, field: str) -> np.ndarray:
    """A number for every instance, or one number for all, as a (count,) float64 array."""
    array = as_float_array(values, field)
    if array.ndim == 0:
        return np.full(count, float(array))
    if array.shape != (count,):
        raise InvalidArgumentError(
            f"{field} must be a number or have shape ({count},), got {array.shape}", field=field
        )
    return array


def as_key_times(times: object, field: str = "time", noun: str = "key") -> np.ndarray:
    """Key (or sample) times as a 1-D float64 array: at least one, finite, strictly increasing."""
    array = as_float_array(times, field)
    if array.ndim != 1 or len(array) == 0:
        raise InvalidArgumentError(
            f"times must be a non-empty 1-D sequence, got shape {array.shape}", field=field
        )
    with np.errstate(over="ignore"):
        steps = np.diff(array)
        span = array[-1] - array[0]
    if not np.isfinite(span):  # the spans' lengths, u and the loop period would be infinite
        raise InvalidArgumentError(
            f"{noun} times span {float(array[0])!r} .. {float(array[-1])!r}: their difference "
            "overflows float64",
            field=field,
        )
    if np.any(steps <= 0.0):
        key = int(np.argmax(steps <= 0.0)) + 1
        word = "repeats" if steps[key - 1] == 0.0 else "is before"
        raise InvalidArgumentError(
            f"{noun} times must be strictly increasing: {noun} {key} (t={float(array[key])!r}) {word} "
            f"{noun} {key - 1} (t={float(array[key - 1])!r})",
            field=field,
            key=key,
        )
    return array


def as_key_values(
    values: object, count: int, field: str, dimension: int | None = None, allow_nan: bool = False
) -> np.ndarray:
    """Per-key values (K,) or (K, D) as a 2-D (K, D) array, checked against the key count."""
    return per_key_rows(as_float_array(values, field, allow_nan), count, field, dimension)


def per_key_rows(array: np.ndarray, count: int, field: str, dimension: int | None = None) -> np.ndarray:
    """``as_key_values`` of an array ``as_float_array`` has checked already: (K, D)."""
    if array.ndim == 1:
        array = array[:, None]
    if array.ndim != 2 or array.shape[0] != count or array.shape[1] == 0:
        raise InvalidArgumentError(
            f"{field} must have one entry of one or more numbers per key ({count} keys), got shape "
            f"{array.shape}",
            field=field,
        )
    if dimension is not None and array.shape[1] != dimension:
        raise InvalidArgumentError(
            f"{field} must have {dimension} components per key, got {array.shape[1]}", field=field
        )
    return array


def per_key_codes(names: object, count: int, parse: Callable[[object], int], field: str) -> np.ndarray:
    """One code per key from a single name or a sequence of ``count`` names.

    A single name is parsed once and fills the codes without a loop per key (the 70 000 keys of
    a long BVH capture's translations took 25 ms a side by the loop); a bad one is refused at key 0.
    """
    if isinstance(names, str) or not isinstance(names, Sequence | np.ndarray):
        if count == 0:
            return np.empty(0, dtype=np.int8)
        try:
            return np.full(count, parse(names), dtype=np.int8)
        except InvalidArgumentError as error:
            raise InvalidArgumentError(str(error), field=field, key=0) from None
    if len(names) != count:
        raise InvalidArgumentError(
            f"{field} must be one rule or one per key ({count} keys), got {len(names)}", field=field
        )
    codes = np.empty(count, dtype=np.int8)
    parsed: dict[tuple[type, object], int] = {}  # each name parsed once (10^5 keys took 0.7 s)
    for key, name in enumerate(names):
        try:
            try:
                codes[key] = parsed[type(name), name]
            except KeyError:
                codes[key] = parsed[type(name), name] = parse(name)
            except TypeError:  # unhashable: parse refuses it
                codes[key] = parse(name)
        except InvalidArgumentError as error:
            raise InvalidArgumentError(str(error), field=field, key=key) from None
    return codes


def one_time(value: object, field: str = "time") -> float:
    """One real, finite number of seconds (``as_float_array``'s rules) as a float: a key's time,
    a frame's, a step; an array of one (``[0.5]``) too is refused, by ``field``."""
    return one_number(as_float_array(value, field), field, "one number of seconds")


def as_time(t: object) -> np.ndarray:
    """Evaluation times as a float64 array of any shape; NaN and inf are refused."""
    return as_float_array(t, "t")
