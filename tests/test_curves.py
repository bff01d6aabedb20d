"""Tests for player.maths.polynomial, .bezier and .hermite against the lecture's formulas."""

from __future__ import annotations

from math import comb

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from player.errors import InvalidArgumentError
from player.maths import quaternion
from player.maths.bezier import (
    B_BEZ,
    MAX_BERNSTEIN_DEGREE,
    bernstein,
    bernstein_basis,
    bezier_bernstein,
    bezier_cubic_coefficients,
    bezier_derivative,
    bezier_matrix_form,
    de_casteljau,
)
from player.maths.hermite import (
    B_HRM,
    B_HRM_INVERSE,
    BEZIER_TO_HERMITE,
    HERMITE_TO_BEZIER,
    bezier_to_hermite,
    cubic_matrix_form,
    cubic_power_basis,
    hermite,
    hermite_coefficients,
    hermite_derivative,
    hermite_to_bezier,
)
from player.maths.polynomial import (
    cubic,
    evaluate_polynomial,
    inv_lerp,
    lerp,
    linear,
    polynomial_derivative,
    quadratic,
)

# The seed's literal matrices (lecture "Forma matricial cúbica" and "Forma de Hermite").
SEED_B_BEZ = [[-1, 3, -3, 1], [3, -6, 3, 0], [-3, 3, 0, 0], [1, 0, 0, 0]]
SEED_B_HRM = [[2, -2, 1, 1], [-3, 3, -2, -1], [0, 0, 1, 0], [1, 0, 0, 0]]
SEED_B_HRM_INVERSE = [[0, 0, 0, 1], [1, 1, 1, 1], [0, 0, 1, 0], [3, 2, 1, 0]]

POINT_SHAPES = [(), (1,), (2,), (3,), (4,)]
FINITE = st.floats(min_value=-1e3, max_value=1e3, allow_nan=False, allow_infinity=False)
UNIT = st.floats(min_value=0.0, max_value=1.0)


def _ts(rng: np.random.Generator, count: int = 101) -> np.ndarray:
    """Parameters on [0, 1] including the end points, plus random interior values."""
    return np.concatenate([np.linspace(0.0, 1.0, count), rng.uniform(0.0, 1.0, count)])


def _cubic_forms(points: np.ndarray, t: np.ndarray) -> list[np.ndarray]:
    """The four Bézier cubic formulations of the lecture, evaluated at t."""
    a, b, c, d = bezier_cubic_coefficients(points)
    return [
        de_casteljau(points, t),
        bezier_bernstein(points, t),
        cubic(t, a, b, c, d),
        bezier_matrix_form(points, t),
    ]


def _central(f, t: np.ndarray, h: float) -> np.ndarray:
    """Central finite difference (f(t+h) - f(t-h)) / 2h."""
    return (f(t + h) - f(t - h)) / (2.0 * h)


# --------------------------------------------------------------------------- matrices


def test_basis_matrices_are_the_seed_matrices_and_read_only():
    np.testing.assert_array_equal(B_BEZ, np.array(SEED_B_BEZ, dtype=float))
    np.testing.assert_array_equal(B_HRM, np.array(SEED_B_HRM, dtype=float))
    np.testing.assert_array_equal(B_HRM_INVERSE, np.array(SEED_B_HRM_INVERSE, dtype=float))
    for matrix in (B_BEZ, B_HRM, B_HRM_INVERSE, BEZIER_TO_HERMITE, HERMITE_TO_BEZIER):
        assert matrix.dtype == np.float64
        assert not matrix.flags.writeable
        with pytest.raises(ValueError, match="read-only"):
            matrix[0, 0] = 42.0


def test_hermite_inverse_times_basis_is_identity():
    np.testing.assert_array_equal(B_HRM_INVERSE @ B_HRM, np.eye(4))
    np.testing.assert_array_equal(B_HRM @ B_HRM_INVERSE, np.eye(4))


