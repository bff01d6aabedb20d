"""Bézier curves in the four formulations of the lecture, plus derivatives.

* de Casteljau: recursive lerps (any degree),
* Bernstein: ``v(t) = sum_i B_i^n(t) p_i`` (degree up to ``MAX_BERNSTEIN_DEGREE``),
* cubic equation: ``v = a t^3 + b t^2 + c t + d`` with ``[a, b, c, d] = B_BEZ · G_bez``,
* matrix form: ``v = [t^3 t^2 t 1] · B_BEZ · G_bez``.

Control points are stacked ``(n + 1, *point_shape)``; evaluating at ``t`` gives
``t.shape + point_shape``. All maths is float64 and rejects NaN/inf or wrongly shaped input.
"""

from __future__ import annotations

from math import comb

import numpy as np
from numpy.typing import ArrayLike, NDArray

from player.errors import InvalidArgumentError
from player.maths.polynomial import (
    _as_control_array,
    _as_float,
    _check_order,
    _lerp,
    _t_for_points,
    cubic_matrix_form,
)

__all__ = [
    "B_BEZ",
    "MAX_BERNSTEIN_DEGREE",
    "bernstein",
    "bernstein_basis",
    "bezier_bernstein",
    "bezier_cubic_coefficients",
    "bezier_derivative",
    "bezier_matrix_form",
    "de_casteljau",
]

FloatArray = NDArray[np.float64]

#: Highest degree the Bernstein forms take: C(n, n // 2) overflows float64 past degree 1029,
#: and ``bernstein_basis`` builds n + 1 binomials in a Python loop (de Casteljau takes any).
MAX_BERNSTEIN_DEGREE = 1000

#: Cubic Bézier basis matrix: ``[a, b, c, d] = B_BEZ · [p0, p1, p2, p3]`` (read-only).
B_BEZ: FloatArray = np.array(
    [
        [-1, 3, -3, 1],
        [3, -6, 3, 0],
        [-3, 3, 0, 0],
        [1, 0, 0, 0],
    ],
    dtype=np.float64,
)
B_BEZ.setflags(write=False)


def de_casteljau(points: ArrayLike, t: ArrayLike) -> FloatArray:
    """Point on the Bézier curve of any degree by recursive lerps (de Casteljau), vectorized over t.

    ``points`` is ``(n + 1, *point_shape)``; result ``t.shape + point_shape``.
    """
    p = _as_control_array(points, "points", "de_casteljau")
    tt = _as_float(t, "t", "de_casteljau")
    point_shape = p.shape[1:]
    work = np.empty(p.shape[:1] + tt.shape + point_shape, dtype=np.float64)
    work[...] = p.reshape(p.shape[:1] + (1,) * tt.ndim + point_shape)
    u = _t_for_points(tt, len(point_shape))
    # Level k replaces the first m = n - k + 1 points with lerps of neighbours (q, r, ..., v).
    for m in range(p.shape[0] - 1, 0, -1):
        work[:m] = _lerp(u, work[:m], work[1 : m + 1])
    return work[0, ...].copy()


def _check_degree_index(n: int, i: int | None, func: str) -> None:
    """Check ``n`` is an integer in ``0 .. MAX_BERNSTEIN_DEGREE`` and, when given, ``0 <= i <= n``
    (before any work: a huge degree overflowed the binomials or ran a loop for hours)."""
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
        raise InvalidArgumentError(f"{func}: degree n must be a non-negative integer, got {n!r}", field="n")
    if n > MAX_BERNSTEIN_DEGREE:
        raise InvalidArgumentError(
            f"{func}: degree n must be at most {MAX_BERNSTEIN_DEGREE}, got {n} (de_casteljau takes any)",
            field="n",
        )
    if i is not None and (isinstance(i, bool) or not isinstance(i, (int, np.integer)) or not 0 <= i <= n):
        raise InvalidArgumentError(f"{func}: index i must be an integer in [0, {n}], got {i!r}", field="i")


def bernstein(n: int, i: int, t: ArrayLike) -> FloatArray:
    """Bernstein polynomial ``B_i^n(t) = C(n, i) (1 - t)^(n - i) t^i``: weight of point i."""
    _check_degree_index(n, i, "bernstein")
    tt = _as_float(t, "t", "bernstein")
    return np.asarray(comb(int(n), int(i)) * (1.0 - tt) ** (n - i) * tt**i)


def bernstein_basis(n: int, t: ArrayLike) -> FloatArray:
    """All degree-n Bernstein polynomials at t, shape ``t.shape + (n + 1,)``; they sum to 1."""
    _check_degree_index(n, None, "bernstein_basis")
    n = int(n)
    tt = _as_float(t, "t", "bernstein_basis")[..., None]
    i = np.arange(n + 1)
    binomials = np.array([comb(n, k) for k in range(n + 1)], dtype=np.float64)
    return binomials * (1.0 - tt) ** (n - i) * tt**i


def bezier_bernstein(points: ArrayLike, t: ArrayLike) -> FloatArray:
    """Bézier curve of degree up to ``MAX_BERNSTEIN_DEGREE`` as ``sum_i B_i^n(t) p_i`` (Bernstein form).

    Result shape ``t.shape + point_shape``.
    """
    p = _as_control_array(points, "points", "bezier_bernstein")
    if p.shape[0] - 1 > MAX_BERNSTEIN_DEGREE:
        raise InvalidArgumentError(
            f"bezier_bernstein: at most {MAX_BERNSTEIN_DEGREE + 1} points (degree {MAX_BERNSTEIN_DEGREE}), "
            f"got {p.shape[0]} (de_casteljau takes any degree)",
            field="points",
        )
    basis = bernstein_basis(p.shape[0] - 1, _as_float(t, "t", "bezier_bernstein"))
    return np.tensordot(basis, p, axes=(-1, 0))


def bezier_cubic_coefficients(points: ArrayLike) -> FloatArray:
    """Cubic coefficients ``[a, b, c, d] = B_BEZ · G_bez`` of 4 points, ``(4, *point_shape)``.

    Precomputing them makes evaluation a Horner loop (``evaluate_polynomial``).
    """
    p = _as_control_array(points, "points", "bezier_cubic_coefficients", count=4)
    return np.tensordot(B_BEZ, p, axes=(1, 0))


def bezier_matrix_form(points: ArrayLike, t: ArrayLike) -> FloatArray:
    """Cubic Bézier in matrix form ``[t^3 t^2 t 1] · B_BEZ · G_bez``; ``t.shape + point_shape``."""
    p = _as_control_array(points, "points", "bezier_matrix_form", count=4)
    return cubic_matrix_form(B_BEZ, p, t)


def bezier_derivative(points: ArrayLike, t: ArrayLike, order: int = 1) -> FloatArray:
    """``order``-th derivative (1 velocity, 2 acceleration) of a Bézier curve of any degree.

    Uses the hodograph ``n (p_{i+1} - p_i)`` repeatedly, then de Casteljau; zeros once order > n.
    """
    func = "bezier_derivative"
    p = _as_control_array(points, "points", func)
    order = _check_order(order, func)
    tt = _as_float(t, "t", func)
    degree = p.shape[0] - 1
    if order > degree:
        return np.zeros(tt.shape + p.shape[1:], dtype=np.float64)
    for k in range(order):
        p = (degree - k) * np.diff(p, axis=0)
    return de_casteljau(p, tt)
