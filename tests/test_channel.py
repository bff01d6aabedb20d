"""Tests of ``player.animation.channel.Channel`` against the keyframe-channel spec.

Oracles: a direct Hermite formula written here, ``B_hrm · G`` with duration-scaled tangents,
``scipy.interpolate.CubicHermiteSpline``, tangents computed by hand, finite differences.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.interpolate import CubicHermiteSpline

from player import Clip, RotationChannel, Sampler, Track
from player.animation.channel import Channel
from player.errors import InvalidArgumentError

MODES = ("constant", "linear", "cycle", "cycle_offset", "bounce")
CUBIC_RULES = ("constant", "linear", "smooth", "fixed", "clamped")

B_HRM = np.array(
    [
        [2.0, -2.0, 1.0, 1.0],
        [-3.0, 3.0, -2.0, -1.0],
        [0.0, 0.0, 1.0, 0.0],
        [1.0, 0.0, 0.0, 0.0],
    ]
)


# ---------------------------------------------------------------------------- helpers


def random_times(rng: np.random.Generator, count: int, start: float = -1.0) -> np.ndarray:
    """Strictly increasing, unevenly spaced key times."""
    return start + np.concatenate([[0.0], np.cumsum(rng.uniform(0.2, 1.5, count - 1))])


def random_channel(
    rng: np.random.Generator,
    count: int = 6,
    dimension: int | None = None,
    rules: tuple[str, ...] = CUBIC_RULES,
    **modes: str,
) -> Channel:
    """A channel with random times, values, per-key rules (from ``rules``) and fixed tangents."""
    times = random_times(rng, count)
    shape = (count,) if dimension is None else (count, dimension)
    values = rng.normal(size=shape) * 3.0
    rule_in = [str(r) for r in rng.choice([r for r in rules if not r.startswith("step")], count)]
    rule_out = [str(r) for r in rng.choice(list(rules), count)]
    return Channel(
        times,
        values,
        rule_in=rule_in,
        rule_out=rule_out,
        tangent_in=rng.normal(size=shape),
        tangent_out=rng.normal(size=shape),
        **modes,
    )


def as_2d(array: np.ndarray) -> np.ndarray:
    """Per-key (K,) or (K, D) data as (K, D)."""
    array = np.asarray(array, dtype=float)
    return array[:, None] if array.ndim == 1 else array


def direct_hermite(t: float, t0: float, t1: float, p0, p1, m0, m1) -> np.ndarray:
    """Cubic Hermite on [t0, t1] with tangents per unit time (basis functions written out)."""
    dt = t1 - t0
    u = (t - t0) / dt
    h00 = 2 * u**3 - 3 * u**2 + 1
    h10 = u**3 - 2 * u**2 + u
    h01 = -2 * u**3 + 3 * u**2
    h11 = u**3 - u**2
    return h00 * np.asarray(p0) + h10 * dt * np.asarray(m0) + h01 * np.asarray(p1) + h11 * dt * np.asarray(m1)


def inside_span_times(times: np.ndarray, per_span: int, rng: np.random.Generator) -> np.ndarray:
    """Random times strictly inside each span (never on a key)."""
    u = rng.uniform(0.02, 0.98, (len(times) - 1, per_span))
    return (times[:-1, None] + u * np.diff(times)[:, None]).ravel()


def central_difference(channel: Channel, t: np.ndarray, h: float = 1e-6) -> np.ndarray:
    return (channel.evaluate(t + h) - channel.evaluate(t - h)) / (2 * h)


# ---------------------------------------------------------------------------- coefficients


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("dimension", [None, 1, 3])
def test_coefficients_are_hermite_basis_times_duration_scaled_geometry(seed, dimension):
    rng = np.random.default_rng(seed)
    channel = random_channel(rng, count=7, dimension=dimension)
    times = channel.times
    values = as_2d(channel.values)
    t_in, t_out = as_2d(channel.tangent_in), as_2d(channel.tangent_out)
    d = values.shape[1]
    assert channel.coefficients.shape == (len(times) - 1, 4, d)
    np.testing.assert_allclose(channel.inv_dt, 1.0 / np.diff(times), rtol=1e-15)
    for k in range(len(times) - 1):
        dt = times[k + 1] - times[k]
        geometry = np.stack([values[k], values[k + 1], dt * t_out[k], dt * t_in[k + 1]])
        np.testing.assert_allclose(channel.coefficients[k], B_HRM @ geometry, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("dimension", [None, 2])
def test_evaluation_between_keys_is_direct_hermite_and_horner(seed, dimension):
    rng = np.random.default_rng(100 + seed)
    channel = random_channel(rng, count=6, dimension=dimension)
    times = channel.times
    values = as_2d(channel.values)
    t_in, t_out = as_2d(channel.tangent_in), as_2d(channel.tangent_out)
    for k in range(len(times) - 1):
        for t in times[k] + rng.uniform(0.01, 0.99, 7) * (times[k + 1] - times[k]):
            expected = direct_hermite(
                t, times[k], times[k + 1], values[k], values[k + 1], t_out[k], t_in[k + 1]
            )
            got = np.atleast_1d(channel.evaluate(t))
            np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12)
            a, b, c, dd = channel.coefficients[k]
            u = (t - times[k]) * channel.inv_dt[k]
            np.testing.assert_allclose(got, dd + u * (c + u * (b + u * a)), rtol=1e-13, atol=1e-13)


@pytest.mark.parametrize("seed", range(5))
def test_smooth_channel_agrees_with_scipy_cubic_hermite_spline(seed):
    rng = np.random.default_rng(200 + seed)
    times = random_times(rng, 8)
    values = rng.normal(size=(8, 3))
    channel = Channel(times, values)  # smooth both sides by default
    assert channel.rule_in == ("smooth",) * 8 and channel.rule_out == ("smooth",) * 8
    np.testing.assert_array_equal(channel.tangent_in, channel.tangent_out)
    spline = CubicHermiteSpline(times, values, channel.tangent_in)
    t = np.linspace(times[0], times[-1], 301)
    np.testing.assert_allclose(channel.evaluate(t), spline(t), rtol=1e-11, atol=1e-11)
    inner = inside_span_times(times, 5, rng)
    np.testing.assert_allclose(channel.evaluate_derivative(inner), spline(inner, 1), rtol=1e-10, atol=1e-10)


@settings(max_examples=40, deadline=None)
@given(
    steps=st.lists(st.floats(0.05, 5.0), min_size=1, max_size=8),
    data=st.data(),
    start=st.floats(-50.0, 50.0),
)
def test_property_scalar_smooth_channel_matches_scipy(steps, data, start):
    times = start + np.concatenate([[0.0], np.cumsum(steps)])
    values = np.array(data.draw(st.lists(st.floats(-100, 100), min_size=len(times), max_size=len(times))))
    channel = Channel(times, values)
    assert channel.evaluate(times[len(times) // 2]) == values[len(times) // 2]
    np.testing.assert_array_equal(channel.evaluate(times), values)
    spline = CubicHermiteSpline(times, values, channel.tangent_in)
    t = np.linspace(times[0], times[-1], 57)
    np.testing.assert_allclose(channel.evaluate(t), spline(t), rtol=1e-9, atol=1e-9)


# ---------------------------------------------------------------------------- tangent rules

# Hand example: times 0, 1, 3, 4 and values 0, 2, 1, 3.
# Span slopes: (2-0)/1 = 2, (1-2)/2 = -0.5, (3-1)/1 = 2.
HAND_T = [0.0, 1.0, 3.0, 4.0]
HAND_V = [0.0, 2.0, 1.0, 3.0]


def hand_channel(rule: str, **kwargs) -> Channel:
    return Channel(HAND_T, HAND_V, rule_in=rule, rule_out=rule, **kwargs)


def test_constant_rule_tangents_are_zero():
    channel = hand_channel("constant")
    np.testing.assert_array_equal(channel.tangent_in, [0.0, 0.0, 0.0, 0.0])
    np.testing.assert_array_equal(channel.tangent_out, [0.0, 0.0, 0.0, 0.0])
    # a constant-tangent span is 3u^2 - 2u^3 ease: at the middle it is the mean of its keys
    assert channel.evaluate(0.5) == pytest.approx(1.0)
    assert channel.evaluate_derivative(0.0) == pytest.approx(0.0, abs=1e-12)


def test_linear_rule_tangents_point_at_neighbours_with_endpoint_substitution():
    channel = hand_channel("linear")
    # in: first key has no left neighbour -> s_right = 2; then s_left of keys 1..3
    np.testing.assert_allclose(channel.tangent_in, [2.0, 2.0, -0.5, 2.0], rtol=1e-15)
    # out: s_right of keys 0..2; last key has no right neighbour -> s_left = 2
    np.testing.assert_allclose(channel.tangent_out, [2.0, -0.5, 2.0, 2.0], rtol=1e-15)
    # both ends of every span point at the other key: spans are straight lines
    t = np.linspace(0.0, 4.0, 41)
    np.testing.assert_allclose(channel.evaluate(t), np.interp(t, HAND_T, HAND_V), atol=1e-12)


def test_smooth_rule_is_catmull_rom_with_one_sided_ends():
    channel = hand_channel("smooth")
    expected = [2.0, (1.0 - 0.0) / (3.0 - 0.0), (3.0 - 2.0) / (4.0 - 1.0), 2.0]
    np.testing.assert_allclose(channel.tangent_in, expected, rtol=1e-15)
    np.testing.assert_allclose(channel.tangent_out, expected, rtol=1e-15)
    assert Channel(HAND_T, HAND_V).tangent_in == pytest.approx(expected)  # default is smooth


def test_fixed_rule_uses_given_tangents():
    channel = hand_channel("fixed", tangent_in=[1.0, 2.0, 3.0, 4.0], tangent_out=[-1.0, -2.0, -3.0, -4.0])
    np.testing.assert_array_equal(channel.tangent_in, [1.0, 2.0, 3.0, 4.0])
    np.testing.assert_array_equal(channel.tangent_out, [-1.0, -2.0, -3.0, -4.0])
    # the span from key 1 to key 2 uses key 1's out (-2) and key 2's in (3) tangents
    expected = direct_hermite(2.0, 1.0, 3.0, 2.0, 1.0, -2.0, 3.0)
    assert channel.evaluate(2.0) == pytest.approx(float(expected), rel=1e-13)


def test_tangent_given_without_rule_makes_that_side_fixed():
    channel = Channel(HAND_T, HAND_V, tangent_in=[5.0, 6.0, 7.0, 8.0])
    assert channel.rule_in == ("fixed",) * 4
    assert channel.rule_out == ("smooth",) * 4
    np.testing.assert_array_equal(channel.tangent_in, [5.0, 6.0, 7.0, 8.0])
    np.testing.assert_allclose(channel.tangent_out, [2.0, 1 / 3, 1 / 3, 2.0], rtol=1e-15)


def test_clamped_rule_flat_at_extrema_and_one_sided_at_ends():
    channel = hand_channel("clamped")
    # key 1 (2 between 0 and 1) is a maximum, key 2 (1 between 2 and 3) a minimum
    np.testing.assert_array_equal(channel.tangent_in, [2.0, 0.0, 0.0, 2.0])
    np.testing.assert_array_equal(channel.tangent_out, [2.0, 0.0, 0.0, 2.0])


def test_clamped_rule_flat_at_equal_neighbours():
    channel = Channel(
        [0.0, 1.0, 2.0, 3.0, 4.0], [1.0, 1.0, 2.0, 2.0, 5.0], rule_in="clamped", rule_out="clamped"
    )
    # key 0 equals its only neighbour (s_right = 0); keys 2 and 3 are equal
    np.testing.assert_array_equal(channel.tangent_in, [0.0, 0.0, 0.0, 0.0, 3.0])
    np.testing.assert_array_equal(channel.tangent_out, [0.0, 0.0, 0.0, 0.0, 3.0])
    # the plateau between the equal keys is exactly flat
    t = np.linspace(2.0, 3.0, 11)
    np.testing.assert_allclose(channel.evaluate(t), 2.0, atol=1e-15)


def test_clamped_rule_limits_magnitude_to_three_times_smaller_slope():
    # key 1: smooth = (10 - 0) / 2 = 5, s_left = 0.1, s_right = 9.9 -> limited to 0.3
    up = Channel([0.0, 1.0, 2.0], [0.0, 0.1, 10.0], rule_in="clamped", rule_out="clamped")
    np.testing.assert_allclose(up.tangent_in, [0.1, 0.3, 9.9], rtol=1e-12)
    np.testing.assert_allclose(up.tangent_out, [0.1, 0.3, 9.9], rtol=1e-12)
    down = Channel([0.0, 1.0, 2.0], [10.0, 9.9, 0.0], rule_in="clamped", rule_out="clamped")
    np.testing.assert_allclose(down.tangent_in, [-0.1, -0.3, -9.9], rtol=1e-12)
    # not limited: smooth = 2.5 / 2 = 1.25 <= 3 * min(1, 1.5)
    free = Channel([0.0, 1.0, 2.0], [0.0, 1.0, 2.5], rule_in="clamped", rule_out="clamped")
    np.testing.assert_allclose(free.tangent_in, [1.0, 1.25, 1.5], rtol=1e-15)


def test_vector_channel_rules_apply_per_component():
    times = [0.0, 1.0, 3.0]
    values = [[0.0, 0.0, 4.0], [2.0, 5.0, 4.0], [1.0, 10.0, 1.0]]
    clamped = Channel(times, values, rule_in="clamped", rule_out="clamped")
    # component 0: key 1 is a maximum -> 0; component 1 monotone: smooth 10/3 (limit 7.5);
    # component 2: key 1 equals its left neighbour -> 0
    np.testing.assert_allclose(clamped.tangent_in[1], [0.0, 10.0 / 3.0, 0.0], rtol=1e-15)
    np.testing.assert_allclose(clamped.tangent_in[0], [2.0, 5.0, 0.0], rtol=1e-15)
    np.testing.assert_allclose(clamped.tangent_in[2], [-0.5, 2.5, -1.5], rtol=1e-15)
    smooth = Channel(times, values)
    np.testing.assert_allclose(smooth.tangent_in[1], [1.0 / 3.0, 10.0 / 3.0, -1.0], rtol=1e-15)
    linear = Channel(times, values, rule_in="linear", rule_out="linear")
    np.testing.assert_allclose(linear.tangent_in, [[2, 5, 0], [2, 5, 0], [-0.5, 2.5, -1.5]], rtol=1e-15)
    np.testing.assert_allclose(
        linear.tangent_out, [[2, 5, 0], [-0.5, 2.5, -1.5], [-0.5, 2.5, -1.5]], rtol=1e-15
    )
    # each component of the vector curve equals the scalar channel of that component
    t = np.linspace(-1.0, 4.0, 51)
    for rule in ("clamped", "smooth", "linear", "constant"):
        vector = Channel(times, values, rule_in=rule, rule_out=rule, pre="linear", post="linear")
        for comp in range(3):
            scalar = Channel(
                times, np.array(values)[:, comp], rule_in=rule, rule_out=rule, pre="linear", post="linear"
            )
            np.testing.assert_allclose(
                vector.evaluate(t)[:, comp], scalar.evaluate(t), rtol=1e-14, atol=1e-14
            )


def test_per_key_rule_lists_mix_rules():
    channel = Channel(
        HAND_T,
        HAND_V,
        rule_in=["smooth", "linear", "constant", "fixed"],
        rule_out=["linear", "clamped", "smooth", "constant"],
        tangent_in=[0.0, 0.0, 0.0, 9.0],
    )
    np.testing.assert_allclose(channel.tangent_in, [2.0, 2.0, 0.0, 9.0], rtol=1e-15)
    np.testing.assert_allclose(channel.tangent_out, [2.0, 0.0, 1.0 / 3.0, 0.0], rtol=1e-15)
    assert channel.rule_in == ("smooth", "linear", "constant", "fixed")
    assert channel.rule_out == ("linear", "clamped", "smooth", "constant")


@pytest.mark.parametrize("rule", ["linear", "smooth", "clamped", "constant", "step"])
def test_one_rule_for_every_key_is_that_rule_listed_per_key(rule):
    """A single rule name (filled without a loop per key) gives the codes and curve of the same
    name listed once per key (parsed key by key)."""
    times, values = np.arange(6.0), np.array([0.0, 2.0, 1.0, 1.0, -3.0, 0.5])
    in_rule = "linear" if rule.startswith("step") else rule
    one = Channel(times, values, rule_in=in_rule, rule_out=rule)
    listed = Channel(times, values, rule_in=[in_rule] * 6, rule_out=[rule] * 6)
    assert one == listed
    assert one._rule_out.dtype == listed._rule_out.dtype == np.int8
    assert np.array_equal(one._rule_in, listed._rule_in) and np.array_equal(one._rule_out, listed._rule_out)
    assert one.tangent_out.tobytes() == listed.tangent_out.tobytes()
    assert one.coefficients.tobytes() == listed.coefficients.tobytes()


@pytest.mark.parametrize("rules", ["bogus", ["bogus"] * 3])
def test_an_unknown_rule_for_every_key_is_refused_at_key_0(rules):
    with pytest.raises(InvalidArgumentError) as caught:
        Channel([0.0, 1.0, 2.0], [0.0, 1.0, 0.0], rule_out=rules)
    assert caught.value.field == "out" and caught.value.key == 0


def test_two_key_channel_endpoint_substitution():
    for rule in ("linear", "smooth", "clamped"):
        channel = Channel([1.0, 3.0], [1.0, 5.0], rule_in=rule, rule_out=rule)
        np.testing.assert_allclose(channel.tangent_in, [2.0, 2.0], rtol=1e-15)
        np.testing.assert_allclose(channel.tangent_out, [2.0, 2.0], rtol=1e-15)
        assert channel.evaluate(2.5) == pytest.approx(4.0)


@pytest.mark.parametrize("mode", MODES)
def test_one_key_channel_is_constant_everywhere(mode):
    scalar = Channel([2.0], [7.5], pre=mode, post=mode, rule_in="linear", rule_out="linear")
    t = np.array([-100.0, -1.0, 1.999, 2.0, 2.001, 3.0, 1e4])
    np.testing.assert_array_equal(scalar.evaluate(t), np.full(t.shape, 7.5))
    np.testing.assert_array_equal(scalar.evaluate_derivative(t), np.zeros(t.shape))
    vector = Channel([2.0], [[1.0, -2.0]], pre=mode, post=mode)
    np.testing.assert_array_equal(vector.evaluate(t), np.tile([1.0, -2.0], (len(t), 1)))
    assert vector.coefficients.shape == (0, 4, 2)


# ---------------------------------------------------------------------------- clamped overshoot


def assert_spans_within_keys(channel: Channel, samples: int = 200) -> None:
    times = channel.times
    values = as_2d(channel.values)
    u = np.linspace(0.0, 1.0, samples)
    for k in range(len(times) - 1):
        t = times[k] + u * (times[k + 1] - times[k])
        curve = as_2d(channel.evaluate(t)) if channel.is_scalar else channel.evaluate(t)
        low = np.minimum(values[k], values[k + 1])
        high = np.maximum(values[k], values[k + 1])
        tol = 1e-12 * (1.0 + np.abs(values).max())
        assert np.all(curve >= low - tol), f"span {k} undershoots its keys"
        assert np.all(curve <= high + tol), f"span {k} overshoots its keys"


@pytest.mark.parametrize("seed", range(8))
def test_clamped_never_overshoots_random_data(seed):
    rng = np.random.default_rng(300 + seed)
    times = random_times(rng, 12)
    values = rng.normal(size=(12, 3)) * rng.uniform(0.1, 10.0)
    values[rng.integers(1, 11)] = values[rng.integers(1, 11)]  # sometimes equal neighbours
    channel = Channel(times, values, rule_in="clamped", rule_out="clamped")
    assert_spans_within_keys(channel)
    assert_spans_within_keys(Channel(times, values[:, 0], rule_in="clamped", rule_out="clamped"))


@settings(max_examples=60, deadline=None)
@given(
    steps=st.lists(st.floats(0.01, 10.0), min_size=2, max_size=10),
    data=st.data(),
)
def test_property_clamped_never_overshoots(steps, data):
    times = np.concatenate([[0.0], np.cumsum(steps)])
    values = np.array(data.draw(st.lists(st.floats(-1e3, 1e3), min_size=len(times), max_size=len(times))))
    assert_spans_within_keys(Channel(times, values, rule_in="clamped", rule_out="clamped"), samples=50)


def test_smooth_does_overshoot_where_clamped_does_not():
    # sanity check that the overshoot test can fail: smooth overshoots this data
    times, values = [0.0, 1.0, 2.0, 3.0], [0.0, 0.0, 10.0, 10.0]
    with pytest.raises(AssertionError):
        assert_spans_within_keys(Channel(times, values))
    assert_spans_within_keys(Channel(times, values, rule_in="clamped", rule_out="clamped"))


# ---------------------------------------------------------------------------- step rules


def test_step_span_holds_the_key_value():
    channel = Channel([0.0, 1.0, 2.0], [0.0, 5.0, 3.0], rule_out=["step", "smooth", "smooth"])
    t = np.linspace(0.0, 1.0, 11, endpoint=False)
    np.testing.assert_array_equal(channel.evaluate(t), np.zeros(11))
    assert channel.evaluate(1.0) == 5.0
    np.testing.assert_array_equal(channel.evaluate_derivative(t[1:]), np.zeros(10))
    np.testing.assert_array_equal(channel.tangent_out[0], 0.0)
    np.testing.assert_array_equal(channel.coefficients[0, :3], 0.0)
    np.testing.assert_array_equal(channel.coefficients[0, 3], [0.0])
    # the following span is still a cubic from 5 to 3
    assert 3.0 < float(channel.evaluate(1.5)) < 5.0


def test_step_next_span_holds_the_next_key_value():
    channel = Channel([0.0, 1.0, 2.0], [[0.0, 1.0], [5.0, -1.0], [3.0, 0.0]], rule_out="step_next")
    assert channel.rule_out == ("step_next",) * 3
    np.testing.assert_array_equal(channel.evaluate(0.0), [0.0, 1.0])  # exact on the key
    t = np.linspace(0.0, 1.0, 11)[1:]
    np.testing.assert_array_equal(channel.evaluate(t), np.tile([5.0, -1.0], (10, 1)))
    t = np.linspace(1.0, 2.0, 11)[1:]
    np.testing.assert_array_equal(channel.evaluate(t), np.tile([3.0, 0.0], (10, 1)))
    np.testing.assert_array_equal(channel.evaluate_derivative(np.array([0.3, 1.7])), np.zeros((2, 2)))


def test_all_step_channel_is_a_staircase():
    times = np.array([0.0, 0.5, 2.0, 3.0])
    values = np.array([1.0, -2.0, 4.0, 0.5])
    channel = Channel(times, values, rule_out="step")
    t = np.linspace(0.0, 3.0, 301)
    expected = values[np.searchsorted(times, t, side="right") - 1]
    np.testing.assert_array_equal(channel.evaluate(t), expected)


@pytest.mark.parametrize("rule", ["step", "step_next"])
def test_step_rules_refused_on_the_in_side(rule):
    with pytest.raises(InvalidArgumentError):
        Channel([0.0, 1.0], [0.0, 1.0], rule_in=rule)
    with pytest.raises(InvalidArgumentError):
        Channel([0.0, 1.0], [0.0, 1.0], rule_in=["smooth", rule])
    channel = Channel([0.0, 1.0], [0.0, 1.0])
    with pytest.raises(InvalidArgumentError):
        channel.set_rules(0, rule_in=rule)
    with pytest.raises(InvalidArgumentError):
        channel.insert_key(0.5, 0.2, rule_in=rule)
    assert channel.rule_in == ("smooth", "smooth")
    assert channel.key_count == 2


@pytest.mark.parametrize(
    "kwargs",
    [
        {"rule_in": "bogus"},
        {"rule_out": "Smooth"},
        {"rule_out": ["smooth", "nope"]},
        {"rule_in": 3},
        {"pre": "wrap"},
        {"post": "loop"},
        {"post": ""},
    ],
)
def test_unknown_rule_or_mode_names_raise(kwargs):
    with pytest.raises(InvalidArgumentError):
        Channel([0.0, 1.0], [0.0, 1.0], **kwargs)


def test_unknown_names_raise_in_setters():
    channel = Channel([0.0, 1.0], [0.0, 1.0])
    with pytest.raises(InvalidArgumentError):
        channel.set_rules(0, rule_out="curvy")
    with pytest.raises(InvalidArgumentError):
        channel.pre = "mirror"
    with pytest.raises(InvalidArgumentError):
        channel.post = "repeat"
    with pytest.raises(InvalidArgumentError):
        channel.insert_key(0.5, 0.0, rule_out="jump")


def test_an_empty_rule_name_is_unknown_in_set_rules():
    """set_rules(0, rule_in="") was ignored: the empty string was taken for "not given"."""
    channel = Channel([0.0, 1.0], [0.0, 1.0])
    for side in ("in", "out"):
        with pytest.raises(InvalidArgumentError, match="unknown") as caught:
            channel.set_rules(0, **{f"rule_{side}": ""})
        assert caught.value.field == side
    assert channel.rule_in == channel.rule_out == ("smooth", "smooth")


# ---------------------------------------------------------------------------- evaluation cases


@pytest.mark.parametrize(("pre", "post"), list(itertools.product(MODES, MODES)))
def test_exact_key_values_and_t_last_for_every_mode(pre, post):
    rng = np.random.default_rng(5 * MODES.index(pre) + MODES.index(post))
    for dimension in (None, 3):
        channel = random_channel(
            rng, count=6, dimension=dimension, rules=(*CUBIC_RULES, "step", "step_next"), pre=pre, post=post
        )
        for k, t in enumerate(channel.times):
            np.testing.assert_array_equal(channel.evaluate(t), channel.values[k])
        np.testing.assert_array_equal(channel.evaluate(channel.times), channel.values)
        np.testing.assert_array_equal(channel.evaluate(channel.end), channel.values[-1])
        np.testing.assert_array_equal(channel.evaluate(channel.start), channel.values[0])


def test_the_four_evaluation_cases():
    times = [0.0, 1.0, 3.0, 4.0]
    channel = Channel(times, HAND_V, pre="constant", post="constant")
    assert channel.evaluate(-5.0) == 0.0  # before the first key
    assert channel.evaluate(9.0) == 3.0  # after the last key
    assert channel.evaluate(3.0) == 1.0  # exactly on a key
    expected = direct_hermite(2.0, 1.0, 3.0, 2.0, 1.0, 1 / 3, 1 / 3)  # between keys
    assert channel.evaluate(2.0) == pytest.approx(float(expected), rel=1e-14)
    t = np.array([[-5.0, 9.0], [3.0, 2.0]])
    got = channel.evaluate(t)
    assert got.shape == (2, 2)
    np.testing.assert_allclose(got, [[0.0, 3.0], [1.0, float(expected)]], rtol=1e-14)


def test_output_shapes_scalar_and_vector():
    scalar = Channel([0.0, 1.0, 2.0], [0.0, 1.0, 0.0])
    vector = Channel([0.0, 1.0, 2.0], np.arange(6.0).reshape(3, 2))
    single = Channel([0.0, 1.0, 2.0], np.arange(3.0).reshape(3, 1))
    assert scalar.is_scalar and not vector.is_scalar and not single.is_scalar
    assert np.shape(scalar.evaluate(0.5)) == ()
    assert float(scalar.evaluate(0.5)) == pytest.approx(
        float(Channel([0, 1, 2], [0, 1, 0]).evaluate([0.5])[0])
    )
    assert scalar.evaluate([0.5, 1.5]).shape == (2,)
    assert scalar.evaluate(np.zeros((3, 4))).shape == (3, 4)
    assert scalar.evaluate_derivative(np.zeros((3, 4))).shape == (3, 4)
    assert vector.evaluate(0.5).shape == (2,)
    assert vector.evaluate(np.zeros((3, 4))).shape == (3, 4, 2)
    assert vector.evaluate_derivative(np.zeros((5,))).shape == (5, 2)
    assert single.evaluate(np.zeros(5)).shape == (5, 1)
    assert scalar.values.shape == (3,) and vector.values.shape == (3, 2)
    assert scalar.tangent_in.shape == (3,) and vector.tangent_out.shape == (3, 2)


def test_array_evaluation_equals_pointwise():
    rng = np.random.default_rng(7)
    channel = random_channel(rng, count=6, dimension=2, pre="bounce", post="cycle_offset")
    t = rng.uniform(channel.start - 10, channel.end + 10, 40)
    batch = channel.evaluate(t)
    for i, ti in enumerate(t):
        np.testing.assert_array_equal(channel.evaluate(ti), batch[i])
        np.testing.assert_array_equal(channel.evaluate_derivative(ti), channel.evaluate_derivative(t)[i])


# ---------------------------------------------------------------------------- extrapolation


def test_constant_extrapolation_holds_end_values():
    rng = np.random.default_rng(11)
    channel = random_channel(rng, count=5, dimension=2)  # constant by default
    assert channel.pre == "constant" and channel.post == "constant"
    before = channel.start - np.array([1e-9, 0.5, 3.0, 1e3])
    after = channel.end + np.array([1e-9, 0.5, 3.0, 1e3])
    np.testing.assert_array_equal(channel.evaluate(before), np.tile(channel.values[0], (4, 1)))
    np.testing.assert_array_equal(channel.evaluate(after), np.tile(channel.values[-1], (4, 1)))
    np.testing.assert_array_equal(channel.evaluate_derivative(before), np.zeros((4, 2)))
    np.testing.assert_array_equal(channel.evaluate_derivative(after), np.zeros((4, 2)))


def test_linear_extrapolation_follows_first_in_and_last_out_tangents():
    times = [-2.0, -0.5, 1.0, 1.5]
    values = [1.0, 2.0, -1.0, 0.5]
    channel = Channel(
        times,
        values,
        rule_in="fixed",
        rule_out="fixed",
        tangent_in=[3.0, 0, 0, 7.0],
        tangent_out=[-1.0, 0, 0, -4.0],
        pre="linear",
        post="linear",
    )
    x = np.array([0.25, 1.0, 10.0, 123.5])
    np.testing.assert_allclose(channel.evaluate(-2.0 - x), 1.0 - 3.0 * x, rtol=1e-14)
    np.testing.assert_allclose(channel.evaluate(1.5 + x), 0.5 - 4.0 * x, rtol=1e-14)
    np.testing.assert_allclose(channel.evaluate_derivative(-2.0 - x), np.full(4, 3.0), rtol=1e-14)
    np.testing.assert_allclose(channel.evaluate_derivative(1.5 + x), np.full(4, -4.0), rtol=1e-14)


def test_linear_extrapolation_with_rules_and_vectors():
    times = [0.0, 1.0, 3.0]
    values = [[0.0, 1.0], [2.0, 1.0], [1.0, 4.0]]
    channel = Channel(times, values, pre="linear", post="linear")  # smooth: one-sided slopes
    x = np.array([0.5, 4.0])
    np.testing.assert_allclose(channel.evaluate(-x), [[-1.0, 1.0], [-8.0, 1.0]], rtol=1e-14)
    np.testing.assert_allclose(channel.evaluate(3.0 + x), [[0.75, 4.75], [-1.0, 10.0]], rtol=1e-14)
    np.testing.assert_allclose(channel.evaluate_derivative(3.0 + x), [[-0.5, 1.5]] * 2, rtol=1e-14)
    # a value-continuous join at both ends
    np.testing.assert_allclose(channel.evaluate(3.0 + 1e-9), values[2], atol=1e-8)


@pytest.mark.parametrize("rule", ["step", "step_next", "constant"])
def test_linear_extrapolation_with_flat_last_rule_has_zero_slope(rule):
    channel = Channel(
        [0.0, 1.0, 2.0], [0.0, 1.0, 3.0], rule_out=["smooth", "smooth", rule], post="linear", pre="linear"
    )
    x = np.array([0.5, 2.0, 50.0])
    np.testing.assert_array_equal(channel.evaluate(2.0 + x), np.full(3, 3.0))
    np.testing.assert_array_equal(channel.evaluate_derivative(2.0 + x), np.zeros(3))
    # the pre side still follows the first key's in tangent (smooth: s_right = 1)
    np.testing.assert_allclose(channel.evaluate(-x), -x, rtol=1e-14)


def test_linear_pre_with_step_first_key_uses_in_tangent():
    # step only defines key 0's out side; its in side (linear -> s_right = 4) drives pre
    channel = Channel([0.0, 1.0], [1.0, 5.0], rule_in="linear", rule_out="step", pre="linear", post="linear")
    np.testing.assert_allclose(channel.evaluate(-0.5), -1.0, rtol=1e-14)
    np.testing.assert_array_equal(channel.evaluate(0.5), 1.0)
    np.testing.assert_array_equal(channel.evaluate(1.5), 5.0)  # last out rule is step -> slope 0


def cycle_channel(dimension=None, **modes) -> Channel:
    rng = np.random.default_rng(21)
    times = np.array([-1.5, -0.25, 0.5, 2.0, 2.75])
    shape = (5,) if dimension is None else (5, dimension)
    return Channel(times, rng.normal(size=shape), **modes)


@pytest.mark.parametrize("side", ["pre", "post"])
@pytest.mark.parametrize("dimension", [None, 2])
def test_cycle_extrapolation_is_periodic(side, dimension):
    channel = cycle_channel(dimension, **{side: "cycle"})
    period = channel.end - channel.start
    rng = np.random.default_rng(3)
    t = rng.uniform(channel.start, channel.end, 50)
    cycles = [-3, -2, -1] if side == "pre" else [1, 2, 3]
    for n in cycles:
        np.testing.assert_allclose(
            channel.evaluate(t + n * period), channel.evaluate(t), rtol=1e-9, atol=1e-9
        )
        np.testing.assert_allclose(
            channel.evaluate_derivative(t + n * period), channel.evaluate_derivative(t), rtol=1e-7, atol=1e-7
        )
    # keys repeat too
    for n in cycles:
        np.testing.assert_allclose(
            channel.evaluate(channel.times[1:-1] + n * period), channel.values[1:-1], rtol=1e-9, atol=1e-12
        )
    # the other side stays constant
    other = channel.start - 1.0 if side == "post" else channel.end + 1.0
    held = channel.values[0] if side == "post" else channel.values[-1]
    np.testing.assert_array_equal(channel.evaluate(other), held)


@pytest.mark.parametrize("side", ["pre", "post"])
@pytest.mark.parametrize("dimension", [None, 3])
def test_cycle_offset_shifts_each_cycle_and_is_continuous(side, dimension):
    channel = cycle_channel(dimension, **{side: "cycle_offset"})
    period = channel.end - channel.start
    delta = np.asarray(channel.values[-1] - channel.values[0])
    rng = np.random.default_rng(4)
    t = rng.uniform(channel.start, channel.end, 50)
    cycles = [-4, -2, -1] if side == "pre" else [1, 2, 5]
    for n in cycles:
        shifted = channel.evaluate(t + n * period)
        np.testing.assert_allclose(shifted, channel.evaluate(t) + n * delta, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(
            channel.evaluate_derivative(t + n * period), channel.evaluate_derivative(t), rtol=1e-7, atol=1e-7
        )
    # continuous at the seams (value at the seam = key value shifted), several cycles away
    seams = channel.start + period * np.array(cycles if side == "post" else [n + 1 for n in cycles])
    seams = np.concatenate([seams, [channel.start] if side == "pre" else [channel.end]])
    eps = 1e-8
    np.testing.assert_allclose(channel.evaluate(seams - eps), channel.evaluate(seams + eps), atol=1e-6)
    for n in cycles:
        np.testing.assert_allclose(
            channel.evaluate(channel.end + n * period), channel.values[-1] + n * delta, rtol=1e-9, atol=1e-9
        )


@pytest.mark.parametrize("dimension", [None, 2])
def test_bounce_post_is_mirror_symmetric(dimension):
    channel = cycle_channel(dimension, post="bounce")
    period = channel.end - channel.start
    x = np.linspace(0.0, period, 97)
    np.testing.assert_allclose(
        channel.evaluate(channel.end + x), channel.evaluate(channel.end - x), rtol=1e-10, atol=1e-10
    )
    np.testing.assert_allclose(
        channel.evaluate(channel.end + period + x),
        channel.evaluate(channel.start + x),
        rtol=1e-10,
        atol=1e-10,
    )
    # period 2P, several bounces away
    t = np.linspace(channel.start, channel.end, 41)
    np.testing.assert_allclose(channel.evaluate(t + 6 * period), channel.evaluate(t), rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(channel.evaluate(channel.end + period), channel.values[0], rtol=1e-12)
    # derivative negated in the mirrored run
    inner = x[1:-1][np.all(np.abs((channel.end - x[1:-1])[:, None] - channel.times) > 1e-3, axis=1)]
    np.testing.assert_allclose(
        channel.evaluate_derivative(channel.end + inner),
        -channel.evaluate_derivative(channel.end - inner),
        rtol=1e-9,
        atol=1e-9,
    )


def test_bounce_pre_is_mirror_symmetric():
    channel = cycle_channel(None, pre="bounce")
    period = channel.end - channel.start
    x = np.linspace(0.0, period, 97)
    np.testing.assert_allclose(
        channel.evaluate(channel.start - x), channel.evaluate(channel.start + x), rtol=1e-10, atol=1e-10
    )
    np.testing.assert_allclose(
        channel.evaluate(channel.start - period - x),
        channel.evaluate(channel.end - x),
        rtol=1e-10,
        atol=1e-10,
    )
    np.testing.assert_allclose(channel.evaluate(channel.start - period), channel.values[-1], rtol=1e-12)
    t = np.linspace(channel.start, channel.end, 41)
    np.testing.assert_allclose(channel.evaluate(t - 4 * period), channel.evaluate(t), rtol=1e-9, atol=1e-9)
    inner = np.array([0.1, 0.6, 1.3, 2.9, 3.7])
    np.testing.assert_allclose(
        channel.evaluate_derivative(channel.start - inner),
        -channel.evaluate_derivative(channel.start + inner),
        rtol=1e-9,
    )


def test_bounce_symmetry_is_exact_on_dyadic_times():
    channel = Channel([0.0, 0.5, 1.25, 2.0], [0.0, 3.0, -1.0, 2.0], pre="bounce", post="bounce")
    x = np.arange(0, 129) / 64.0  # 0 .. 2 = P, exactly representable
    np.testing.assert_array_equal(channel.evaluate(2.0 + x), channel.evaluate(2.0 - x))
    np.testing.assert_array_equal(channel.evaluate(-x), channel.evaluate(x))


def test_modes_apply_independently_before_and_after():
    times = [0.0, 1.0, 2.0]
    values = [0.0, 1.0, 3.0]
    base = Channel(times, values)
    for pre, post in itertools.product(MODES, MODES):
        channel = Channel(times, values, pre=pre, post=post)
        reference_pre = Channel(times, values, pre=pre)
        reference_post = Channel(times, values, post=post)
        before = np.array([-5.3, -2.5, -0.7])
        after = np.array([2.3, 3.9, 7.1])
        np.testing.assert_array_equal(channel.evaluate(before), reference_pre.evaluate(before))
        np.testing.assert_array_equal(channel.evaluate(after), reference_post.evaluate(after))
        inside = np.linspace(0.0, 2.0, 9)
        np.testing.assert_array_equal(channel.evaluate(inside), base.evaluate(inside))
        assert channel.pre == pre and channel.post == post


def test_cycle_offset_vector_hand_example():
    # ramp 0 -> 1 over [0, 1]: cycle_offset continues it as the identity line
    channel = Channel(
        [0.0, 1.0],
        [[0.0, 10.0], [1.0, 8.0]],
        rule_in="linear",
        rule_out="linear",
        pre="cycle_offset",
        post="cycle_offset",
    )
    t = np.array([-3.75, -1.5, 1.25, 2.5, 4.0])
    np.testing.assert_allclose(
        channel.evaluate(t), np.stack([t, 10.0 - 2.0 * t], axis=1), rtol=1e-13, atol=1e-13
    )
    np.testing.assert_allclose(channel.evaluate_derivative(t), np.tile([1.0, -2.0], (5, 1)), rtol=1e-13)


# ---------------------------------------------------------------------------- derivative


@pytest.mark.parametrize("seed", range(4))
def test_derivative_matches_finite_differences_inside_spans(seed):
    rng = np.random.default_rng(400 + seed)
    channel = random_channel(rng, count=6, dimension=2, rules=(*CUBIC_RULES, "step", "step_next"))
    t = inside_span_times(channel.times, 6, rng)
    np.testing.assert_allclose(
        channel.evaluate_derivative(t), central_difference(channel, t), rtol=1e-5, atol=1e-5
    )


@pytest.mark.parametrize("mode", ["cycle", "cycle_offset", "bounce", "linear", "constant"])
def test_derivative_matches_finite_differences_when_extrapolated(mode):
    rng = np.random.default_rng(500)
    channel = random_channel(rng, count=5, pre=mode, post=mode)
    period = channel.end - channel.start
    inner = inside_span_times(channel.times, 4, rng)
    for n in (-3, -1, 1, 2):
        # bounce mirrors a span inside its cycle, so shifted span interiors stay interiors
        t = inner + n * period
        np.testing.assert_allclose(
            channel.evaluate_derivative(t), central_difference(channel, t), rtol=1e-5, atol=1e-5
        )
    if mode == "constant":
        np.testing.assert_array_equal(channel.evaluate_derivative(inner - 3 * period), 0.0)
    if mode == "linear":
        np.testing.assert_array_equal(channel.evaluate_derivative(channel.start - 1.0), channel.tangent_in[0])
        np.testing.assert_array_equal(channel.evaluate_derivative(channel.end + 1.0), channel.tangent_out[-1])


@pytest.mark.parametrize("mode", ["cycle", "cycle_offset", "bounce"])
def test_derivative_on_a_repeated_key_is_its_out_side_in_clip_time(mode: str) -> None:
    """On a key the out side counts, in clip time: where ``bounce`` runs the keys backwards that
    is the end of the span before the key (it gave the in side, +1 instead of -1 at t = 3)."""
    rng = np.random.default_rng(7)
    channel = Channel(
        [0.0, 1.0, 2.5, 3.0], rng.normal(size=4), rule_in="linear", rule_out="linear", pre=mode, post=mode
    )
    period = 3.0
    for key in (1.0, 2.5):
        for n in (-2, -1, 1, 2, 3):
            image = key + n * period
            if mode == "bounce" and n % 2:
                image = (n + 1) * period - key  # mirrored: clip time runs the keys backwards
            after = (channel.evaluate([image + 1e-6]) - channel.evaluate([image]))[0] / 1e-6
            np.testing.assert_allclose(channel.evaluate_derivative([image])[0], after, rtol=1e-4, atol=1e-6)


def test_derivative_of_scalar_hand_example():
    # span [1, 3] from 2 to 1 with tangents 1/3: derivative of the Hermite at its middle
    channel = Channel(HAND_T, HAND_V)
    dt = 2.0
    # d/dt of h00 p0 + h10 dt m0 + h01 p1 + h11 dt m1 at u = 1/2
    u = 0.5
    d = (
        (6 * u**2 - 6 * u) * 2.0
        + (3 * u**2 - 4 * u + 1) * dt / 3
        + (-6 * u**2 + 6 * u) * 1.0
        + (3 * u**2 - 2 * u) * dt / 3
    )
    assert channel.evaluate_derivative(2.0) == pytest.approx(d / dt, rel=1e-13)


# ---------------------------------------------------------------------------- key editing


def assert_same_curve(channel: Channel, times, values, **kwargs) -> None:
    fresh = Channel(times, values, **kwargs)
    np.testing.assert_array_equal(channel.times, fresh.times)
    np.testing.assert_array_equal(channel.values, fresh.values)
    np.testing.assert_allclose(channel.coefficients, fresh.coefficients, rtol=1e-15, atol=0)
    np.testing.assert_array_equal(channel.inv_dt, fresh.inv_dt)
    t = np.linspace(fresh.start - 3.0, fresh.end + 3.0, 211)
    np.testing.assert_array_equal(channel.evaluate(t), fresh.evaluate(t))
    np.testing.assert_array_equal(channel.evaluate_derivative(t), fresh.evaluate_derivative(t))


def editable(seed: int = 0, dimension: int | None = None) -> Channel:
    rng = np.random.default_rng(600 + seed)
    times = np.array([0.0, 0.75, 1.5, 3.0, 3.5])
    shape = (5,) if dimension is None else (5, dimension)
    return Channel(times, rng.normal(size=shape), pre="linear", post="cycle_offset")


@pytest.mark.parametrize("dimension", [None, 2])
@pytest.mark.parametrize("when", [-1.0, 0.25, 2.0, 3.25, 5.0])
def test_insert_key_matches_fresh_channel(dimension, when):
    channel = editable(1, dimension)
    revision = channel.revision
    old_times, old_values = channel.times.copy(), channel.values.copy()
    before = channel.evaluate(np.linspace(-2, 6, 50))
    value = 9.0 if dimension is None else np.full(dimension, 9.0)
    index = channel.insert_key(when, value)
    assert channel.revision > revision
    assert index == int(np.searchsorted(old_times, when))
    assert channel.key_count == 6
    assert channel.coefficients.shape[0] == 5
    times = np.insert(old_times, index, when)
    values = np.insert(old_values, index, value, axis=0)
    assert_same_curve(channel, times, values, pre="linear", post="cycle_offset")
    assert channel.evaluate(when) == pytest.approx(value)
    assert not np.array_equal(before, channel.evaluate(np.linspace(-2, 6, 50)))


def test_insert_key_with_rules_and_tangents():
    channel = editable(2)
    channel.insert_key(1.0, 0.5, rule_out="step", tangent_in=2.5)
    assert channel.rule_in[2] == "fixed" and channel.rule_out[2] == "step"
    assert channel.tangent_in[2] == 2.5
    times = np.array([0.0, 0.75, 1.0, 1.5, 3.0, 3.5])
    values = np.insert(editable(2).values, 2, 0.5)
    assert_same_curve(
        channel,
        times,
        values,
        rule_in=["smooth", "smooth", "fixed", "smooth", "smooth", "smooth"],
        rule_out=["smooth", "smooth", "step", "smooth", "smooth", "smooth"],
        tangent_in=[0.0, 0.0, 2.5, 0.0, 0.0, 0.0],
        pre="linear",
        post="cycle_offset",
    )
    np.testing.assert_array_equal(channel.evaluate([1.0, 1.2, 1.4]), [0.5, 0.5, 0.5])


def test_insert_key_on_existing_time_raises():
    channel = editable(3)
    revision = channel.revision
    with pytest.raises(InvalidArgumentError):
        channel.insert_key(1.5, 0.0)
    with pytest.raises(InvalidArgumentError):
        channel.insert_key(np.nan, 0.0)
    with pytest.raises(InvalidArgumentError):
        channel.insert_key(1.25, np.inf)
    with pytest.raises(InvalidArgumentError):
        channel.insert_key(1.25, [1.0, 2.0])  # scalar channel
    with pytest.raises(InvalidArgumentError):
        channel.insert_key(1.25, 0.0, rule_in="fixed")  # fixed without a tangent
    assert channel.key_count == 5 and channel.revision == revision


def test_a_key_time_is_one_number_named_time():
    """insert_key([0.5], ...) and move_key(1, array([0.5])) raised a bare TypeError from
    float(); a NaN time was blamed on ``t``, not the argument ``time``."""
    for channel in (editable(3), RotationChannel([0.0, 1.0], [[0, 0, 0, 1], [0, 0, 1, 0]])):
        times = channel.times.copy()
        for edit in (
            lambda c=channel: c.insert_key([0.5], c.values[0]),
            lambda c=channel: c.move_key(1, np.array([0.5])),
        ):
            with pytest.raises(InvalidArgumentError, match="one number of seconds") as caught:
                edit()
            assert caught.value.field == "time"
        for bad in (np.nan, np.inf):
            with pytest.raises(InvalidArgumentError, match="finite") as caught:
                channel.insert_key(bad, channel.values[0])
            assert caught.value.field == "time"
        np.testing.assert_array_equal(channel.times, times)


@pytest.mark.parametrize("index", [0, 2, 4, -1])
def test_remove_key_matches_fresh_channel(index):
    channel = editable(4, 3)
    times, values = channel.times.copy(), channel.values.copy()
    revision = channel.revision
    channel.remove_key(index)
    assert channel.revision > revision
    assert_same_curve(
        channel, np.delete(times, index), np.delete(values, index, axis=0), pre="linear", post="cycle_offset"
    )


def test_remove_down_to_one_key_then_last_key_raises():
    channel = editable(5)
    for _ in range(4):
        channel.remove_key(0)
    assert channel.key_count == 1
    np.testing.assert_array_equal(channel.evaluate([-10.0, 3.5, 10.0]), np.full(3, channel.values[0]))
    with pytest.raises(InvalidArgumentError):
        channel.remove_key(0)
    assert channel.key_count == 1
    with pytest.raises(InvalidArgumentError):
        editable(5).remove_key(5)


@pytest.mark.parametrize(
    ("index", "when"), [(0, -0.5), (0, 0.5), (2, 1.0), (2, 2.9), (4, 3.25), (4, 8.0), (-1, 4.0)]
)
def test_move_key_matches_fresh_channel(index, when):
    channel = editable(6, 2)
    times, values = channel.times.copy(), channel.values.copy()
    revision = channel.revision
    channel.move_key(index, when)
    assert channel.revision > revision
    times[index] = when
    assert_same_curve(channel, times, values, pre="linear", post="cycle_offset")
    np.testing.assert_array_equal(channel.evaluate(when), values[index])


@pytest.mark.parametrize(
    ("index", "when"), [(1, 0.0), (1, -0.1), (2, 3.0), (2, 3.2), (0, 0.75), (4, 3.0), (3, 0.5)]
)
def test_move_key_onto_or_past_a_neighbour_raises(index, when):
    channel = editable(7)
    times = channel.times.copy()
    before = channel.evaluate(np.linspace(0, 3.5, 20))
    with pytest.raises(InvalidArgumentError):
        channel.move_key(index, when)
    np.testing.assert_array_equal(channel.times, times)
    np.testing.assert_array_equal(channel.evaluate(np.linspace(0, 3.5, 20)), before)


def test_move_key_to_nan_raises():
    with pytest.raises(InvalidArgumentError):
        editable(7).move_key(1, np.nan)


def test_set_value_recomputes_neighbouring_spans():
    channel = editable(8)
    times, values = channel.times.copy(), channel.values.copy()
    old = channel.coefficients.copy()
    revision = channel.revision
    channel.set_value(2, 10.0)
    assert channel.revision == revision + 1
    values[2] = 10.0
    assert_same_curve(channel, times, values, pre="linear", post="cycle_offset")
    assert channel.evaluate(1.5) == 10.0
    # smooth tangents of keys 1..3 depend on key 2, so spans 0..3 all change
    for span in range(4):
        assert not np.array_equal(channel.coefficients[span], old[span])
    with pytest.raises(InvalidArgumentError):
        channel.set_value(2, np.nan)
    with pytest.raises(InvalidArgumentError):
        channel.set_value(9, 1.0)


def test_set_value_vector_and_wrong_dimension():
    channel = editable(9, 2)
    times, values = channel.times.copy(), channel.values.copy()
    channel.set_value(-1, [4.0, -4.0])
    values[-1] = [4.0, -4.0]
    assert_same_curve(channel, times, values, pre="linear", post="cycle_offset")
    with pytest.raises(InvalidArgumentError):
        channel.set_value(0, [1.0, 2.0, 3.0])
    with pytest.raises(InvalidArgumentError):
        channel.set_value(0, 1.0)


def test_set_rules_recomputes_coefficients():
    channel = editable(10)
    times, values = channel.times.copy(), channel.values.copy()
    revision = channel.revision
    before = channel.evaluate(np.linspace(0, 3.5, 50))
    channel.set_rules(1, rule_in="linear", rule_out="step")
    channel.set_rules(3, rule_out="clamped")
    assert channel.revision == revision + 2
    rule_in = ["smooth", "linear", "smooth", "smooth", "smooth"]
    rule_out = ["smooth", "step", "smooth", "clamped", "smooth"]
    assert channel.rule_in == tuple(rule_in) and channel.rule_out == tuple(rule_out)
    assert_same_curve(
        channel, times, values, rule_in=rule_in, rule_out=rule_out, pre="linear", post="cycle_offset"
    )
    assert not np.array_equal(before, channel.evaluate(np.linspace(0, 3.5, 50)))
    np.testing.assert_array_equal(channel.evaluate([0.8, 1.0, 1.4]), np.full(3, values[1]))


def test_set_tangents_makes_sides_fixed():
    channel = editable(11)
    times, values = channel.times.copy(), channel.values.copy()
    old = channel.coefficients.copy()
    channel.set_tangents(2, tangent_in=1.5)
    channel.set_tangents(3, tangent_in=-2.0, tangent_out=0.25)
    assert channel.rule_in[2] == "fixed" and channel.rule_out[2] == "smooth"
    assert channel.tangent_in[2] == 1.5 and channel.tangent_in[3] == -2.0 and channel.tangent_out[3] == 0.25
    rule_in = ["smooth", "smooth", "fixed", "fixed", "smooth"]
    rule_out = ["smooth", "smooth", "smooth", "fixed", "smooth"]
    tangent_in = [0.0, 0.0, 1.5, -2.0, 0.0]
    tangent_out = [0.0, 0.0, 0.0, 0.25, 0.0]
    assert_same_curve(
        channel,
        times,
        values,
        rule_in=rule_in,
        rule_out=rule_out,
        tangent_in=tangent_in,
        tangent_out=tangent_out,
        pre="linear",
        post="cycle_offset",
    )
    np.testing.assert_array_equal(channel.coefficients[0], old[0])
    assert not np.array_equal(channel.coefficients[1], old[1])
    with pytest.raises(InvalidArgumentError):
        channel.set_tangents(0, tangent_in=np.nan)
    with pytest.raises(InvalidArgumentError):
        channel.set_tangents(0, tangent_out=[1.0, 2.0])


def test_set_rules_fixed_remembers_the_last_given_tangent():
    channel = Channel([0.0, 1.0, 2.0], [0.0, 1.0, 0.0], tangent_in=[0.0, 4.0, 0.0])
    channel.set_rules(1, rule_in="smooth")
    assert channel.tangent_in[1] == 0.0
    channel.set_rules(1, rule_in="fixed")
    assert channel.tangent_in[1] == 4.0


def test_set_rules_fixed_without_any_tangent_raises():
    # spec: "a fixed rule without tangent is an error" (the constructor and insert_key refuse it)
    channel = Channel([0.0, 1.0, 2.0], [0.0, 1.0, 0.0])
    with pytest.raises(InvalidArgumentError):
        channel.set_rules(1, rule_in="fixed")


def test_extrapolation_setters_rebuild():
    channel = editable(12)
    revision = channel.revision
    before = channel.evaluate(10.0)
    channel.post = "constant"
    assert channel.revision == revision + 1
    assert channel.evaluate(10.0) == channel.values[-1]
    assert channel.evaluate(10.0) != before
    channel.pre = "cycle"
    assert channel.pre == "cycle"
    assert_same_curve(channel, channel.times.copy(), channel.values.copy(), pre="cycle", post="constant")


def test_keys_are_read_only():
    channel = editable(13)
    for array in (channel.times, channel.values, channel.coefficients, channel.inv_dt, channel.tangent_in):
        with pytest.raises(ValueError):
            array[0] = 1.0


def test_key_views_cannot_be_made_writable():
    """The views' base was the channel's own writable array: values.setflags(write=True) then
    values[1] = 100 left evaluate and the coefficients disagreeing with the keys."""
    import copy
    import pickle

    vector = Channel([0.0, 1.0, 2.0], [[0.0, 1.0], [1.0, 0.0], [0.0, 1.0]])
    rotation = RotationChannel([0.0, 1.0], [[0, 0, 0, 1], [0, 0, 1, 0]], velocity_pre=[0.0, 0.0, 1.0])
    for channel in (editable(5), vector, pickle.loads(pickle.dumps(vector)), copy.deepcopy(vector), rotation):
        names = ("times", "values", "tangent_in", "tangent_out", "coefficients", "inv_dt", "aligned_values")
        for name in (*names, "velocity_pre"):
            view = getattr(channel, name, None)
            if view is None:
                continue
            with pytest.raises(ValueError, match="WRITEABLE"):
                view.setflags(write=True)
    vector.set_value(1, [5.0, 5.0])  # edits replace the arrays, as ever
    assert vector.evaluate(1.0).tolist() == [5.0, 5.0]


# ---------------------------------------------------------------------------- validation


@pytest.mark.parametrize(
    ("times", "values"),
    [
        ([0.0, np.nan, 2.0], [0.0, 1.0, 2.0]),
        ([0.0, 1.0, np.inf], [0.0, 1.0, 2.0]),
        ([-np.inf, 1.0, 2.0], [0.0, 1.0, 2.0]),
        ([0.0, 1.0, 2.0], [0.0, np.nan, 2.0]),
        ([0.0, 1.0, 2.0], [[0.0, 1.0], [1.0, np.inf], [2.0, 0.0]]),
        ([0.0, 2.0, 1.0], [0.0, 1.0, 2.0]),
        ([0.0, 1.0, 1.0], [0.0, 1.0, 2.0]),
        ([3.0, 2.0, 1.0], [0.0, 1.0, 2.0]),
        ([], []),
        ([[0.0, 1.0]], [0.0, 1.0]),
        ([0.0, 1.0, 2.0], [0.0, 1.0]),
        ([0.0, 1.0, 2.0], [0.0, 1.0, 2.0, 3.0]),
        ([0.0, 1.0], [[0.0, 1.0], [1.0, 2.0], [2.0, 3.0]]),
        ([0.0, 1.0], np.zeros((2, 2, 2))),
        ([0.0, 1.0], 5.0),
        ([0.0, 1.0], ["a", "b"]),
    ],
)
def test_invalid_keys_raise(times, values):
    with pytest.raises(InvalidArgumentError):
        Channel(times, values)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"tangent_in": [0.0, 1.0]},
        {"tangent_out": [0.0, 1.0, 2.0, 3.0]},
        {"tangent_in": [[0.0, 1.0]] * 3},
        {"tangent_out": [0.0, np.nan, 1.0]},
        {"rule_in": "fixed"},
        {"rule_out": ["smooth", "fixed", "smooth"]},
        {"rule_in": ["smooth", "smooth"]},
    ],
)
def test_invalid_tangents_and_rules_raise(kwargs):
    with pytest.raises(InvalidArgumentError):
        Channel([0.0, 1.0, 2.0], [0.0, 1.0, 0.0], **kwargs)


def test_vector_tangent_shape_must_match():
    values = np.zeros((3, 2))
    Channel([0.0, 1.0, 2.0], values, tangent_in=np.ones((3, 2)))
    with pytest.raises(InvalidArgumentError):
        Channel([0.0, 1.0, 2.0], values, tangent_in=np.ones((3, 3)))
    with pytest.raises(InvalidArgumentError):
        Channel([0.0, 1.0, 2.0], values, tangent_out=np.ones(3))
    with pytest.raises(InvalidArgumentError):
        Channel([0.0, 1.0, 2.0], values, rule_out="fixed")


def test_invalid_argument_error_is_a_value_error():
    with pytest.raises(ValueError):
        Channel([1.0, 0.0], [0.0, 1.0])


def test_keys_too_large_for_the_curve_arithmetic_raise_and_edits_are_undone() -> None:
    with pytest.raises(InvalidArgumentError, match="overflows"):
        Channel([0.0, 1.0], [[1e308] * 3, [-1e308, 0.0, 0.0]], rule_in="linear", rule_out="linear")
    with pytest.raises(InvalidArgumentError, match="overflows"):
        Channel([0.0, 5e-324], [0.0, 1.0], rule_in="linear", rule_out="linear")
    channel = Channel([0.0, 1.0, 2.0], [0.0, 1.0, 0.0], rule_in="linear", rule_out="linear")
    before = channel.evaluate([0.5, 1.5])
    revision = channel.revision
    with pytest.raises(InvalidArgumentError, match="overflows"):
        channel.set_value(1, 1.7e308)
    np.testing.assert_array_equal(channel.values, [0.0, 1.0, 0.0])
    np.testing.assert_array_equal(channel.evaluate([0.5, 1.5]), before)
    assert channel.revision == revision


def test_hierarchy_levels_of_a_very_deep_chain_come_fast() -> None:
    from player.animation.skeleton import hierarchy_levels

    levels = hierarchy_levels(np.arange(200_000) - 1)  # O(N log N): well under a second
    assert len(levels) == 200_000 and levels[-1].tolist() == [199_999]
    with pytest.raises(InvalidArgumentError, match="own ancestor"):
        hierarchy_levels(np.array([-1, 3, 1, 2]))


@pytest.mark.parametrize("mode", ["constant", "linear", "cycle", "cycle_offset", "bounce"])
def test_times_an_ulp_outside_the_range_stay_on_the_curve(mode: str) -> None:
    """Mapping a time a hair outside the keys can round to just outside them (bounce: t_last - offset
    a hair before t_first). The channel on its own, the sampler and the lecture's mirror must still
    agree: before, Channel.evaluate read the packed arrays' last row there (0.0 instead of 2.0)."""
    rng = np.random.default_rng(0)
    for _ in range(60):
        t0 = round(rng.uniform(0, 3), int(rng.integers(1, 4)))
        t1 = t0 + round(rng.uniform(0.01, 3), int(rng.integers(1, 4)))
        channel = Channel([t0, (t0 + t1) / 2, t1], [2.0, 3.0, 4.0], pre=mode, post=mode)
        period = t1 - t0
        times = np.array(
            [np.nextafter(t0 - k * period, -np.inf) for k in range(5)]
            + [np.nextafter(t1 + k * period, np.inf) for k in range(5)]
        )
        alone = channel.evaluate(times).reshape(-1)
        sampled = Sampler(Clip("c", [Track("a", "x", channel)]), len(times)).sample(times, mode="random")
        np.testing.assert_array_equal(alone, sampled.get("a", "x").reshape(-1))
        if mode in ("constant", "bounce"):  # every one of these times lands on an end key
            assert np.all((np.abs(alone - 2.0) < 1e-9) | (np.abs(alone - 4.0) < 1e-9)), (t0, t1, alone)