def test_conversion_matrices():
    # B_HRM^-1 · B_BEZ is exact integers: p0=P0, p1=P3, v0=3(P1-P0), v1=3(P3-P2).
    expected = [[1, 0, 0, 0], [0, 0, 0, 1], [-3, 3, 0, 0], [0, 0, -3, 3]]
    np.testing.assert_array_equal(BEZIER_TO_HERMITE, np.array(expected, dtype=float))
    third = 1.0 / 3.0
    expected_back = [[1, 0, 0, 0], [1, 0, third, 0], [0, 1, 0, -third], [0, 1, 0, 0]]
    np.testing.assert_array_equal(HERMITE_TO_BEZIER, np.array(expected_back))
    np.testing.assert_allclose(HERMITE_TO_BEZIER @ BEZIER_TO_HERMITE, np.eye(4), atol=1e-15)
    # C = B_BEZ · G_bez = B_HRM · G_hrm
    np.testing.assert_allclose(B_HRM @ BEZIER_TO_HERMITE, B_BEZ, atol=0)


# --------------------------------------------------------------------------- Bézier forms


@pytest.mark.parametrize("point_shape", POINT_SHAPES)
def test_four_cubic_bezier_formulations_agree(point_shape):
    rng = np.random.default_rng(1234 + len(point_shape) + sum(point_shape))
    t = _ts(rng)
    for _ in range(20):
        points = rng.normal(scale=3.0, size=(4, *point_shape))
        forms = _cubic_forms(points, t)
        for form in forms:
            assert form.shape == t.shape + point_shape
            np.testing.assert_allclose(form, forms[0], rtol=0, atol=1e-12)


@pytest.mark.parametrize("point_shape", POINT_SHAPES)
def test_bezier_interpolates_end_points(point_shape):
    rng = np.random.default_rng(7)
    points = rng.normal(size=(4, *point_shape))
    for form in _cubic_forms(points, np.array([0.0, 1.0])):
        np.testing.assert_allclose(form[0], points[0], atol=1e-14)
        np.testing.assert_allclose(form[1], points[3], atol=1e-14)


def test_seed_expanded_cubic_bernstein_polynomials():
    t = np.linspace(-0.5, 1.5, 41)
    expected = np.stack(
        [
            -(t**3) + 3 * t**2 - 3 * t + 1,
            3 * t**3 - 6 * t**2 + 3 * t,
            -3 * t**3 + 3 * t**2,
            t**3,
        ],
        axis=-1,
    )
    np.testing.assert_allclose(bernstein_basis(3, t), expected, atol=1e-12)
    np.testing.assert_allclose(cubic_power_basis(t) @ B_BEZ, expected, atol=1e-12)


@pytest.mark.parametrize("degree", range(1, 8))
@pytest.mark.parametrize("point_shape", [(), (2,), (3,)])
def test_de_casteljau_equals_bernstein_any_degree(degree, point_shape):
    rng = np.random.default_rng(100 * degree + len(point_shape))
    points = rng.normal(scale=2.0, size=(degree + 1, *point_shape))
    t = _ts(rng)
    np.testing.assert_allclose(de_casteljau(points, t), bezier_bernstein(points, t), rtol=0, atol=1e-12)


def test_degree_zero_and_one_bezier():
    t = np.linspace(0, 1, 11)
    np.testing.assert_allclose(de_casteljau([[1.0, 2.0]], t), np.tile([1.0, 2.0], (11, 1)))
    np.testing.assert_allclose(de_casteljau([2.0, 5.0], t), lerp(t, 2.0, 5.0))


@pytest.mark.parametrize("n", range(11))
def test_bernstein_partition_of_unity_and_non_negative(n):
    t = np.linspace(0.0, 1.0, 257)
    basis = bernstein_basis(n, t)
    assert basis.shape == (257, n + 1)
    np.testing.assert_allclose(basis.sum(axis=-1), 1.0, atol=1e-13)
    assert (basis >= 0.0).all()
    for i in range(n + 1):
        np.testing.assert_allclose(bernstein(n, i, t), basis[:, i], atol=1e-15)
        np.testing.assert_allclose(bernstein(n, i, t), comb(n, i) * (1 - t) ** (n - i) * t**i)


def test_bernstein_forms_refuse_degrees_past_their_limit_before_any_work():
    """Degree 1100 raised a bare OverflowError from the binomials; 10**9 ran a Python loop."""
    basis = bernstein_basis(MAX_BERNSTEIN_DEGREE, np.linspace(0.0, 1.0, 9))
    np.testing.assert_allclose(basis.sum(axis=-1), 1.0)
    for call, field in (
        (lambda: bernstein(1100, 550, 0.5), "n"),
        (lambda: bernstein_basis(1100, 0.5), "n"),
        (lambda: bernstein_basis(10**9, 0.5), "n"),
        (lambda: bezier_bernstein([[0.0]] * 1100, 0.5), "points"),
    ):
        with pytest.raises(InvalidArgumentError, match="at most") as caught:
            call()
        assert caught.value.field == field
    assert de_casteljau([[0.0]] * 1100, 0.5).shape == (1,)


