"""Tests of ``player.animation.rotation_channel.RotationChannel`` against the rotation-channel spec.

Quaternions are (x, y, z, w). Oracles: quaternion helpers written here, scipy's ``Rotation``
and ``Slerp``, the glTF CUBICSPLINE formula, Shoemake's squad and finite differences of the
rotation on both sides of a key.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation, Slerp

from player import Clip, Sampler, Track
from player.animation.rotation_channel import UNIT_EPSILON, UNIT_LENGTH_TOLERANCE, RotationChannel, unit_keys
from player.errors import InvalidArgumentError
from player.maths import quaternion as quat

MODES = ("constant", "linear", "cycle", "cycle_offset", "bounce")
INTERPOLATIONS = ("step", "slerp", "squad", "cubic")

# ---------------------------------------------------------------------------- helpers


def qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of (..., 4) x, y, z, w quaternions."""
    ax, ay, az, aw = np.moveaxis(np.asarray(a, float), -1, 0)
    bx, by, bz, bw = np.moveaxis(np.asarray(b, float), -1, 0)
    return np.stack(
        [
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ],
        axis=-1,
    )


def qconj(q: np.ndarray) -> np.ndarray:
    return np.asarray(q, float) * np.array([-1.0, -1.0, -1.0, 1.0])


def qexp(v: np.ndarray) -> np.ndarray:
    """exp of the pure quaternion (v, 0), v (..., 3)."""
    v = np.asarray(v, float)
    angle = np.linalg.norm(v, axis=-1, keepdims=True)
    sinc = np.where(angle > 0, np.sin(angle) / np.where(angle > 0, angle, 1.0), 1.0)
    return np.concatenate([v * sinc, np.cos(angle)], axis=-1)


def qlog(q: np.ndarray) -> np.ndarray:
    """Vector part of log(q) for unit q: axis times the half angle, (..., 3)."""
    q = np.asarray(q, float)
    vec = q[..., :3]
    n = np.linalg.norm(vec, axis=-1, keepdims=True)
    half = np.arctan2(n, q[..., 3:])
    return np.where(n > 0, vec * half / np.where(n > 0, n, 1.0), 0.0)


def qpow(q: np.ndarray, s: float) -> np.ndarray:
    return qexp(qlog(q) * s)


def unit(q: np.ndarray) -> np.ndarray:
    q = np.asarray(q, float)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def random_quats(rng: np.random.Generator, count: int) -> np.ndarray:
    return unit(rng.normal(size=(count, 4)))


def random_times(rng: np.random.Generator, count: int, start: float = -0.5) -> np.ndarray:
    return start + np.concatenate([[0.0], np.cumsum(rng.uniform(0.25, 1.5, count - 1))])


def smooth_keys(rng: np.random.Generator, count: int, step: float = 0.9) -> np.ndarray:
    """Keys a moderate turn apart (each < ~100 degrees from the previous), random signs."""
    keys = [random_quats(rng, 1)[0]]
    for _ in range(count - 1):
        turn = qexp(rng.normal(size=3) * step / 2.0)
        keys.append(qmul(keys[-1], turn))
    signs = rng.choice([-1.0, 1.0], size=(count, 1))
    return np.array(keys) * signs


