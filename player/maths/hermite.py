"""Cubic Hermite curves: end positions p0, p1 and end velocities v0, v1 (the keyframe span form).

``[A, B, C, D] = B_HRM · [p0, p1, v0, v1]`` and ``v(u) = A u^3 + B u^2 + C u + D``. Bézier and
Hermite are two geometries of the same cubic, related by ``C = B_BEZ·G_bez = B_HRM·G_hrm``.
For a key span ``[t0, t1]`` the tangents are scaled by ``(t1 - t0)`` (``duration=``) so the curve
runs over the normalised parameter ``u = inv_lerp(time, t0, t1)`` in [0, 1].
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np
from numpy.typing import ArrayLike, NDArray

from player.errors import InvalidArgumentError
from player.maths.bezier import B_BEZ
from player.maths.polynomial import (
    _as_control_array,
    _as_float,
    _check_order,
    _derivative_coefficients,
    _horner,
    _not_broadcasting,
    cubic_matrix_form,
    cubic_power_basis,
)

__all__ = [
    "BEZIER_TO_HERMITE",
    "B_HRM",
    "B_HRM_INVERSE",
    "HERMITE_TO_BEZIER",
    "bezier_to_hermite",
    "cubic_matrix_form",
    "cubic_power_basis",
    "hermite",
    "hermite_coefficients",
    "hermite_derivative",
    "hermite_to_bezier",
]

FloatArray = NDArray[np.float64]

#: Hermite basis matrix: ``[A, B, C, D] = B_HRM · [p0, p1, v0, v1]`` (read-only).
B_HRM: FloatArray = np.array(
    [
        [2, -2, 1, 1],
        [-3, 3, -2, -1],
        [0, 0, 1, 0],
        [1, 0, 0, 0],
    ],
    dtype=np.float64,
)
B_HRM.setflags(write=False)

#: The constraint matrix ``[p0, p1, v0, v1] = B_HRM_INVERSE · [a, b, c, d]`` (read-only).
B_HRM_INVERSE: FloatArray = np.array(
    [
        [0, 0, 0, 1],
        [1, 1, 1, 1],
        [0, 0, 1, 0],
        [3, 2, 1, 0],
    ],
    dtype=np.float64,
)
B_HRM_INVERSE.setflags(write=False)


def _exact_solve(a: FloatArray, b: FloatArray) -> FloatArray:
    """Solve ``a x = b`` for small integer matrices in exact rational arithmetic (Gauss-Jordan).

    Keeps the constant conversion matrices free of LAPACK round-off (1/3 is correctly rounded).
    """
    n = a.shape[0]
    rows = [[Fraction(int(v)) for v in a[r]] + [Fraction(int(v)) for v in b[r]] for r in range(n)]
    for col in range(n):
        pivot = next(r for r in range(col, n) if rows[r][col] != 0)
        rows[col], rows[pivot] = rows[pivot], rows[col]
        head = rows[col][col]
        rows[col] = [v / head for v in rows[col]]
        for r in range(n):
            if r != col and rows[r][col] != 0:
                factor = rows[r][col]
                rows[r] = [v - factor * w for v, w in zip(rows[r], rows[col], strict=True)]
    return np.array([[float(v) for v in row[n:]] for row in rows], dtype=np.float64)


#: ``G_hrm = B_HRM^-1 · B_BEZ · G_bez`` (exact integers: p0=P0, p1=P3, v0=3(P1-P0), v1=3(P3-P2)).
BEZIER_TO_HERMITE: FloatArray = B_HRM_INVERSE @ B_BEZ
BEZIER_TO_HERMITE.setflags(write=False)

#: ``G_bez = B_BEZ^-1 · B_HRM · G_hrm`` (P0=p0, P1=p0+v0/3, P2=p1-v1/3, P3=p1).
HERMITE_TO_BEZIER: FloatArray = _exact_solve(B_BEZ, B_HRM)
HERMITE_TO_BEZIER.setflags(write=False)


def hermite_coefficients(
    p0: ArrayLike,
    p1: ArrayLike,
    v0: ArrayLike,
    v1: ArrayLike,
    *,
    duration: ArrayLike | None = None,
) -> FloatArray:
    """Cubic coefficients ``[A, B, C, D] = B_HRM · [p0, p1, v0, v1]``, shape ``(4, *broadcast)``.

    Closed form, vectorized over spans; ``duration=(t1 - t0)`` first scales v0, v1 (last slide).
    """
    func = "hermite_coefficients"
    a0 = _as_float(p0, "p0", func)
    a1 = _as_float(p1, "p1", func)
    w0 = _as_float(v0, "v0", func)
    w1 = _as_float(v1, "v1", func)
    if duration is not None:
        span = _as_float(duration, "duration", func)
        try:
            w0 = w0 * span
            w1 = w1 * span
        except ValueError:
            raise InvalidArgumentError(
                f"{func}: duration shape {span.shape} does not broadcast with v0{w0.shape}, v1{w1.shape}",
                field="duration",
            ) from None
    try:
        shape = np.broadcast_shapes(a0.shape, a1.shape, w0.shape, w1.shape)
    except ValueError:
        raise InvalidArgumentError(
            f"{func}: shapes p0{a0.shape}, p1{a1.shape}, v0{w0.shape}, v1{w1.shape} do not broadcast",
            field=_not_broadcasting(("p0", a0.shape), ("p1", a1.shape), ("v0", w0.shape), ("v1", w1.shape)),
        ) from None
    out = np.empty((4, *shape), dtype=np.float64)
    out[0] = 2.0 * a0 - 2.0 * a1 + w0 + w1
    out[1] = 3.0 * a1 - 3.0 * a0 - 2.0 * w0 - w1
    out[2] = w0
    out[3] = a0
    return out


def hermite(t: ArrayLike, p0: ArrayLike, p1: ArrayLike, v0: ArrayLike, v1: ArrayLike) -> FloatArray:
    """Hermite curve value at t (Horner on the B_HRM coefficients); ``t.shape + point_shape``."""
    coefficients = hermite_coefficients(p0, p1, v0, v1)
    return _horner(coefficients, _as_float(t, "t", "hermite"))


def hermite_derivative(
    t: ArrayLike,
    p0: ArrayLike,
    p1: ArrayLike,
    v0: ArrayLike,
    v1: ArrayLike,
    order: int = 1,
) -> FloatArray:
    """``order``-th derivative of the Hermite curve in u (1 velocity, 2 acceleration; >3 is 0).

    Shape ``t.shape + point_shape``; divide by ``(t1 - t0)**order`` for derivatives in real time.
    """
    func = "hermite_derivative"
    order = _check_order(order, func)
    coefficients = _derivative_coefficients(hermite_coefficients(p0, p1, v0, v1), order)
    return _horner(coefficients, _as_float(t, "t", func))


def bezier_to_hermite(points: ArrayLike) -> FloatArray:
    """Hermite geometry ``[p0, p1, v0, v1]`` of the same cubic as 4 Bézier control points.

    Uses ``B_HRM^-1 · B_BEZ`` from ``B_BEZ·G_bez = B_HRM·G_hrm``; result ``(4, *point_shape)``.
    """
    p = _as_control_array(points, "points", "bezier_to_hermite", count=4)
    return np.tensordot(BEZIER_TO_HERMITE, p, axes=(1, 0))


def hermite_to_bezier(geometry: ArrayLike) -> FloatArray:
    """Bézier control points of the Hermite geometry ``[p0, p1, v0, v1]``, ``(4, *point_shape)``.

    Uses ``B_BEZ^-1 · B_HRM``, the inverse of the conversion in ``bezier_to_hermite``.
    """
    g = _as_control_array(geometry, "geometry", "hermite_to_bezier", count=4)
    return np.tensordot(HERMITE_TO_BEZIER, g, axes=(1, 0))