@settings(max_examples=200, deadline=None)
@given(n=st.integers(min_value=0, max_value=10), t=UNIT)
def test_bernstein_sum_property(n, t):
    basis = bernstein_basis(n, t)
    assert basis.shape == (n + 1,)
    assert abs(float(basis.sum()) - 1.0) < 1e-12
    assert (basis >= 0.0).all()


def test_bezier_cubic_coefficients_match_seed_formulas():
    rng = np.random.default_rng(3)
    p0, p1, p2, p3 = points = rng.normal(size=(4, 3))
    a, b, c, d = bezier_cubic_coefficients(points)
    np.testing.assert_allclose(a, -p0 + 3 * p1 - 3 * p2 + p3, atol=1e-14)
    np.testing.assert_allclose(b, 3 * p0 - 6 * p1 + 3 * p2, atol=1e-14)
    np.testing.assert_allclose(c, -3 * p0 + 3 * p1, atol=1e-14)
    np.testing.assert_allclose(d, p0, atol=0)


# --------------------------------------------------------------------------- Hermite


@pytest.mark.parametrize("point_shape", POINT_SHAPES)
def test_hermite_coefficients_reproduce_end_conditions(point_shape):
    rng = np.random.default_rng(11)
    p0, p1, v0, v1 = rng.normal(size=(4, *point_shape))
    coefficients = hermite_coefficients(p0, p1, v0, v1)
    assert coefficients.shape == (4, *point_shape)
    geometry = np.stack([p0, p1, v0, v1])
    np.testing.assert_allclose(coefficients, np.tensordot(B_HRM, geometry, 1), atol=1e-14)
    u = np.array([0.0, 1.0])
    value = evaluate_polynomial(coefficients, u)
    slope = evaluate_polynomial(polynomial_derivative(coefficients), u)
    np.testing.assert_allclose(value[0], p0, atol=1e-14)
    np.testing.assert_allclose(value[1], p1, atol=1e-14)
    np.testing.assert_allclose(slope[0], v0, atol=1e-14)
    np.testing.assert_allclose(slope[1], v1, atol=1e-14)
    np.testing.assert_allclose(hermite(u, p0, p1, v0, v1), value, atol=0)
    np.testing.assert_allclose(hermite_derivative(u, p0, p1, v0, v1), slope, atol=0)
    # B_HRM_INVERSE maps the coefficients back to the geometry (the seed's constraint system).
    np.testing.assert_allclose(np.tensordot(B_HRM_INVERSE, coefficients, 1), geometry, atol=1e-13)


def test_hermite_coefficients_vectorized_over_spans():
    rng = np.random.default_rng(12)
    spans, dim = 50, 3
    p0, p1, v0, v1 = rng.normal(size=(4, spans, dim))
    coefficients = hermite_coefficients(p0, p1, v0, v1)
    assert coefficients.shape == (4, spans, dim)
    for s in range(spans):
        expected = B_HRM @ np.stack([p0[s], p1[s], v0[s], v1[s]])
        np.testing.assert_allclose(coefficients[:, s], expected, atol=1e-13)
    # Broadcasting: scalar velocities with per-span positions.
    broadcast = hermite_coefficients(p0, p1, 0.0, 0.0)
    assert broadcast.shape == (4, spans, dim)
    np.testing.assert_array_equal(broadcast[2], 0.0)


