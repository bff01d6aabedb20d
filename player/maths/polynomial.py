"""Polynomial building blocks for curves: lerp, inverse lerp, Horner evaluation, derivatives.

Coefficient arrays are stored highest degree first, shaped ``(n + 1, *point_shape)``, so the
cubic ``a t^3 + b t^2 + c t + d`` is ``[a, b, c, d]``. Evaluating at ``t`` of any shape gives
``t.shape + point_shape``. Everything is computed in float64 and rejects NaN/inf input.
"""

from __future__ import annotations

import numbers

import numpy as np
from numpy.typing import ArrayLike, NDArray

from player.errors import InvalidArgumentError
from player.maths.numbers import real_array

__all__ = [
    "cubic",
    "cubic_matrix_form",
    "cubic_power_basis",
    "evaluate_polynomial",
    "inv_lerp",
    "lerp",
    "linear",
    "polynomial_derivative",
    "quadratic",
]

FloatArray = NDArray[np.float64]


# --------------------------------------------------------------------------- validation helpers
# Shared (private) by bezier.py and hermite.py so every module reports bad input the same way.


def _as_float(value: ArrayLike, name: str, func: str) -> FloatArray:
    """Convert ``value`` to float64, raising InvalidArgumentError if ragged or non-finite."""
    try:
        array = real_array(value, name, copy=False)
    except InvalidArgumentError as error:
        raise InvalidArgumentError(f"{func}: {error}", field=name) from None
    if not np.isfinite(array).all():
        raise InvalidArgumentError(f"{func}: {name} contains NaN or infinite values", field=name)
    return array


def _as_control_array(value: ArrayLike, name: str, func: str, count: int | None = None) -> FloatArray:
    """Convert a stacked ``(k, *point_shape)`` array (control points, coefficients) and check k."""
    array = _as_float(value, name, func)
    if array.ndim == 0:
        raise InvalidArgumentError(
            f"{func}: {name} must have shape (k, *point_shape) stacked on axis 0, got a scalar",
            field=name,
        )
    if count is not None and array.shape[0] != count:
        raise InvalidArgumentError(
            f"{func}: {name} must have exactly {count} entries along axis 0, got shape {array.shape}",
            field=name,
        )
    if array.shape[0] == 0:
        raise InvalidArgumentError(f"{func}: {name} must have at least one entry along axis 0", field=name)
    return array


def _not_broadcasting(*named: tuple[str, tuple[int, ...]]) -> str:
    """The name of the first (name, shape) that does not broadcast with those before it (the
    argument a broadcast error is about); the last one's when each pair alone would."""
    shape: tuple[int, ...] = ()
    for name, own in named:
        try:
            shape = np.broadcast_shapes(shape, own)
        except ValueError:
            return name
    return named[-1][0]


def _check_order(order: int, func: str) -> int:
    """Return ``order`` as an int after checking it is a non-negative integer (not a bool)."""
    if isinstance(order, bool) or not isinstance(order, numbers.Integral) or order < 0:
        raise InvalidArgumentError(
            f"{func}: derivative order must be a non-negative integer, got {order!r}", field="order"
        )
    return int(order)


def _t_for_points(t: FloatArray, point_ndim: int) -> FloatArray:
    """Reshape parameters ``t`` so they broadcast as ``t.shape + point_shape``."""
    return t.reshape(t.shape + (1,) * point_ndim)


def _lerp(t: ArrayLike, a: ArrayLike, b: ArrayLike) -> FloatArray:
    """Unchecked ``(1 - t) a + t b`` used inside the vectorized de Casteljau loop."""
    return (1.0 - t) * a + t * b


def _horner(coefficients: FloatArray, t: FloatArray) -> FloatArray:
    """Unchecked Horner evaluation (highest first); result ``t.shape + point_shape``."""
    point_shape = coefficients.shape[1:]
    tt = _t_for_points(t, len(point_shape))
    result = np.empty(t.shape + point_shape, dtype=np.float64)
    result[...] = coefficients[0]
    for coefficient in coefficients[1:]:
        result *= tt
        result += coefficient
    return result