def rotation_error(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance between quaternions up to sign: min(|a - b|, |a + b|) per quaternion."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    return np.minimum(np.linalg.norm(a - b, axis=-1), np.linalg.norm(a + b, axis=-1))


def assert_same_rotation(a, b, atol: float = 1e-10) -> None:
    err = rotation_error(a, b)
    assert np.all(err <= atol), f"max quaternion distance (up to sign) {np.max(err):.3g} > {atol}"


def assert_exact_up_to_sign(a, b) -> None:
    a, b = np.asarray(a), np.asarray(b)
    same = np.all(a == b, axis=-1) | np.all(a == -b, axis=-1)
    worst = np.max(np.minimum(np.abs(a - b), np.abs(a + b)))
    assert np.all(same), f"keys {np.flatnonzero(~same)} not bit-exact up to sign (max diff {worst:.3g})"


def angle(a, b) -> np.ndarray:
    """Rotation angle in [0, pi] between unit quaternions."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    d, s = np.linalg.norm(a - b, axis=-1), np.linalg.norm(a + b, axis=-1)
    return 4.0 * np.arctan2(np.minimum(d, s), np.maximum(d, s))


def body_rates(channel: RotationChannel, t: float, h: float = 1e-4) -> tuple[np.ndarray, np.ndarray]:
    """Body-frame angular velocity (rad/s) just before and just after ``t`` (2nd-order one-sided)."""
    at = Rotation.from_quat(channel.evaluate(t))

    def rotvec(s: float) -> np.ndarray:
        return (at.inv() * Rotation.from_quat(channel.evaluate(t + s))).as_rotvec()

    after = (4.0 * rotvec(h) - rotvec(2 * h)) / (2 * h)
    before = -(4.0 * rotvec(-h) - rotvec(-2 * h)) / (2 * h)
    return before, after


def cubic_channel(rng: np.random.Generator, count: int = 5, **modes: str) -> RotationChannel:
    times = random_times(rng, count)
    return RotationChannel(
        times,
        smooth_keys(rng, count),
        interpolation="cubic",
        tangent_in=rng.normal(size=(count, 4)) * 0.5,
        tangent_out=rng.normal(size=(count, 4)) * 0.5,
        **modes,
    )


def make_channel(
    rng: np.random.Generator, interpolation: str, count: int = 5, **modes: str
) -> RotationChannel:
    if interpolation == "cubic":
        return cubic_channel(rng, count, **modes)
    return RotationChannel(
        random_times(rng, count), smooth_keys(rng, count), interpolation=interpolation, **modes
    )


def gltf_cubic(t: float, times, values, tangent_in, tangent_out) -> np.ndarray:
    """glTF CUBICSPLINE: p = (2s³-3s²+1)v_k + (s³-2s²+s)dt b_k + (-2s³+3s²)v_k+1 + (s³-s²)dt a_k+1."""
    k = int(np.searchsorted(times, t, side="right") - 1)
    k = min(k, len(times) - 2)
    dt = times[k + 1] - times[k]
    s = (t - times[k]) / dt
    p = (
        (2 * s**3 - 3 * s**2 + 1) * values[k]
        + (s**3 - 2 * s**2 + s) * dt * tangent_out[k]
        + (-2 * s**3 + 3 * s**2) * values[k + 1]
        + (s**3 - s**2) * dt * tangent_in[k + 1]
    )
    return unit(p)


# ---------------------------------------------------------------------------- unit output


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    count=st.integers(1, 6),
    interpolation=st.sampled_from(INTERPOLATIONS),
    pre=st.sampled_from(MODES),
    post=st.sampled_from(MODES),
)
def test_property_output_is_always_unit_length(seed, count, interpolation, pre, post):
    rng = np.random.default_rng(seed)
    times = random_times(rng, count)
    values = rng.normal(size=(count, 4)) * rng.uniform(0.1, 10.0, (count, 1))
    kwargs = {}
    if interpolation == "cubic":  # keys as given, so near unit length
        values = unit(values) * rng.uniform(1 - UNIT_LENGTH_TOLERANCE, 1 + UNIT_LENGTH_TOLERANCE, (count, 1))
        kwargs = {"tangent_in": rng.normal(size=(count, 4)), "tangent_out": rng.normal(size=(count, 4))}
    channel = RotationChannel(times, values, interpolation=interpolation, pre=pre, post=post, **kwargs)
    span = max(channel.end - channel.start, 1.0)
    t = rng.uniform(channel.start - 3 * span, channel.end + 3 * span, 64)
    t = np.concatenate([t, channel.times])
    out = channel.evaluate(t)
    assert out.shape == (len(t), 4)
    assert np.all(np.isfinite(out))
    np.testing.assert_allclose(np.linalg.norm(out, axis=-1), 1.0, atol=1e-12)


def test_output_shapes():
    channel = RotationChannel([0.0, 1.0], [[0, 0, 0, 1], [0, 0, 1, 0]])
    assert channel.evaluate(0.5).shape == (4,)
    assert channel.evaluate([0.5]).shape == (1, 4)
    assert channel.evaluate(np.zeros((2, 3))).shape == (2, 3, 4)
    assert channel.interpolation == "slerp"  # default
    assert channel.pre == "constant" and channel.post == "constant"


# ---------------------------------------------------------------------------- keys exact

EXACT_UNIT_KEYS = np.array(
    [
        [0.0, 0.0, 0.0, 1.0],
        [0.5, 0.5, 0.5, 0.5],
        [0.0, 0.0, 1.0, 0.0],
        [-0.5, 0.5, -0.5, 0.5],
        [1.0, 0.0, 0.0, 0.0],
        [0.0, -1.0, 0.0, 0.0],
    ]
)


@pytest.mark.parametrize(("interpolation", "mode"), list(itertools.product(INTERPOLATIONS, MODES)))
def test_keys_are_returned_exactly_up_to_sign_every_mode(interpolation, mode):
    times = np.array([-1.0, 0.25, 0.5, 2.0, 2.75, 4.0])
    kwargs = {}
    if interpolation == "cubic":
        rng = np.random.default_rng(1)
        kwargs = {"tangent_in": rng.normal(size=(6, 4)), "tangent_out": rng.normal(size=(6, 4))}
    channel = RotationChannel(
        times, EXACT_UNIT_KEYS, interpolation=interpolation, pre=mode, post=mode, **kwargs
    )
    assert_exact_up_to_sign(channel.evaluate(times), EXACT_UNIT_KEYS)
    for k, t in enumerate(times):
        assert_exact_up_to_sign(channel.evaluate(t), EXACT_UNIT_KEYS[k])
    assert_exact_up_to_sign(channel.evaluate(channel.end), EXACT_UNIT_KEYS[-1])


@pytest.mark.parametrize("interpolation", INTERPOLATIONS)
def test_keys_are_returned_exactly_up_to_sign_random_keys(interpolation):
    # spec: "values on keys exact up to sign (q or -q)": unit keys (normalized here, as a
    # user or a file gives them) come back bit for bit, whatever the rounding of their norm
    rng = np.random.default_rng(2)
    for _ in range(4):
        times = random_times(rng, 8)
        keys = random_quats(rng, 8)
        kwargs = {}
        if interpolation == "cubic":
            kwargs = {"tangent_in": rng.normal(size=(8, 4)), "tangent_out": rng.normal(size=(8, 4))}
        channel = RotationChannel(
            times, keys, interpolation=interpolation, pre="cycle", post="bounce", **kwargs
        )
        assert_exact_up_to_sign(channel.evaluate(times), keys)


@pytest.mark.parametrize("interpolation", INTERPOLATIONS)
def test_keys_match_normalized_input_up_to_sign(interpolation):
    """Keys of any length are normalized; cubic keys, which the spline runs over as given (as
    glTF's formula does), must be unit to within the glTF validator's tolerance."""
    rng = np.random.default_rng(3)
    channel = make_channel(rng, interpolation, count=6)
    lengths = np.array([[2.0], [0.5], [3.0], [1.0], [7.0], [0.25]])
    if interpolation == "cubic":
        kwargs = {"tangent_in": channel.tangent_in, "tangent_out": channel.tangent_out}
        with pytest.raises(
            InvalidArgumentError, match="key 0: a cubic rotation key must be a unit"
        ) as caught:
            RotationChannel(channel.times, channel.values * lengths, interpolation="cubic", **kwargs)
        assert (caught.value.field, caught.value.key) == ("value", 0)
        lengths = 1.0 + UNIT_LENGTH_TOLERANCE * np.array([[0.9], [-0.9], [0.5], [0.0], [-0.2], [0.7]])
    else:
        kwargs = {}
    values = channel.values * lengths
    scaled = RotationChannel(channel.times, values, interpolation=interpolation, **kwargs)
    assert_same_rotation(scaled.evaluate(scaled.times), unit(values), atol=1e-15)


def test_a_cubic_spline_runs_over_its_keys_as_given() -> None:
    """glTF's CUBICSPLINE normalizes after the Hermite over the stored keys: normalizing the
    keys first (as player did) turned a 90° span 0.36° off at its middle, for keys as far off
    unit length as the validator allows."""
    half = np.radians(90.0) / 2.0
    keys = np.array([[0, 0, 0, 1.0076], [0, 0, np.sin(half) * 0.9924, np.cos(half) * 0.9924]])
    zero = np.zeros((2, 4))
    channel = RotationChannel([0.0, 1.0], keys, interpolation="cubic", tangent_in=zero, tangent_out=zero)
    np.testing.assert_array_equal(channel.values, keys)
    spec = 0.5 * keys[0] + 0.5 * keys[1]  # h00 = h01 = 1/2 at u = 1/2, zero tangents
    np.testing.assert_allclose(channel.evaluate(0.5), spec / np.linalg.norm(spec), atol=1e-15)
    assert_same_rotation(channel.evaluate(channel.times), unit(keys), atol=1e-15)


# ---------------------------------------------------------------------------- slerp


@pytest.mark.parametrize("seed", range(5))
def test_slerp_matches_scipy_slerp_up_to_sign(seed):
    rng = np.random.default_rng(10 + seed)
    times = random_times(rng, 7)
    keys = random_quats(rng, 7)  # arbitrary keys, random hemispheres
    channel = RotationChannel(times, keys)
    reference = Slerp(times, Rotation.from_quat(keys))
    t = np.concatenate([rng.uniform(times[0], times[-1], 200), times])
    assert_same_rotation(channel.evaluate(t), reference(t).as_quat(), atol=1e-10)


def test_slerp_takes_the_shortest_path_with_sign_flipped_keys():
    q0 = np.array([0.0, 0.0, 0.0, 1.0])
    q1 = np.array([0.0, 0.0, np.sin(np.pi / 3), np.cos(np.pi / 3)])  # 120 degrees about z
    plain = RotationChannel([0.0, 1.0], [q0, q1])
    flipped = RotationChannel([0.0, 1.0], [q0, -q1])
    t = np.linspace(0.0, 1.0, 21)
    assert_same_rotation(flipped.evaluate(t), plain.evaluate(t), atol=1e-14)
    # halfway is 60 degrees about +z (the long way would be 120 degrees about -z)
    mid = np.array([0.0, 0.0, np.sin(np.pi / 6), np.cos(np.pi / 6)])
    assert_same_rotation(flipped.evaluate(0.5), mid, atol=1e-14)
    # each step turns 120/20 degrees, never more
    np.testing.assert_allclose(
        angle(flipped.evaluate(t[:-1]), flipped.evaluate(t[1:])), np.radians(6.0), atol=1e-12
    )


def test_slerp_shortest_path_in_every_span_of_a_flipped_sequence():
    rng = np.random.default_rng(20)
    keys = smooth_keys(rng, 6, step=1.4)
    flips = np.array([1, -1, -1, 1, -1, 1])[:, None]
    times = random_times(rng, 6)
    a = RotationChannel(times, keys)
    b = RotationChannel(times, keys * flips)
    t = np.linspace(times[0], times[-1], 301)
    assert_same_rotation(a.evaluate(t), b.evaluate(t), atol=1e-12)
    for k in range(5):
        mid = a.evaluate(0.5 * (times[k] + times[k + 1]))
        assert angle(mid, keys[k]) == pytest.approx(angle(keys[k], keys[k + 1]) / 2, abs=1e-10)


@pytest.mark.parametrize("seed", range(3))
def test_slerp_has_constant_angular_velocity_in_a_span(seed):
    rng = np.random.default_rng(30 + seed)
    times = random_times(rng, 4)
    keys = random_quats(rng, 4)
    channel = RotationChannel(times, keys)
    for k in range(3):
        t0, t1 = times[k], times[k + 1]
        total = angle(keys[k], keys[k + 1])
        s = np.linspace(0.0, 1.0, 11)
        np.testing.assert_allclose(
            angle(channel.evaluate(t0), channel.evaluate(t0 + s * (t1 - t0))), s * total, atol=1e-9
        )
        # same body-frame angular velocity vector everywhere inside the span
        rates = [body_rates(channel, t0 + u * (t1 - t0))[1] for u in (0.1, 0.5, 0.9)]
        expected = Rotation.from_quat(keys[k]).inv() * Rotation.from_quat(keys[k + 1])
        for rate in rates:
            np.testing.assert_allclose(rate, expected.as_rotvec() / (t1 - t0), atol=1e-6)


# ---------------------------------------------------------------------------- squad


@pytest.mark.parametrize("seed", range(4))
def test_squad_is_c1_across_keys_with_uneven_spacing(seed):
    rng = np.random.default_rng(40 + seed)
    times = np.array([0.0, 0.3, 2.0, 2.4, 4.0, 4.2])
    channel = RotationChannel(times, smooth_keys(rng, 6), interpolation="squad")
    for t in times[1:-1]:
        before, after = body_rates(channel, t)
        np.testing.assert_allclose(before, after, atol=1e-5 * (1 + np.linalg.norm(after)))


def test_squad_passes_through_keys_and_stays_between():
    rng = np.random.default_rng(50)
    times = random_times(rng, 6)
    keys = smooth_keys(rng, 6)
    channel = RotationChannel(times, keys, interpolation="squad")
    assert_same_rotation(channel.evaluate(times), keys, atol=1e-15)
    # continuous: near a key the value is near the key
    assert_same_rotation(channel.evaluate(times[2] - 1e-9), keys[2], atol=1e-7)
    assert_same_rotation(channel.evaluate(times[2] + 1e-9), keys[2], atol=1e-7)
    # it is not slerp (velocity varies inside spans)
    slerp = RotationChannel(times, keys)
    mids = 0.5 * (times[1:-2] + times[2:-1])
    assert np.max(rotation_error(channel.evaluate(mids), slerp.evaluate(mids))) > 1e-4


def shoemake_squad(times, keys, t):
    """Shoemake's squad with uniform-spacing control points s_i (written from the formula)."""
    keys = np.array(keys, float)
    for i in range(1, len(keys)):  # hemisphere-align
        if np.dot(keys[i], keys[i - 1]) < 0:
            keys[i] = -keys[i]

    def control(i):
        if i == 0 or i == len(keys) - 1:
            return keys[i]
        inv = qconj(keys[i])
        tangent = qlog(qmul(inv, keys[i + 1])) + qlog(qmul(inv, keys[i - 1]))
        return qmul(keys[i], qexp(-tangent / 4.0))

    def slerp(a, b, u):
        return qmul(a, qpow(qmul(qconj(a), b), u))

    k = min(int(np.searchsorted(times, t, side="right") - 1), len(times) - 2)
    u = (t - times[k]) / (times[k + 1] - times[k])
    outer = slerp(keys[k], keys[k + 1], u)
    inner = slerp(control(k), control(k + 1), u)
    return slerp(outer, inner, 2 * u * (1 - u))


def test_squad_with_even_spacing_is_shoemakes_squad():
    rng = np.random.default_rng(60)
    times = np.arange(6) * 0.5
    keys = smooth_keys(rng, 6)
    channel = RotationChannel(times, keys, interpolation="squad")
    t = rng.uniform(times[0], times[-1], 60)
    expected = np.array([shoemake_squad(times, keys, ti) for ti in t])
    assert_same_rotation(channel.evaluate(t), expected, atol=1e-10)


def test_uniform_shoemake_squad_is_not_c1_on_uneven_keys():
    # sanity check that the C1 test above can fail: the uniform formula breaks on uneven keys
    rng = np.random.default_rng(40)
    times = np.array([0.0, 0.3, 2.0, 2.4, 4.0, 4.2])
    keys = smooth_keys(rng, 6)

    class Naive:
        def evaluate(self, t):
            return shoemake_squad(times, keys, float(t))

    before, after = body_rates(Naive(), times[2])
    assert np.linalg.norm(before - after) > 1e-2


# ---------------------------------------------------------------------------- cubic (glTF)


@pytest.mark.parametrize("seed", range(4))
def test_cubic_matches_gltf_cubicspline_formula(seed):
    rng = np.random.default_rng(70 + seed)
    times = random_times(rng, 6)
    values = random_quats(rng, 6)
    tangent_in = rng.normal(size=(6, 4))
    tangent_out = rng.normal(size=(6, 4))
    channel = RotationChannel(
        times, values, interpolation="cubic", tangent_in=tangent_in, tangent_out=tangent_out
    )
    t = np.concatenate([rng.uniform(times[0], times[-1], 100), times])
    expected = np.array([gltf_cubic(ti, times, values, tangent_in, tangent_out) for ti in t])
    np.testing.assert_allclose(channel.evaluate(t), expected, atol=1e-12)
    np.testing.assert_array_equal(channel.tangent_in, tangent_in)
    np.testing.assert_array_equal(channel.tangent_out, tangent_out)


def test_cubic_tangents_are_scaled_by_span_duration():
    # same keys and tangents, one span twice as long: the curve differs unless scaled
    values = np.array([[0.0, 0.0, 0.0, 1.0], [0.0, 0.0, 0.6, 0.8]])
    tangent = np.array([[0.3, 0.0, 0.0, 0.0], [0.0, 0.2, 0.0, 0.0]])
    for duration in (0.5, 1.0, 3.0):
        channel = RotationChannel(
            [0.0, duration], values, interpolation="cubic", tangent_in=tangent, tangent_out=tangent
        )
        u = np.linspace(0.0, 1.0, 9)
        expected = np.array([gltf_cubic(x * duration, [0.0, duration], values, tangent, tangent) for x in u])
        np.testing.assert_allclose(channel.evaluate(u * duration), expected, atol=1e-13)


def test_cubic_is_not_sign_aligned():
    # glTF cubic interpolates components as given: flipping a key changes the curve
    values = np.array([[0.0, 0.0, 0.0, 1.0], [0.0, 0.0, 0.6, 0.8]])
    zero = np.zeros((2, 4))
    channel = RotationChannel([0.0, 1.0], values, interpolation="cubic", tangent_in=zero, tangent_out=zero)
    flipped_values = values * np.array([[1.0], [-1.0]])
    flipped = RotationChannel(
        [0.0, 1.0], flipped_values, interpolation="cubic", tangent_in=zero, tangent_out=zero
    )
    expected = gltf_cubic(0.25, [0.0, 1.0], flipped_values, zero, zero)
    np.testing.assert_allclose(flipped.evaluate(0.25), expected, atol=1e-14)
    assert rotation_error(flipped.evaluate(0.25), channel.evaluate(0.25)) > 1e-3


# ---------------------------------------------------------------------------- step


def test_step_holds_the_previous_key():
    rng = np.random.default_rng(80)
    times = np.array([0.0, 0.5, 2.0, 3.0])
    keys = random_quats(rng, 4)
    channel = RotationChannel(times, keys, interpolation="step")
    t = np.linspace(0.0, 3.0, 121)
    expected = keys[np.searchsorted(times, t, side="right") - 1]
    assert_same_rotation(channel.evaluate(t), expected, atol=1e-15)
    assert_same_rotation(channel.evaluate(3.0), keys[-1], atol=0)
    assert_same_rotation(channel.evaluate(1.9999), keys[1], atol=1e-15)


def test_step_linear_extrapolation_is_constant():
    keys = EXACT_UNIT_KEYS[:3]
    channel = RotationChannel([0.0, 1.0, 2.0], keys, interpolation="step", pre="linear", post="linear")
    assert_same_rotation(channel.evaluate([-5.0, -0.1]), keys[[0, 0]], atol=0)
    assert_same_rotation(channel.evaluate([2.1, 50.0]), keys[[2, 2]], atol=0)


# ---------------------------------------------------------------------------- extrapolation


@pytest.mark.parametrize("interpolation", INTERPOLATIONS)
def test_constant_extrapolation_holds_end_keys(interpolation):
    rng = np.random.default_rng(90)
    channel = make_channel(rng, interpolation)
    keys = channel.values
    assert_same_rotation(
        channel.evaluate(channel.start - np.array([1e-9, 1.0, 100.0])), keys[[0, 0, 0]], atol=1e-15
    )
    assert_same_rotation(
        channel.evaluate(channel.end + np.array([1e-9, 1.0, 100.0])), keys[[-1, -1, -1]], atol=1e-15
    )


@pytest.mark.parametrize("interpolation", INTERPOLATIONS)
@pytest.mark.parametrize("side", ["pre", "post"])
def test_cycle_repeats_with_the_key_period(interpolation, side):
    rng = np.random.default_rng(100)
    channel = make_channel(rng, interpolation, **{side: "cycle"})
    period = channel.end - channel.start
    t = rng.uniform(channel.start, channel.end, 40)
    for n in [-1, -2, -5] if side == "pre" else [1, 2, 5]:
        assert_same_rotation(channel.evaluate(t + n * period), channel.evaluate(t), atol=1e-9)
    other = channel.end + 1.0 if side == "pre" else channel.start - 1.0
    assert_same_rotation(channel.evaluate(other), channel.values[-1 if side == "pre" else 0], atol=1e-15)


@pytest.mark.parametrize("interpolation", INTERPOLATIONS)
@pytest.mark.parametrize("side", ["pre", "post"])
def test_cycle_offset_composes_the_delta_on_the_left(interpolation, side):
    rng = np.random.default_rng(110)
    channel = make_channel(rng, interpolation, **{side: "cycle_offset"})
    period = channel.end - channel.start
    q_first, q_last = unit(channel.values[0]), unit(channel.values[-1])
    delta = qmul(q_last, qconj(q_first))
    t = rng.uniform(channel.start, channel.end, 40)
    base = channel.evaluate(t)
    for n in [-1, -2, -3] if side == "pre" else [1, 2, 4]:
        power = np.array([0.0, 0.0, 0.0, 1.0])
        for _ in range(abs(n)):
            power = qmul(power, delta if n > 0 else qconj(delta))
        expected = qmul(power, base)
        assert_same_rotation(channel.evaluate(t + n * period), expected, atol=1e-9)
    if interpolation == "step":
        return  # step jumps at every key, the seams included
    # continuous at the seams, several cycles away
    cycles = [-2, -1, 0] if side == "pre" else [1, 2, 3]
    seams = channel.start + period * np.array(cycles)
    assert_same_rotation(channel.evaluate(seams - 1e-9), channel.evaluate(seams + 1e-9), atol=1e-6)


def test_cycle_offset_hand_example_keeps_turning():
    # 0 -> 90 degrees about z over [0, 1]: cycle_offset turns 90 degrees more each second
    half = np.pi / 4
    keys = np.array([[0.0, 0.0, 0.0, 1.0], [0.0, 0.0, np.sin(half), np.cos(half)]])
    channel = RotationChannel([0.0, 1.0], keys, pre="cycle_offset", post="cycle_offset")
    t = np.array([-2.5, -1.0, -0.25, 1.5, 2.0, 3.75])
    expected = Rotation.from_rotvec(np.outer(t * np.pi / 2, [0.0, 0.0, 1.0])).as_quat()
    assert_same_rotation(channel.evaluate(t), expected, atol=1e-12)


@pytest.mark.parametrize("interpolation", INTERPOLATIONS)
def test_bounce_ping_pongs(interpolation):
    rng = np.random.default_rng(120)
    channel = make_channel(rng, interpolation, pre="bounce", post="bounce")
    period = channel.end - channel.start
    x = np.linspace(0.0, period, 53)
    assert_same_rotation(channel.evaluate(channel.end + x), channel.evaluate(channel.end - x), atol=1e-10)
    assert_same_rotation(channel.evaluate(channel.start - x), channel.evaluate(channel.start + x), atol=1e-10)
    t = np.linspace(channel.start, channel.end, 31)
    assert_same_rotation(channel.evaluate(t + 4 * period), channel.evaluate(t), atol=1e-9)
    assert_same_rotation(channel.evaluate(t - 2 * period), channel.evaluate(t), atol=1e-9)
    assert_same_rotation(channel.evaluate(channel.end + period), channel.values[0], atol=1e-12)


@pytest.mark.parametrize("interpolation", ["slerp", "squad"])
def test_linear_extrapolation_continues_end_span_angular_velocity(interpolation):
    rng = np.random.default_rng(130)
    times = random_times(rng, 5)
    keys = smooth_keys(rng, 5)
    channel = RotationChannel(times, keys, interpolation=interpolation, pre="linear", post="linear")
    r = Rotation.from_quat(keys)
    rate_post = (r[3].inv() * r[4]).as_rotvec() / (times[4] - times[3])
    rate_pre = (r[0].inv() * r[1]).as_rotvec() / (times[1] - times[0])
    x = np.array([0.1, 1.0, 3.7])
    expected_post = (r[4] * Rotation.from_rotvec(np.outer(x, rate_post))).as_quat()
    expected_pre = (r[0] * Rotation.from_rotvec(np.outer(-x, rate_pre))).as_quat()
    assert_same_rotation(channel.evaluate(times[-1] + x), expected_post, atol=1e-10)
    assert_same_rotation(channel.evaluate(times[0] - x), expected_pre, atol=1e-10)
    for t in (times[0], times[-1]):
        before, after = body_rates(channel, t)
        np.testing.assert_allclose(before, after, atol=1e-5)


def test_slerp_linear_extrapolation_is_the_continued_slerp():
    q0 = np.array([0.0, 0.0, 0.0, 1.0])
    q1 = Rotation.from_rotvec([0.0, 0.5, 0.0]).as_quat()
    channel = RotationChannel([1.0, 2.0], [q0, q1], pre="linear", post="linear")
    t = np.array([-3.0, 0.0, 0.5, 2.5, 4.0])
    expected = Rotation.from_rotvec(np.outer(t - 1.0, [0.0, 0.5, 0.0])).as_quat()
    assert_same_rotation(channel.evaluate(t), expected, atol=1e-13)


@pytest.mark.parametrize("side", ["pre", "post"])
def test_cubic_linear_extrapolation_follows_the_unused_end_tangents(side):
    # spec: as vector channels (Maya, Blender), linear extrapolation follows the tangent no span
    # uses: the first key's in tangent, the last key's out tangent. The oracle is the same
    # channel with the span's tangent there set to it, whose curve leaves the key at that rate.
    rng = np.random.default_rng(140)
    channel = cubic_channel(rng, 5, **{side: "linear"})
    tangent_in, tangent_out = channel.tangent_in.copy(), channel.tangent_out.copy()
    if side == "pre":
        tangent_out[0] = tangent_in[0]
    else:
        tangent_in[-1] = tangent_out[-1]
    oracle = RotationChannel(
        channel.times, channel.values, interpolation="cubic", tangent_in=tangent_in, tangent_out=tangent_out
    )
    if side == "pre":
        extrapolated, expected = body_rates(channel, channel.start)[0], body_rates(oracle, channel.start)[1]
    else:
        extrapolated, expected = body_rates(channel, channel.end)[1], body_rates(oracle, channel.end)[0]
    np.testing.assert_allclose(extrapolated, expected, atol=1e-5)
    assert np.linalg.norm(extrapolated) > 0.1


@pytest.mark.parametrize("side", ["pre", "post"])
def test_cubic_linear_extrapolation_of_smooth_end_keys_is_c1(side):
    rng = np.random.default_rng(141)
    tangents = rng.normal(size=(5, 4)) * 0.5
    channel = RotationChannel(
        random_times(rng, 5),
        smooth_keys(rng, 5),
        interpolation="cubic",
        tangent_in=tangents,
        tangent_out=tangents,
        **{side: "linear"},
    )
    before, after = body_rates(channel, channel.start if side == "pre" else channel.end)
    np.testing.assert_allclose(before, after, atol=1e-5)


# ---------------------------------------------------------------------------- validation


def test_zero_length_quaternion_key_raises():
    with pytest.raises(InvalidArgumentError):
        RotationChannel([0.0, 1.0], [[0, 0, 0, 1], [0, 0, 0, 0]])
    channel = RotationChannel([0.0, 1.0], [[0, 0, 0, 1], [0, 0, 1, 0]])
    with pytest.raises(InvalidArgumentError):
        channel.insert_key(0.5, [0.0, 0.0, 0.0, 0.0])
    with pytest.raises(InvalidArgumentError):
        channel.set_value(1, [0.0, 0.0, 0.0, 0.0])
    assert channel.key_count == 2
    assert_same_rotation(channel.evaluate(1.0), [0, 0, 1, 0], atol=0)


@pytest.mark.parametrize("interpolation", ["step", "slerp", "squad"])
@pytest.mark.parametrize("side", ["tangent_in", "tangent_out"])
def test_tangents_for_non_cubic_raise(interpolation, side):
    with pytest.raises(InvalidArgumentError):
        RotationChannel(
            [0.0, 1.0], EXACT_UNIT_KEYS[:2], interpolation=interpolation, **{side: np.zeros((2, 4))}
        )


@pytest.mark.parametrize(
    ("times", "values", "kwargs"),
    [
        ([0.0, 1.0], [[0, 0, 0, 1], [0, 0, 1]], {}),
        ([0.0, 1.0], [[0, 0, 1], [0, 1, 0]], {}),
        ([0.0, 1.0], [[0, 0, 0, 1]], {}),
        ([0.0, 1.0], [0, 0, 0, 1], {}),
        ([0.0, 1.0], [[0, 0, 0, 1], [0, 0, np.nan, 1]], {}),
        ([0.0, 1.0], [[0, 0, 0, 1], [0, np.inf, 0, 1]], {}),
        ([0.0, np.nan], [[0, 0, 0, 1], [0, 0, 1, 0]], {}),
        ([1.0, 0.0], [[0, 0, 0, 1], [0, 0, 1, 0]], {}),
        ([1.0, 1.0], [[0, 0, 0, 1], [0, 0, 1, 0]], {}),
        ([0.0, 1.0], [[0, 0, 0, 1], [0, 0, 1, 0]], {"interpolation": "nlerp"}),
        ([0.0, 1.0], [[0, 0, 0, 1], [0, 0, 1, 0]], {"pre": "wrap"}),
        ([0.0, 1.0], [[0, 0, 0, 1], [0, 0, 1, 0]], {"post": "Cycle"}),
        (
            [0.0, 1.0],
            [[0, 0, 0, 1], [0, 0, 1, 0]],
            {"interpolation": "cubic", "tangent_in": np.zeros((2, 3)), "tangent_out": np.zeros((2, 4))},
        ),
        (
            [0.0, 1.0],
            [[0, 0, 0, 1], [0, 0, 1, 0]],
            {"interpolation": "cubic", "tangent_in": np.zeros((3, 4)), "tangent_out": np.zeros((2, 4))},
        ),
        (
            [0.0, 1.0],
            [[0, 0, 0, 1], [0, 0, 1, 0]],
            {
                "interpolation": "cubic",
                "tangent_in": np.zeros((2, 4)),
                "tangent_out": np.full((2, 4), np.nan),
            },
        ),
    ],
)
def test_invalid_input_raises(times, values, kwargs):
    with pytest.raises(InvalidArgumentError):
        RotationChannel(times, values, **kwargs)


def test_unknown_mode_in_setter_raises():
    channel = RotationChannel([0.0, 1.0], EXACT_UNIT_KEYS[:2])
    with pytest.raises(InvalidArgumentError):
        channel.pre = "mirror"
    with pytest.raises(InvalidArgumentError):
        channel.post = "x"


# ---------------------------------------------------------------------------- editing


def assert_same_as_fresh(channel: RotationChannel, times, values, **kwargs) -> None:
    fresh = RotationChannel(times, values, **kwargs)
    np.testing.assert_array_equal(channel.times, fresh.times)
    np.testing.assert_array_equal(channel.values, fresh.values)
    t = np.linspace(fresh.start - 2.0, fresh.end + 2.0, 151)
    np.testing.assert_array_equal(channel.evaluate(t), fresh.evaluate(t))


MODES_KW = {"pre": "cycle_offset", "post": "linear"}


@pytest.mark.parametrize("interpolation", ["step", "slerp", "squad"])
@pytest.mark.parametrize("when", [-1.0, 0.4, 1.9, 10.0])
def test_insert_key_matches_fresh_channel(interpolation, when):
    rng = np.random.default_rng(150)
    times = np.array([0.0, 0.5, 1.5, 2.5])
    keys = smooth_keys(rng, 4)
    channel = RotationChannel(times, keys, interpolation=interpolation, **MODES_KW)
    revision = channel.revision
    new = random_quats(rng, 1)[0]
    index = channel.insert_key(when, new)
    assert channel.revision > revision
    assert index == int(np.searchsorted(times, when))
    assert_same_as_fresh(
        channel,
        np.insert(times, index, when),
        np.insert(keys, index, new, axis=0),
        interpolation=interpolation,
        **MODES_KW,
    )
    assert_same_rotation(channel.evaluate(when), new, atol=1e-15)
    with pytest.raises(InvalidArgumentError):
        channel.insert_key(when, new)  # a key already exists there


def test_cubic_insert_remove_move_set_match_fresh_channel():
    rng = np.random.default_rng(160)
    channel = cubic_channel(rng, 4, **MODES_KW)
    times, values = channel.times.copy(), channel.values.copy()
    t_in, t_out = channel.tangent_in.copy(), channel.tangent_out.copy()
    with pytest.raises(InvalidArgumentError):
        channel.insert_key(0.1, [0.0, 0.0, 0.0, 1.0])  # cubic keys need tangents
    new, a, b = random_quats(rng, 1)[0], rng.normal(size=4), rng.normal(size=4)
    index = channel.insert_key(times[1] + 0.1, new, tangent_in=a, tangent_out=b)
    assert index == 2
    times = np.insert(times, 2, times[1] + 0.1)
    values, t_in, t_out = (np.insert(x, 2, y, axis=0) for x, y in ((values, new), (t_in, a), (t_out, b)))
    cubic = {"interpolation": "cubic", **MODES_KW}
    assert_same_as_fresh(channel, times, values, tangent_in=t_in, tangent_out=t_out, **cubic)
    channel.remove_key(0)
    times, values, t_in, t_out = times[1:], values[1:], t_in[1:], t_out[1:]
    assert_same_as_fresh(channel, times, values, tangent_in=t_in, tangent_out=t_out, **cubic)
    channel.move_key(1, times[1] - 0.05)
    times = times.copy()
    times[1] -= 0.05
    assert_same_as_fresh(channel, times, values, tangent_in=t_in, tangent_out=t_out, **cubic)
    channel.set_value(2, [0.0, 1.0, 0.0, 0.0])
    values = values.copy()
    values[2] = [0.0, 1.0, 0.0, 0.0]
    assert_same_as_fresh(channel, times, values, tangent_in=t_in, tangent_out=t_out, **cubic)


@pytest.mark.parametrize("interpolation", ["slerp", "squad"])
def test_remove_move_set_value_match_fresh_channel(interpolation):
    rng = np.random.default_rng(170)
    times = np.array([0.0, 0.5, 1.5, 2.5, 3.0])
    keys = smooth_keys(rng, 5)
    kwargs = {"interpolation": interpolation, **MODES_KW}
    channel = RotationChannel(times, keys, **kwargs)
    revision = channel.revision
    channel.remove_key(2)
    times, keys = np.delete(times, 2), np.delete(keys, 2, axis=0)
    assert_same_as_fresh(channel, times, keys, **kwargs)
    channel.move_key(-1, 5.0)
    times[-1] = 5.0
    assert_same_as_fresh(channel, times, keys, **kwargs)
    new = random_quats(rng, 1)[0]
    channel.set_value(1, new)
    keys[1] = new
    assert_same_as_fresh(channel, times, keys, **kwargs)
    assert_same_rotation(channel.evaluate(times[1]), new, atol=1e-15)
    assert channel.revision == revision + 3
    channel.post = "bounce"
    assert_same_as_fresh(channel, times, keys, interpolation=interpolation, pre="cycle_offset", post="bounce")
    with pytest.raises(InvalidArgumentError):
        channel.move_key(1, times[2])
    with pytest.raises(InvalidArgumentError):
        channel.move_key(1, times[0] - 0.1)
    with pytest.raises(InvalidArgumentError):
        channel.set_value(0, [0.0, 0.0, 1.0])
    for _ in range(3):
        channel.remove_key(0)
    with pytest.raises(InvalidArgumentError):
        channel.remove_key(0)


@pytest.mark.parametrize("interpolation", INTERPOLATIONS)
def test_one_key_channel_is_constant(interpolation):
    kwargs = {}
    length = 2.0
    if interpolation == "cubic":
        kwargs = {"tangent_in": np.ones((1, 4)), "tangent_out": np.ones((1, 4))}
        length = 1.005  # cubic keys are used as given: near unit length
    for mode in MODES:
        channel = RotationChannel(
            [1.0], [[0.0, 0.0, 0.0, length]], interpolation=interpolation, pre=mode, post=mode, **kwargs
        )
        out = channel.evaluate([-10.0, 0.5, 1.0, 1.5, 20.0])
        np.testing.assert_array_equal(out, np.tile([0.0, 0.0, 0.0, 1.0], (5, 1)))


@pytest.mark.parametrize(
    "make",
    [
        lambda: RotationChannel([0.0, 1e-310, 1.0], [[0, 0, 0, 1]] * 3),  # 1/dt overflows
        lambda: RotationChannel(
            [0.0, 1.0],
            [[0, 0, 0, 1]] * 2,
            interpolation="cubic",
            tangent_in=np.zeros((2, 4)),
            tangent_out=[[1e308, 1e308, 0, 0], [0, 0, 0, 0]],  # the coefficients overflow
        ),
    ],
)
def test_keys_whose_arithmetic_overflows_are_refused(make) -> None:
    """As vector channels are, rather than sampling NaN quaternions later; keys too close
    together are named as such (key 1, field time)."""
    with pytest.raises(InvalidArgumentError, match=r"curve arithmetic overflows|1e-310 apart") as caught:
        make()
    assert (caught.value.field, caught.value.key) in (("value", None), ("time", 1))


def test_an_edit_that_would_overflow_is_undone() -> None:
    channel = RotationChannel([0.0, 1.0, 2.0], [[0, 0, 0, 1], [0, 0, 0.6, 0.8], [0, 0, 1, 0]])
    before = channel.evaluate(np.linspace(0, 2, 9))
    with pytest.raises(InvalidArgumentError, match="overflows"):
        channel.move_key(1, 1e-310)
    np.testing.assert_array_equal(channel.times, [0.0, 1.0, 2.0])
    np.testing.assert_array_equal(channel.evaluate(np.linspace(0, 2, 9)), before)


def test_given_end_velocities_drive_linear_extrapolation() -> None:
    """``velocity_pre``/``velocity_post`` (radians per second in the end key's frame) replace the
    end spans' angular velocities for ``linear`` extrapolation only, and take part in equality."""
    rotations = Rotation.from_rotvec([[0.4, 0.0, 0.0], [0.0, 1.1, 0.0]])
    keys = rotations.as_quat()
    plain = RotationChannel([0.0, 2.0], keys, pre="linear", post="linear")
    omega_pre, omega_post = np.array([0.0, 0.0, 3.0]), np.array([1.0, -2.0, 0.5])
    given = RotationChannel(
        [0.0, 2.0], keys, pre="linear", post="linear", velocity_pre=omega_pre, velocity_post=omega_post
    )
    inside = np.linspace(0.0, 2.0, 9)
    np.testing.assert_array_equal(given.evaluate(inside), plain.evaluate(inside))
    for t, key, omega, end in ((-1.5, 0, omega_pre, 0.0), (3.25, 1, omega_post, 2.0)):
        expected = rotations[key] * Rotation.from_rotvec(omega * (t - end))  # turning in the key's frame
        assert_same_rotation(given.evaluate(t), expected.as_quat(), atol=1e-12)
    np.testing.assert_allclose(given.end_velocities[1], omega_post, atol=0.0)
    span = (rotations[0].inv() * rotations[1]).as_rotvec() / 2.0  # the last span's, by default
    np.testing.assert_allclose(plain.end_velocities[1], span, atol=1e-12)
    assert given != plain and plain.velocity_post is None
    plain.velocity_pre, plain.velocity_post = omega_pre, omega_post
    assert given == plain and np.array_equal(plain.velocity_post, omega_post)
    held = RotationChannel([0.0, 2.0], keys, velocity_post=omega_post)  # constant: the key is held
    np.testing.assert_array_equal(held.evaluate([5.0, 50.0]), np.tile(held.evaluate(2.0), (2, 1)))
    for bad, match in (([1.0, 2.0], "3 numbers"), ([0.0, np.nan, 0.0], "finite"), ("fast", "not text")):
        with pytest.raises(InvalidArgumentError, match=match) as caught:
            RotationChannel([0.0, 2.0], keys, velocity_post=bad)
        assert caught.value.field == "velocity_post"


@pytest.mark.parametrize(("side", "key"), [("tangent_out", 0), ("tangent_in", 2)])
def test_cubic_tangents_too_large_to_normalize_are_refused(side: str, key: int) -> None:
    """Finite tangents of 1e200 made a cubic whose squared length overflows: it evaluated to
    [0, 0, 0, 0]. They are refused naming the tangent; 1e140 still evaluates to unit length."""
    tangents = {"tangent_in": np.zeros((3, 4)), "tangent_out": np.zeros((3, 4))}
    tangents[side][key] = [0.0, 0.0, 1e200, 1e200]
    keys = [[0, 0, 0, 1.0]] * 3
    with pytest.raises(InvalidArgumentError, match=f"key {key}: {side} is too large") as caught:
        RotationChannel([0.0, 1.0, 2.0], keys, interpolation="cubic", **tangents)
    assert (caught.value.field, caught.value.key) == (side, key)
    tangents[side][key] = [0.0, 0.0, 1e140, 1e140]
    channel = RotationChannel([0.0, 1.0, 2.0], keys, interpolation="cubic", **tangents)
    np.testing.assert_allclose(np.linalg.norm(channel.evaluate(np.linspace(0, 2, 9)), axis=-1), 1.0)


@pytest.mark.parametrize("mode", ["linear", "cycle", "cycle_offset", "bounce", "constant"])
def test_a_one_key_rotation_channel_holds_its_key_in_every_mode(mode: str) -> None:
    """A one-key channel has no span to continue, so given end velocities do not turn it (as a
    one-key vector channel ignores its tangents): the same on the channel and in the sampler."""
    key = quat.from_axis_angle([1.0, 2.0, 0.5], 0.7)
    channel = RotationChannel(
        [0.25], [key], pre=mode, post=mode, velocity_pre=[1.0, 0, 0], velocity_post=[0, 0, 3.0]
    )
    times = np.array([-10.0, 0.0, 0.25, 1.0, 1e6])
    np.testing.assert_array_equal(channel.evaluate(times), np.broadcast_to(key, (5, 4)))
    pose = Sampler(Clip("one", [Track("a", "rotation", channel)]), 5).sample(times)
    assert np.degrees(quat.angle_between(pose.rotation[:, 0], key)).max() < 1e-6


@pytest.mark.parametrize("off", [False, True])
def test_unit_keys_scale_only_keys_off_unit_length_bit_for_bit(off: bool) -> None:
    """Keys within ``UNIT_EPSILON`` of unit length come back as they are (all of them: a copy),
    others divided by their length, bit for bit as each key times its scale did."""
    keys = quat.normalize(np.random.default_rng(8).standard_normal((400, 4)))
    if off:
        keys[::7] *= 1.0 + 64 * UNIT_EPSILON
        keys[3] *= 1e200
    lengths = quat.norm(keys)
    scale = np.where(np.abs(lengths - 1.0) > UNIT_EPSILON, 1.0 / lengths, 1.0)
    expected = keys * scale[:, None]
    expected[3] = quat.normalize(keys[3]) if off else expected[3]
    got = unit_keys(keys)
    assert got is not keys and not np.shares_memory(got, keys)
    assert got.tobytes() == expected.tobytes()
    assert (got.tobytes() == keys.tobytes()) is (not off)