def test_hermite_coefficients_scaled_by_span_duration():
    # Last slide: [a b c d] = B_HRM · [p0, p1, (t1 - t0) v0, (t1 - t0) v1].
    rng = np.random.default_rng(13)
    t0 = np.sort(rng.uniform(0, 10, size=8))
    t1 = t0 + rng.uniform(0.1, 3.0, size=8)
    p0, p1, v0, v1 = rng.normal(size=(4, 8, 2))
    span = (t1 - t0)[:, None]
    coefficients = hermite_coefficients(p0, p1, v0, v1, duration=span)
    np.testing.assert_allclose(coefficients, hermite_coefficients(p0, p1, span * v0, span * v1), atol=0)
    # d/dtime at the keys equals the unscaled tangents.
    for s in range(8):
        c = coefficients[:, s]
        slope = evaluate_polynomial(polynomial_derivative(c), np.array([0.0, 1.0]))
        np.testing.assert_allclose(slope[0] / (t1[s] - t0[s]), v0[s], atol=1e-12)
        np.testing.assert_allclose(slope[1] / (t1[s] - t0[s]), v1[s], atol=1e-12)
        # A time inside the span evaluates through inv_lerp + Horner.
        time = 0.3 * t0[s] + 0.7 * t1[s]
        u = inv_lerp(time, t0[s], t1[s])
        np.testing.assert_allclose(u, 0.7, atol=1e-12)
        np.testing.assert_allclose(
            evaluate_polynomial(c, u),
            cubic_matrix_form(B_HRM, np.stack([p0[s], p1[s], span[s] * v0[s], span[s] * v1[s]]), u),
            atol=1e-12,
        )


@pytest.mark.parametrize("point_shape", POINT_SHAPES)
def test_hermite_equals_matrix_form(point_shape):
    rng = np.random.default_rng(14)
    t = _ts(rng)
    geometry = rng.normal(size=(4, *point_shape))
    for order in range(4):
        np.testing.assert_allclose(
            hermite_derivative(t, *geometry, order=order),
            cubic_matrix_form(B_HRM, geometry, t, order=order),
            atol=1e-12,
        )
    np.testing.assert_allclose(hermite(t, *geometry), cubic_matrix_form(B_HRM, geometry, t), atol=1e-12)


@pytest.mark.parametrize("point_shape", POINT_SHAPES)
def test_bezier_hermite_round_trip_and_same_curve(point_shape):
    rng = np.random.default_rng(15)
    t = _ts(rng, 200)
    for _ in range(10):
        points = rng.normal(scale=2.0, size=(4, *point_shape))
        geometry = bezier_to_hermite(points)
        assert geometry.shape == (4, *point_shape)
        np.testing.assert_allclose(hermite_to_bezier(geometry), points, atol=1e-13)
        np.testing.assert_allclose(geometry[0], points[0], atol=0)
        np.testing.assert_allclose(geometry[1], points[3], atol=0)
        np.testing.assert_allclose(geometry[2], 3 * (points[1] - points[0]), atol=1e-13)
        np.testing.assert_allclose(geometry[3], 3 * (points[3] - points[2]), atol=1e-13)
        np.testing.assert_allclose(hermite(t, *geometry), de_casteljau(points, t), atol=1e-12)
        np.testing.assert_allclose(hermite_derivative(t, *geometry), bezier_derivative(points, t), atol=1e-12)
        # Same cubic coefficients: B_BEZ · G_bez == B_HRM · G_hrm.
        np.testing.assert_allclose(
            hermite_coefficients(*geometry),
            bezier_cubic_coefficients(points),
            atol=1e-12,
        )
        other = rng.normal(size=(4, *point_shape))
        np.testing.assert_allclose(bezier_to_hermite(hermite_to_bezier(other)), other, atol=1e-13)


# --------------------------------------------------------------------------- derivatives


@pytest.mark.parametrize("point_shape", [(), (2,), (3,)])
def test_derivatives_match_finite_differences(point_shape):
    rng = np.random.default_rng(21)
    h = 1e-5
    t = rng.uniform(0.05, 0.95, size=50)
    points = rng.normal(size=(4, *point_shape))
    geometry = bezier_to_hermite(points)
    a, b, c, d = bezier_cubic_coefficients(points)
    # (position, velocity, acceleration) for every form.
    forms = {
        "de_casteljau": (
            lambda s: de_casteljau(points, s),
            lambda s: bezier_derivative(points, s, 1),
            lambda s: bezier_derivative(points, s, 2),
        ),
        "matrix": (
            lambda s: bezier_matrix_form(points, s),
            lambda s: cubic_matrix_form(B_BEZ, points, s, order=1),
            lambda s: cubic_matrix_form(B_BEZ, points, s, order=2),
        ),
        "coefficients": (
            lambda s: cubic(s, a, b, c, d),
            lambda s: quadratic(s, 3 * a, 2 * b, c),
            lambda s: linear(s, 6 * a, 2 * b),
        ),
        "hermite": (
            lambda s: hermite(s, *geometry),
            lambda s: hermite_derivative(s, *geometry, order=1),
            lambda s: hermite_derivative(s, *geometry, order=2),
        ),
    }
    for name, (position, velocity, acceleration) in forms.items():
        scale = 1.0 + np.abs(velocity(t)).max()
        np.testing.assert_allclose(
            velocity(t),
            _central(position, t, h),
            rtol=0,
            atol=1e-8 * scale,
            err_msg=name,
        )
        np.testing.assert_allclose(
            acceleration(t),
            _central(velocity, t, h),
            rtol=0,
            atol=1e-8 * scale,
            err_msg=name,
        )
        second = (position(t + 1e-4) - 2 * position(t) + position(t - 1e-4)) / 1e-8
        np.testing.assert_allclose(acceleration(t), second, rtol=0, atol=1e-4 * scale)