def _derivative_coefficients(coefficients: FloatArray, order: int) -> FloatArray:
    """Unchecked ``order``-th derivative of a highest-first stack (``[0]`` past the degree)."""
    result = coefficients
    for _ in range(order):
        degree = result.shape[0] - 1
        if degree == 0:
            return np.zeros((1, *coefficients.shape[1:]), dtype=np.float64)
        powers = np.arange(degree, 0, -1, dtype=np.float64)
        result = result[:-1] * powers.reshape((degree,) + (1,) * (coefficients.ndim - 1))
    return np.array(result, dtype=np.float64)


# --------------------------------------------------------------------------- interpolation


def lerp(t: ArrayLike, a: ArrayLike, b: ArrayLike) -> FloatArray:
    """Linear interpolation ``(1 - t) a + t b`` (seed's Lerp), with ordinary numpy broadcasting.

    For points of shape ``(..., dim)`` pass ``t[..., None]``; ``t`` outside [0, 1] extrapolates.
    """
    tt = _as_float(t, "t", "lerp")
    aa = _as_float(a, "a", "lerp")
    bb = _as_float(b, "b", "lerp")
    try:
        return np.asarray(_lerp(tt, aa, bb), dtype=np.float64)
    except ValueError:
        raise InvalidArgumentError(
            f"lerp: shapes t{tt.shape}, a{aa.shape}, b{bb.shape} do not broadcast",
            field=_not_broadcasting(("t", tt.shape), ("a", aa.shape), ("b", bb.shape)),
        ) from None


def inv_lerp(x: ArrayLike, t0: ArrayLike, t1: ArrayLike) -> FloatArray:
    """Inverse lerp ``(x - t0) / (t1 - t0)``: maps a time in a key span to its local parameter u.

    Broadcasts like numpy; raises InvalidArgumentError if ``t0 == t1`` anywhere (empty span).
    """
    xx = _as_float(x, "x", "inv_lerp")
    a = _as_float(t0, "t0", "inv_lerp")
    b = _as_float(t1, "t1", "inv_lerp")
    try:
        span = b - a
        numerator = xx - a
        np.broadcast_shapes(numerator.shape, span.shape)
    except ValueError:
        raise InvalidArgumentError(
            f"inv_lerp: shapes x{xx.shape}, t0{a.shape}, t1{b.shape} do not broadcast",
            field=_not_broadcasting(("x", xx.shape), ("t0", a.shape), ("t1", b.shape)),
        ) from None
    if np.any(span == 0.0):
        raise InvalidArgumentError("inv_lerp: t0 == t1 (zero-length interval), cannot divide", field="t1")
    return np.asarray(numerator / span, dtype=np.float64)


# --------------------------------------------------------------------------- polynomials


def evaluate_polynomial(coefficients: ArrayLike, t: ArrayLike) -> FloatArray:
    """Evaluate ``sum c_k t^(n-k)`` by Horner's rule (seed's ``D + u(C + u(B + uA))``).

    ``coefficients`` is ``(n + 1, *point_shape)``, highest first; result ``t.shape + point_shape``.
    """
    c = _as_control_array(coefficients, "coefficients", "evaluate_polynomial")
    return _horner(c, _as_float(t, "t", "evaluate_polynomial"))


def polynomial_derivative(coefficients: ArrayLike, order: int = 1) -> FloatArray:
    """Coefficients (highest first) of the ``order``-th derivative; ``[0]`` once order > degree.

    Unlike ``numpy.polyder`` the zero polynomial is returned as one zero row, so it still evaluates.
    """
    c = _as_control_array(coefficients, "coefficients", "polynomial_derivative")
    return _derivative_coefficients(c, _check_order(order, "polynomial_derivative"))