def test_a_rotation_an_ulp_before_a_bouncing_range_is_its_first_key() -> None:
    t = np.nextafter(0.1, -np.inf)
    rotation = RotationChannel([0.1, 1.0], [[0, 0, 0, 1], [0, 0, 1, 0]], pre="bounce")
    np.testing.assert_allclose(rotation.evaluate(t), [0, 0, 0, 1], atol=1e-12)


def test_complex_numbers_are_refused_not_truncated() -> None:
    with pytest.raises(InvalidArgumentError, match="real numbers, not complex"):
        Channel([0.0, 1.0], np.array([1 + 5j, 2]))
    with pytest.raises(InvalidArgumentError, match="real numbers, not complex"):
        Channel([0.0, 1.0], [0.0, 1.0]).evaluate(np.array(0.5 + 9j))
    with pytest.raises(InvalidArgumentError, match="real numbers, not complex"):
        Sampler(Clip("c", [Track("a", "x", Channel([0.0, 1.0], [0.0, 1.0]))]), 1).sample(np.array([1j]))


def test_ragged_values_are_refused_by_field() -> None:
    """A ragged value list raised numpy's own ValueError from inside numpy (np.ndim ran first)."""
    with pytest.raises(InvalidArgumentError, match="value must be real numbers") as caught:
        Channel([0, 1], [[0, 1], [1]])
    assert caught.value.field == "value"
    assert Channel([0, 1], [1, 2]).is_scalar and not Channel([0, 1], [[1], [2]]).is_scalar