@pytest.mark.parametrize("degree", range(1, 8))
def test_bezier_derivative_any_degree_vs_finite_differences(degree):
    rng = np.random.default_rng(31 + degree)
    points = rng.normal(size=(degree + 1, 2))
    t = rng.uniform(0.05, 0.95, size=40)
    h = 1e-5
    for order in (1, 2, 3):
        lower = bezier_derivative(points, t + h, order - 1)
        upper = bezier_derivative(points, t - h, order - 1)
        expected = (lower - upper) / (2 * h)
        got = bezier_derivative(points, t, order)
        np.testing.assert_allclose(got, expected, rtol=0, atol=1e-6 * (1 + np.abs(got).max()))
    zeros = bezier_derivative(points, t, degree + 1)
    assert zeros.shape == (40, 2)
    np.testing.assert_array_equal(zeros, 0.0)


def test_bezier_derivative_matches_analytic_coefficient_derivative():
    rng = np.random.default_rng(41)
    t = _ts(rng)
    for point_shape in POINT_SHAPES:
        points = rng.normal(size=(4, *point_shape))
        coefficients = bezier_cubic_coefficients(points)
        for order in range(5):
            np.testing.assert_allclose(
                bezier_derivative(points, t, order),
                evaluate_polynomial(polynomial_derivative(coefficients, order), t),
                atol=1e-11,
            )
        # Hodograph end values: 3 (P1 - P0) and 3 (P3 - P2).
        ends = bezier_derivative(points, np.array([0.0, 1.0]))
        np.testing.assert_allclose(ends[0], 3 * (points[1] - points[0]), atol=1e-13)
        np.testing.assert_allclose(ends[1], 3 * (points[3] - points[2]), atol=1e-13)


def test_cubic_power_basis_rows():
    t = np.array([0.0, 0.5, 2.0])
    np.testing.assert_allclose(cubic_power_basis(t), np.stack([t**3, t**2, t, t**0], -1))
    np.testing.assert_allclose(cubic_power_basis(t, 1), np.stack([3 * t**2, 2 * t, t**0, 0 * t], -1))
    np.testing.assert_allclose(cubic_power_basis(t, 2), np.stack([6 * t, 2 + 0 * t, 0 * t, 0 * t], -1))
    np.testing.assert_array_equal(cubic_power_basis(t, 3), [[6, 0, 0, 0]] * 3)
    np.testing.assert_array_equal(cubic_power_basis(t, 4), np.zeros((3, 4)))


# --------------------------------------------------------------------------- shapes


@pytest.mark.parametrize("point_shape", [*POINT_SHAPES, (2, 3)])
def test_shapes_scalar_and_grid_t(point_shape):
    rng = np.random.default_rng(51)
    points = rng.normal(size=(4, *point_shape))
    geometry = bezier_to_hermite(points)
    coefficients = bezier_cubic_coefficients(points)
    grid = rng.uniform(size=(5, 7))
    evaluators = [
        lambda s: de_casteljau(points, s),
        lambda s: bezier_bernstein(points, s),
        lambda s: bezier_matrix_form(points, s),
        lambda s: bezier_derivative(points, s),
        lambda s: bezier_derivative(points, s, 2),
        lambda s: bezier_derivative(points, s, 9),
        lambda s: evaluate_polynomial(coefficients, s),
        lambda s: cubic(s, *coefficients),
        lambda s: hermite(s, *geometry),
        lambda s: hermite_derivative(s, *geometry, order=2),
        lambda s: cubic_matrix_form(B_HRM, geometry, s, order=1),
    ]
    for evaluate in evaluators:
        scalar = evaluate(0.25)
        assert isinstance(scalar, np.ndarray)
        assert scalar.shape == point_shape
        assert scalar.dtype == np.float64
        values = evaluate(grid)
        assert values.shape == (5, 7, *point_shape)
        np.testing.assert_allclose(values[2, 3], evaluate(grid[2, 3]), atol=1e-14)
    assert bernstein_basis(4, grid).shape == (5, 7, 5)
    assert bernstein(4, 2, grid).shape == (5, 7)


