"""Real-number arrays: what every maths and animation function accepts as numbers.

numpy casts booleans to 0/1, text such as ``'0.5'`` to its value (in an object array too),
dates and times to their tick counts, None to NaN and complex numbers to their real part (with
only a warning); none of them is a number here, so ``real_array`` refuses them before the
cast. Finiteness is checked by the callers, which word it for their own arguments.
"""

from __future__ import annotations

import numpy as np

from player.errors import InvalidArgumentError

#: What each refused dtype kind is called in the errors: numpy casts all of them to float64.
_NOT_NUMBERS = {
    "b": "booleans",
    "c": "complex numbers",
    "U": "text",
    "S": "text",
    "V": "raw records",
    "M": "dates or times",
    "m": "dates or times",
}


def _scan(data: list | tuple) -> str | None:
    """What in ``data`` (nested lists and tuples, or an object array's items) ``np.asarray``
    and the float64 cast would silently turn into numbers: ``"masked"`` for a masked array with
    masked entries, a dtype kind of ``_NOT_NUMBERS`` for a bool, text, a date or time (a
    scalar or an array of them), ``"None"`` for None (cast to NaN); else None."""
    pending = [data]
    while pending:
        for item in pending.pop():
            if isinstance(item, bool | np.bool_):
                return "b"
            if isinstance(item, str | bytes):
                return "U"
            if item is None:
                return "None"
            if isinstance(item, np.datetime64 | np.timedelta64):
                return "M"
            if isinstance(item, list | tuple):
                pending.append(item)
            elif isinstance(item, np.ma.MaskedArray) and np.ma.is_masked(item):
                return "masked"
            elif isinstance(item, np.ndarray) and item.dtype.kind in _NOT_NUMBERS:
                return item.dtype.kind
            elif isinstance(item, np.ndarray) and item.dtype == object:
                pending.append(item.reshape(-1).tolist())
    return None


def real_array(data: object, field: str, copy: bool = True) -> np.ndarray:
    """``data`` as a plain float64 ndarray (a new one, or with ``copy=False`` the array itself
    when it is one already: the maths functions' per-frame path; subclasses such as
    ``np.matrix`` become plain arrays, whose operators the formulas assume);
    ``InvalidArgumentError`` (with ``field``) for booleans, complex numbers, text, dates and
    times, None, masked arrays with masked entries (numpy would read the values under the mask)
    and what is not numeric or is ragged."""
    if type(data) is np.ndarray and data.dtype == np.float64:  # the per-frame case
        return data.copy(order="K") if copy else data
    objects = isinstance(data, np.ndarray) and data.dtype == object  # Python objects, arrays too
    found = _scan(data.reshape(-1).tolist() if objects else [data])
    if found == "masked":
        raise InvalidArgumentError(f"{field} has masked entries, which are not numbers", field=field)
    if found == "None":
        raise InvalidArgumentError(f"{field} must be real numbers, not None", field=field)
    if isinstance(data, np.ma.MaskedArray):
        data = data.data
    failures = (TypeError, ValueError, OverflowError)
    try:
        given = np.asarray(data)
        kind = given.dtype.kind
        if kind not in _NOT_NUMBERS and found is not None:
            kind = found  # one True among numbers (numpy made it 1.0), text in an object array
    except failures as error:
        raise InvalidArgumentError(f"{field} must be real numbers: {error}", field=field) from None
    if kind in _NOT_NUMBERS:  # numpy would cast booleans, text and dates, and drop imaginary parts
        raise InvalidArgumentError(f"{field} must be real numbers, not {_NOT_NUMBERS[kind]}", field=field)
    try:
        return np.array(given, dtype=np.float64) if copy else np.asarray(given, dtype=np.float64)
    except failures as error:
        raise InvalidArgumentError(f"{field} must be real numbers: {error}", field=field) from None


def whole_number(value: object, field: str, low: int, high: int | None = None) -> int:
    """``value`` as an ``int`` in ``low .. high`` (no upper end when None), else
    ``InvalidArgumentError`` naming ``field``: a count or seed is a whole number, not a bool,
    a float such as ``1.5`` or text."""
    if (
        isinstance(value, bool)
        or not isinstance(value, int | np.integer)
        or value < low
        or (high is not None and value > high)
    ):
        bounds = f"{low}..{high}" if high is not None else f">= {low}"
        raise InvalidArgumentError(f"{field} must be a whole number {bounds}, got {value!r}", field=field)
    return int(value)


def flag(value: object, field: str) -> bool:
    """``value`` as a ``bool`` (numpy's too), else ``InvalidArgumentError`` naming ``field``: an
    option is on or off, not a truthy number, string or array."""
    if not isinstance(value, bool | np.bool_):
        raise InvalidArgumentError(f"{field} must be True or False, got {value!r}", field=field)
    return bool(value)


def one_number(value: object, field: str, what: str = "one number") -> float:
    """One real number (``real_array``'s rules: not a bool or text) as a float, else
    ``InvalidArgumentError`` naming ``field``; an array of one (``[0.5]``) is refused too, as
    not ``what`` it must be. Its range is the caller's to check."""
    number = real_array(value, field)
    if number.shape != ():
        raise InvalidArgumentError(f"{field} must be {what}, got shape {number.shape}", field=field)
    return float(number)