def test_masked_arrays_are_read_only_where_nothing_is_masked() -> None:
    """numpy reads the values under a mask: a masked key or time must be refused, not used."""
    values = np.ma.masked_array([0.0, 99.0, 2.0], mask=[False, True, False])
    with pytest.raises(InvalidArgumentError, match="value has masked entries") as caught:
        Channel([0.0, 1.0, 2.0], values)
    assert caught.value.field == "value"
    sampler = Sampler(Clip("c", [Track("a", "x", Channel([0.0, 1.0], [0.0, 1.0]))]), 2)
    with pytest.raises(InvalidArgumentError, match="times has masked entries"):
        sampler.sample(np.ma.masked_array([0.5, 7.0], mask=[False, True]))
    unmasked = np.ma.masked_array([0.0, 10.0, 2.0], mask=False)
    assert Channel([0.0, 1.0, 2.0], unmasked).evaluate(1.0) == 10.0
    np.testing.assert_array_equal(sampler.sample(np.ma.masked_array([0.5, 0.25])).scalars[:, 0], [0.5, 0.25])


def test_masked_entries_inside_lists_and_per_frame_arrays_are_refused() -> None:
    from player.animation.skeleton import Skeleton

    row = np.ma.masked_array([7.0, 1.0, 1.0], mask=[True, False, False])
    with pytest.raises(InvalidArgumentError, match="value has masked entries"):
        Channel([0.0, 1.0], [np.zeros(3), row])
    with pytest.raises(InvalidArgumentError, match="value has masked entries"):
        Channel([0.0, 1.0, 2.0], [0.0, np.ma.masked, 2.0])
    with pytest.raises(InvalidArgumentError, match="value has masked entries"):
        Channel([0.0, 1.0, 2.0], np.array([0.0, np.ma.masked, 2.0], dtype=object))
    translation = np.ma.masked_array([[5.0, 0.0, 0.0]], mask=[[True, False, False]])
    with pytest.raises(InvalidArgumentError, match="translation has masked entries"):
        Skeleton(["a"], [-1]).local_matrices(translation, np.array([[0.0, 0.0, 0.0, 1.0]]), np.ones((1, 3)))