def test_nested_lists_and_integers_are_accepted_as_float64():
    points = [[0, 0], [1, 2], [3, 2], [4, 0]]
    value = de_casteljau(points, 0.5)
    assert value.dtype == np.float64
    np.testing.assert_allclose(value, [2.0, 1.5])
    np.testing.assert_allclose(bezier_matrix_form(points, [0.5]), [[2.0, 1.5]])
    assert hermite_coefficients(0, 1, 0, 0).dtype == np.float64
    np.testing.assert_allclose(hermite_coefficients(0, 1, 0, 0), [-2, 3, 0, 0])


# --------------------------------------------------------------------------- polynomial


def test_lerp_and_inv_lerp_round_trip():
    rng = np.random.default_rng(61)
    t0 = rng.normal(size=100)
    t1 = t0 + rng.uniform(0.1, 5.0, size=100)
    u = rng.uniform(-0.5, 1.5, size=100)
    x = lerp(u, t0, t1)
    np.testing.assert_allclose(x, (1 - u) * t0 + u * t1, atol=0)
    np.testing.assert_allclose(inv_lerp(x, t0, t1), u, atol=1e-12)
    np.testing.assert_allclose(lerp(inv_lerp(x, t0, t1), t0, t1), x, atol=1e-12)
    a, b = rng.normal(size=(2, 3))
    np.testing.assert_allclose(lerp(0.0, a, b), a)
    np.testing.assert_allclose(lerp(1.0, a, b), b)
    assert lerp(np.array([0.0, 0.5, 1.0])[:, None], a, b).shape == (3, 3)


@settings(max_examples=300, deadline=None)
@given(u=st.floats(min_value=-2.0, max_value=3.0), t0=FINITE, width=st.floats(0.01, 1e3))
def test_lerp_inv_lerp_property(u, t0, width):
    t1 = t0 + width
    x = lerp(u, t0, t1)
    assert abs(float(inv_lerp(x, t0, t1)) - u) <= 1e-9 * (1.0 + abs(t0) / width)


@pytest.mark.parametrize("degree", range(9))
def test_evaluate_polynomial_vs_polyval(degree):
    rng = np.random.default_rng(71 + degree)
    coefficients = rng.normal(size=degree + 1)
    t = rng.uniform(-2.0, 2.0, size=(6, 5))
    np.testing.assert_allclose(
        evaluate_polynomial(coefficients, t),
        np.polyval(coefficients, t),
        rtol=1e-13,
        atol=1e-13,
    )
    # Vector-valued coefficients evaluate component-wise.
    vector = rng.normal(size=(degree + 1, 3))
    got = evaluate_polynomial(vector, t)
    assert got.shape == (6, 5, 3)
    for k in range(3):
        np.testing.assert_allclose(got[..., k], np.polyval(vector[:, k], t), rtol=1e-13, atol=1e-13)


@pytest.mark.parametrize("degree", range(8))
def test_polynomial_derivative_vs_polyder(degree):
    rng = np.random.default_rng(81 + degree)
    coefficients = rng.normal(size=degree + 1)
    for order in range(degree + 1):
        np.testing.assert_allclose(
            polynomial_derivative(coefficients, order),
            np.polyder(coefficients, order),
            atol=1e-12,
        )
    # numpy returns an empty array past the degree; we return the zero polynomial [0].
    np.testing.assert_array_equal(polynomial_derivative(coefficients, degree + 1), [0.0])
    np.testing.assert_array_equal(polynomial_derivative(coefficients, degree + 5), [0.0])
    vector = rng.normal(size=(degree + 1, 2))
    derivative = polynomial_derivative(vector)
    assert derivative.shape == (max(degree, 1), 2)
    for k in range(2):
        expected = np.polyder(vector[:, k]) if degree else [0.0]
        np.testing.assert_allclose(derivative[:, k], expected, atol=1e-12)


