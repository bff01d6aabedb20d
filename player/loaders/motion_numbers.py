"""Reading a block of BVH motion rows in one compiled pass: token counts per line and the values.

The BVH reader hands this a chunk of ASCII text, its lines joined by newlines. One loop over
the bytes checks each token against the plain decimal grammar
``[+-]?(digits[.digits?] | .digits)([eE][+-]?digits)?``, counts tokens per line and converts
each number whose digits fit 2**53 with a power of ten up to 10**22 as one correctly rounded
multiplication or division (Clinger's fast path), so exactly as ``float()`` rounds. Numbers
outside that (more than 15 or 16 significant digits, large exponents) are left to an exact
parser: the chunk's status says so.
"""

from __future__ import annotations

import numba
import numpy as np

#: What ``scan_numbers`` reports: every token a number converted here; every token a number,
#: some to be converted by an exact parser; some token not a plain decimal number.
CONVERTED, NEEDS_EXACT, NOT_NUMBERS = 0, 1, 2

#: 10**0 ... 10**22, each exact in float64.
_POWERS = np.array([10.0**k for k in range(23)])
_EXACT_INTEGER = 2**53  # the largest of a run of float64 integers without gaps
_MAX_DIGITS = 19  # significant digits that fit a uint64 without overflow
_MAX_EXPONENT = 100_000  # an exponent read beyond this goes to the exact parser
#: The ASCII bytes ``str.split`` separates on, but the newline: tab, VT, FF, CR, 0x1c-0x1f, space.
_SPACE = np.array([byte != 10 and chr(byte).isspace() for byte in range(256)])


@numba.njit(cache=True, nogil=True, boundscheck=False, inline="always")
def _digits(data, i, size, mantissa, digits, lost):  # pragma: no cover - compiled by numba
    """Read a run of digits from ``data[i]`` into the mantissa (leading zeros left out);
    returns (next index, mantissa, significant digits, digits lost, digits read)."""
    start = i
    while i < size:
        d = np.int64(data[i]) - 48
        if d < 0 or d > 9:
            break
        i += 1
        if digits > 0 or d != 0:
            if digits < _MAX_DIGITS:
                mantissa = mantissa * np.uint64(10) + np.uint64(d)
                digits += 1
            else:
                lost = True  # more digits than a uint64 holds: for the exact parser
    return i, mantissa, digits, lost, i - start


@numba.njit(cache=True, nogil=True, boundscheck=False)
def scan_numbers(data, counts, values):  # pragma: no cover - compiled by numba
    """Tokens per line into ``counts`` (one entry per line of ``data``), the numbers into
    ``values`` (room for one per two bytes); returns (tokens, status).

    ``data`` is ASCII with '\\n' between lines; the other bytes ``str.split`` takes for
    whitespace (``_SPACE``) separate tokens.
    """
    powers = _POWERS
    space = _SPACE
    status = CONVERTED
    line = 0
    tokens = 0
    size = data.shape[0]
    i = 0
    while i < size:
        c = data[i]
        if c == 10:
            line += 1
            i += 1
            continue
        if space[c]:
            i += 1
            continue
        counts[line] += 1
        negative = c == 45
        if c == 45 or c == 43:
            i += 1
        i, mantissa, digits, lost, whole = _digits(data, i, size, np.uint64(0), 0, False)
        fraction = 0
        if i < size and data[i] == 46:
            i, mantissa, digits, lost, fraction = _digits(data, i + 1, size, mantissa, digits, lost)
        good = whole + fraction > 0
        exponent = 0
        if good and i < size and (data[i] == 69 or data[i] == 101):
            i += 1
            exponent_negative = i < size and data[i] == 45
            if i < size and (data[i] == 45 or data[i] == 43):
                i += 1
            start = i
            while i < size:
                d = np.int64(data[i]) - 48
                if d < 0 or d > 9:
                    break
                i += 1
                if exponent < _MAX_EXPONENT:
                    exponent = exponent * 10 + d
                else:  # cut short: its fraction digits could bring it back into the fast range
                    lost = True
            good = i > start
            if exponent_negative:
                exponent = -exponent
        if not good or (i < size and data[i] != 10 and not space[data[i]]):
            status = NOT_NUMBERS
            while i < size and data[i] != 10 and not space[data[i]]:  # the rest of the token
                i += 1
            values[tokens] = np.nan
            tokens += 1
            continue
        power = exponent - fraction
        if mantissa == 0 and not lost:
            value = 0.0
        elif lost or mantissa > np.uint64(_EXACT_INTEGER) or power < -22 or power > 22:
            if status == CONVERTED:
                status = NEEDS_EXACT
            value = np.nan
        elif power >= 0:
            value = np.float64(mantissa) * powers[power]
        else:
            value = np.float64(mantissa) / powers[-power]
        values[tokens] = -value if negative else value
        tokens += 1
    return tokens, status