def test_each_key_gets_the_tangent_its_rule_gives_a_channel_of_that_rule_alone():
    """Tangents are worked out only for the rules some key has (on either side); each key's
    are still bit for bit those of the channel whose keys all have its rule."""
    rng = np.random.default_rng(31)
    times, values = np.cumsum(rng.uniform(0.1, 1.0, 40)), rng.standard_normal((40, 2))
    tangents = {"tangent_in": rng.standard_normal((40, 2)), "tangent_out": rng.standard_normal((40, 2))}
    names = ["linear", "smooth", "clamped", "fixed", "constant"]
    for chosen in (["linear", "fixed"], ["smooth"], ["clamped", "constant"], names):
        rule_in = list(rng.choice(chosen, 40))
        rule_out = list(rng.choice(names, 40))  # the other side may use rules this one does not
        mixed = Channel(times, values, rule_in=rule_in, rule_out=rule_out, **tangents)
        for name in set(rule_in) | set(rule_out):
            alone = Channel(times, values, rule_in=name, rule_out=name, **tangents)
            for side, rules in (("in", rule_in), ("out", rule_out)):
                keys = [key for key, rule in enumerate(rules) if rule == name]
                got, expected = (getattr(channel, f"tangent_{side}")[keys] for channel in (mixed, alone))
                assert got.tobytes() == expected.tobytes()