def test_linear_quadratic_cubic_match_seed_formulas():
    t = np.linspace(-1, 2, 13)
    np.testing.assert_allclose(linear(t, 2.0, -1.0), 2 * t - 1, atol=1e-14)
    np.testing.assert_allclose(quadratic(t, 1.0, -2.0, 0.5), t**2 - 2 * t + 0.5, atol=1e-13)
    np.testing.assert_allclose(cubic(t, 3.0, 0.0, -1.0, 4.0), 3 * t**3 - t + 4, atol=1e-13)
    # Seed's fast version x = D + u (C + u (B + u A)).
    a, b, c, d = 0.7, -1.1, 2.3, 0.4
    np.testing.assert_allclose(cubic(t, a, b, c, d), d + t * (c + t * (b + t * a)), atol=1e-14)
    assert cubic(t, [1.0, 2.0], 0.0, 0.0, [0.0, 1.0]).shape == (13, 2)


# --------------------------------------------------------------------------- errors


@pytest.mark.parametrize(
    "call",
    [
        lambda: bezier_cubic_coefficients(np.zeros((3, 2))),
        lambda: bezier_matrix_form(np.zeros((3, 2)), 0.5),
        lambda: bezier_matrix_form(np.zeros((5,)), 0.5),
        lambda: bezier_to_hermite(np.zeros((3, 3))),
        lambda: hermite_to_bezier(np.zeros((2, 3))),
        lambda: cubic_matrix_form(np.eye(3), np.zeros((4, 2)), 0.5),
        lambda: cubic_matrix_form(B_HRM, np.zeros((3, 2)), 0.5),
        lambda: de_casteljau(np.zeros((0, 2)), 0.5),
        lambda: de_casteljau(1.0, 0.5),
        lambda: de_casteljau([[0, 1], [2]], 0.5),
        lambda: de_casteljau(["a", "b"], 0.5),
        lambda: bezier_bernstein(np.zeros(0), 0.5),
        lambda: evaluate_polynomial(np.zeros(0), 0.5),
        lambda: evaluate_polynomial(3.0, 0.5),
        lambda: hermite_coefficients(np.zeros(2), np.zeros(3), 0, 0),
        lambda: hermite_coefficients(np.zeros((4, 2)), 0, 0, 0, duration=np.ones(3)),
        lambda: lerp(np.zeros(2), np.zeros(3), 0.0),
        lambda: inv_lerp(np.zeros(2), np.zeros(3), 1.0),
        lambda: cubic(0.5, np.zeros(2), np.zeros(3), 0, 0),
        lambda: bernstein(3, 4, 0.5),
        lambda: bernstein(-1, 0, 0.5),
        lambda: bernstein_basis(2.5, 0.5),
        lambda: bezier_derivative(np.zeros((4, 2)), 0.5, order=-1),
        lambda: bezier_derivative(np.zeros((4, 2)), 0.5, order=1.5),
        lambda: hermite_derivative(0.5, 0, 1, 0, 0, order=True),
        lambda: polynomial_derivative([1.0, 2.0], order=-2),
        lambda: cubic_power_basis(0.5, order=-1),
    ],
)
def test_bad_shapes_and_arguments_raise(call):
    with pytest.raises(InvalidArgumentError):
        call()


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_inputs_raise(bad):
    points = np.zeros((4, 3))
    points[2, 1] = bad
    calls = [
        lambda: de_casteljau(points, 0.5),
        lambda: bezier_bernstein(points, 0.5),
        lambda: bezier_cubic_coefficients(points),
        lambda: bezier_matrix_form(points, 0.5),
        lambda: bezier_derivative(points, 0.5),
        lambda: bezier_to_hermite(points),
        lambda: hermite_to_bezier(points),
        lambda: cubic_matrix_form(B_BEZ, points, 0.5),
        lambda: de_casteljau(np.zeros((4, 3)), [0.1, bad]),
        lambda: bernstein(3, 1, bad),
        lambda: bernstein_basis(3, [bad]),
        lambda: hermite_coefficients(0.0, bad, 0.0, 0.0),
        lambda: hermite_coefficients(0.0, 1.0, 0.0, 0.0, duration=bad),
        lambda: hermite(bad, 0.0, 1.0, 0.0, 0.0),
        lambda: hermite_derivative(0.5, 0.0, 1.0, bad, 0.0),
        lambda: evaluate_polynomial([1.0, bad], 0.5),
        lambda: evaluate_polynomial([1.0, 2.0], bad),
        lambda: polynomial_derivative([bad, 1.0]),
        lambda: lerp(bad, 0.0, 1.0),
        lambda: inv_lerp(0.5, bad, 1.0),
        lambda: linear(0.5, bad, 1.0),
        lambda: quadratic(0.5, 1.0, bad, 1.0),
        lambda: cubic(0.5, 1.0, 1.0, 1.0, bad),
    ]
    for call in calls:
        with pytest.raises(InvalidArgumentError):
            call()