def _stacked(func: str, names: str, *values: ArrayLike) -> FloatArray:
    """Broadcast the given coefficients together and stack them highest first along axis 0."""
    arrays = [_as_float(v, n, func) for v, n in zip(values, names.split(), strict=True)]
    try:
        return np.stack(np.broadcast_arrays(*arrays))
    except ValueError:
        shapes = ", ".join(f"{n}{a.shape}" for n, a in zip(names.split(), arrays, strict=True))
        raise InvalidArgumentError(
            f"{func}: coefficient shapes {shapes} do not broadcast",
            field=_not_broadcasting(*((n, a.shape) for n, a in zip(names.split(), arrays, strict=True))),
        ) from None


def linear(t: ArrayLike, a: ArrayLike, b: ArrayLike) -> FloatArray:
    """Linear polynomial ``a t + b``; result ``t.shape + broadcast(a, b).shape``."""
    return _horner(_stacked("linear", "a b", a, b), _as_float(t, "t", "linear"))


def quadratic(t: ArrayLike, a: ArrayLike, b: ArrayLike, c: ArrayLike) -> FloatArray:
    """Quadratic polynomial ``a t^2 + b t + c`` by Horner; result ``t.shape + point_shape``."""
    return _horner(_stacked("quadratic", "a b c", a, b, c), _as_float(t, "t", "quadratic"))


def cubic(t: ArrayLike, a: ArrayLike, b: ArrayLike, c: ArrayLike, d: ArrayLike) -> FloatArray:
    """Cubic polynomial ``a t^3 + b t^2 + c t + d`` by Horner; result ``t.shape + point_shape``."""
    return _horner(_stacked("cubic", "a b c d", a, b, c, d), _as_float(t, "t", "cubic"))


# --------------------------------------------------------------------------- cubic matrix form


def _power_row(t: FloatArray, order: int) -> FloatArray:
    """Unchecked ``d^order/dt^order [t^3, t^2, t, 1]``, shape ``t.shape + (4,)``."""
    row = np.zeros((*t.shape, 4), dtype=np.float64)
    if order == 0:
        row[..., 0] = t * t * t
        row[..., 1] = t * t
        row[..., 2] = t
        row[..., 3] = 1.0
    elif order == 1:
        row[..., 0] = 3.0 * t * t
        row[..., 1] = 2.0 * t
        row[..., 2] = 1.0
    elif order == 2:
        row[..., 0] = 6.0 * t
        row[..., 1] = 2.0
    elif order == 3:
        row[..., 0] = 6.0
    return row


def cubic_power_basis(t: ArrayLike, order: int = 0) -> FloatArray:
    """The row ``[t^3 t^2 t 1]`` (order 0), ``[3t^2 2t 1 0]`` (1), ``[6t 2 0 0]`` (2), ...

    Shape ``t.shape + (4,)``; orders above 3 give zeros. It is the ``t`` vector of ``v = t·B·G``.
    """
    return _power_row(_as_float(t, "t", "cubic_power_basis"), _check_order(order, "cubic_power_basis"))


def cubic_matrix_form(basis: ArrayLike, geometry: ArrayLike, t: ArrayLike, order: int = 0) -> FloatArray:
    """Evaluate a cubic in matrix form ``v = [t^3 t^2 t 1] · basis · geometry`` (or a derivative).

    ``basis`` is 4x4 (B_BEZ, B_HRM, ...), ``geometry`` ``(4, *point_shape)``; ``order`` 1/2 use the
    ``[3t^2 2t 1 0]`` / ``[6t 2 0 0]`` rows. Result shape ``t.shape + point_shape``.
    """
    func = "cubic_matrix_form"
    m = _as_float(basis, "basis", func)
    if m.shape != (4, 4):
        raise InvalidArgumentError(f"{func}: basis must be a 4x4 matrix, got shape {m.shape}", field="basis")
    g = _as_control_array(geometry, "geometry", func, count=4)
    row = _power_row(_as_float(t, "t", func), _check_order(order, func))
    coefficients = np.tensordot(m, g, axes=(1, 0))  # C = B · G, shape (4, *point_shape)
    return np.tensordot(row, coefficients, axes=(-1, 0))