def test_inv_lerp_zero_length_interval_raises():
    with pytest.raises(InvalidArgumentError, match="t0 == t1"):
        inv_lerp(0.5, 1.0, 1.0)
    with pytest.raises(InvalidArgumentError):
        inv_lerp(np.array([0.5, 0.7]), np.array([0.0, 2.0]), np.array([1.0, 2.0]))


def test_error_messages_are_one_line_and_name_the_problem():
    with pytest.raises(InvalidArgumentError) as info:
        bezier_matrix_form(np.zeros((3, 2)), 0.5)
    message = str(info.value)
    assert "\n" not in message
    assert "bezier_matrix_form" in message
    assert "exactly 4" in message
    assert "(3, 2)" in message
    with pytest.raises(InvalidArgumentError, match="NaN"):
        hermite(0.5, [0.0, np.nan], 0.0, 0.0, 0.0)


@pytest.mark.parametrize(
    ("call", "field", "kind"),
    [
        (lambda: lerp(np.array(0.5 + 2j), 0.0, 10.0), "t", "complex numbers"),
        (lambda: inv_lerp(np.array(3 + 1j), 2.0, 6.0), "x", "complex numbers"),
        (lambda: de_casteljau(np.array([0, 1 + 5j, 2]), 0.5), "points", "complex numbers"),
        (lambda: evaluate_polynomial(np.array([1j, 1]), 2.0), "coefficients", "complex numbers"),
        (lambda: lerp(True, 0.0, 10.0), "t", "booleans"),
        (lambda: lerp([0.5, True], 0.0, 10.0), "t", "booleans"),
        (lambda: lerp("0.5", 0.0, 10.0), "t", "text"),
        (lambda: bernstein(3, 1, "0.5"), "t", "text"),
    ],
)
def test_curve_maths_refuse_what_is_not_a_real_number(call, field: str, kind: str) -> None:
    """numpy cast these silently (lerp(0.5+2j, 0, 10) gave 5.0, lerp('0.5', 0, 10) 5.0)."""
    with pytest.raises(InvalidArgumentError, match=f"{field} must be real numbers, not {kind}") as caught:
        call()
    assert caught.value.field == field


@pytest.mark.parametrize(
    ("call", "field"),
    [
        (lambda: lerp(np.nan, 0, 1), "t"),
        (lambda: hermite(0.5, 0, 1, np.inf, 0), "v0"),
        (lambda: de_casteljau([[0], [np.nan]], 0.5), "points"),
        (lambda: quaternion.slerp([0, 0, 0, 1], [0, 0, 0, np.nan], 0.5), "q1"),
        (lambda: quaternion.slerp([0, 0, 0, 1], [0, 0, 1], 0.5), "q1"),
        (lambda: quaternion.from_euler([0.0, 0.0, 0.0], "XXY"), "order"),
        (lambda: quaternion.from_matrix3(np.eye(4)), "m"),
        (lambda: inv_lerp(0.5, 1.0, 1.0), "t1"),
        (lambda: bernstein(3, 4, 0.5), "i"),
        (lambda: polynomial_derivative([1.0, 2.0], -1), "order"),
        (lambda: lerp(0.5, [0, 0], [0, 0, 0]), "b"),  # the one that does not broadcast
        (lambda: hermite(0.5, [0, 0], [0, 0], [0, 0], [0, 0, 0]), "v1"),
        (lambda: quaternion.slerp([[0, 0, 0, 1]] * 2, [[0, 0, 0, 1]] * 3, 0.5), "q1"),
        (lambda: linear(0.5, [0, 0], [0, 0, 0]), "b"),
    ],
)
def test_maths_errors_say_which_argument(call, field: str) -> None:
    """NaN, shape and value errors of the curve and quaternion maths name their argument in
    ``.field`` (they had left it None, though type errors set it)."""
    with pytest.raises(InvalidArgumentError) as caught:
        call()
    assert caught.value.field == field, caught.value
