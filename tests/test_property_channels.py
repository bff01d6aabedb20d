"""Property-based tests (hypothesis) of channel evaluation on random valid channels.

Every property the extrapolation modes promise, for any keys: results are finite, keys come
back exactly, ``cycle`` is periodic, ``cycle_offset`` is continuous across the seams,
``bounce`` is mirror-symmetric, and the sampler's sequential and random access agree bit for
bit. ``PLAYER_FUZZ_EXAMPLES`` raises the example count for a longer local run.
"""

from __future__ import annotations

import os

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from player import Channel, Clip, RotationChannel, Sampler, Track

EXAMPLES = int(os.environ.get("PLAYER_FUZZ_EXAMPLES", "60"))
MODES = ["constant", "linear", "cycle", "cycle_offset", "bounce"]
RULES = ["constant", "linear", "smooth", "clamped", "step", "step_next"]
SMOOTH_RULES = ["constant", "linear", "smooth", "clamped"]
KINDS = ["step", "slerp", "squad", "cubic"]
FAR = 40.0  # how far outside the keys the properties are checked, in key ranges

settings.register_profile("player-properties", max_examples=EXAMPLES, deadline=None)


@st.composite
def key_times(draw: st.DrawFn, low: int = 1, high: int = 8) -> np.ndarray:
    """Strictly increasing key times with gaps between 0.01 and 2 (a random start)."""
    count = draw(st.integers(low, high))
    gaps = draw(st.lists(st.floats(0.01, 2.0), min_size=count, max_size=count))
    start = draw(st.floats(-5.0, 5.0))
    return start + np.cumsum(gaps) - gaps[0]


@st.composite
def vector_channels(draw: st.DrawFn, rules: list[str] = RULES, low: int = 1, **modes: str) -> Channel:
    """A random valid vector channel (1 to 3 components or scalar) with random rules and modes."""
    times = draw(key_times(low=low))
    count = len(times)
    dimension = draw(st.sampled_from([None, 1, 3]))
    shape = (count,) if dimension is None else (count, dimension)
    values = np.array(
        draw(st.lists(st.floats(-10.0, 10.0), min_size=int(np.prod(shape)), max_size=int(np.prod(shape))))
    )
    rule_out = draw(st.lists(st.sampled_from(rules), min_size=count, max_size=count))
    rule_in = draw(
        st.lists(
            st.sampled_from([r for r in rules if not r.startswith("step")]), min_size=count, max_size=count
        )
    )
    pre = modes.get("pre") or draw(st.sampled_from(MODES))
    post = modes.get("post") or draw(st.sampled_from(MODES))
    return Channel(times, values.reshape(shape), rule_in=rule_in, rule_out=rule_out, pre=pre, post=post)


@st.composite
def rotation_channels(draw: st.DrawFn, **modes: str) -> RotationChannel:
    """A random valid rotation channel of any interpolation."""
    times = draw(key_times())
    count = len(times)
    quaternions = np.array(
        draw(st.lists(st.floats(-1.0, 1.0), min_size=4 * count, max_size=4 * count))
    ).reshape(count, 4)
    quaternions[np.linalg.norm(quaternions, axis=1) < 1e-3] = [0.0, 0.0, 0.0, 1.0]
    kind = draw(st.sampled_from(KINDS))
    extra = {}
    if kind == "cubic":  # its keys are used as given: unit length, to within the glTF tolerance
        quaternions /= np.linalg.norm(quaternions, axis=1, keepdims=True)
        tangents = draw(st.lists(st.floats(-2.0, 2.0), min_size=8 * count, max_size=8 * count))
        extra = {
            "tangent_in": np.reshape(tangents[: 4 * count], (count, 4)),
            "tangent_out": np.reshape(tangents[4 * count :], (count, 4)),
        }
    pre = modes.get("pre") or draw(st.sampled_from(MODES))
    post = modes.get("post") or draw(st.sampled_from(MODES))
    return RotationChannel(times, quaternions, interpolation=kind, pre=pre, post=post, **extra)


def probe_times(channel: Channel | RotationChannel, fractions: list[float]) -> np.ndarray:
    """Times spread inside, before and far after the keys, from fractions in [-FAR, FAR]."""
    span = max(channel.end - channel.start, 0.5)
    return channel.start + np.array(fractions) * span


fractions = st.lists(st.floats(-FAR, FAR), min_size=1, max_size=20)


@settings(settings.get_profile("player-properties"))
@given(vector_channels(), fractions)
def test_results_are_finite_and_keys_exact(channel: Channel, where: list[float]) -> None:
    t = probe_times(channel, where)
    assert np.all(np.isfinite(channel.evaluate(t)))
    np.testing.assert_array_equal(channel.evaluate(channel.times), channel.values)


@settings(settings.get_profile("player-properties"))
@given(rotation_channels(), fractions)
def test_rotations_are_unit_and_keys_exact_up_to_sign(channel: RotationChannel, where: list[float]) -> None:
    q = channel.evaluate(probe_times(channel, where))
    np.testing.assert_allclose(np.linalg.norm(q, axis=-1), 1.0, atol=1e-12)
    on_keys = channel.evaluate(channel.times)
    dots = np.abs(np.sum(on_keys * channel.values, axis=-1))
    np.testing.assert_allclose(dots, 1.0, atol=1e-12)


@settings(settings.get_profile("player-properties"))
@given(vector_channels(low=2, pre="cycle", post="cycle"), fractions, st.integers(-6, 6))
def test_cycle_is_periodic(channel: Channel, where: list[float], cycles: int) -> None:
    period = channel.end - channel.start
    inside = channel.start + (np.array(where) % 1.0) * period
    # On a key (the seam included: t_last itself is in range and gives the last key) a step
    # or a cycle whose ends differ jumps; one rounding may land on either side there.
    margin = 1e-9 * (1.0 + abs(cycles)) * max(period, 1.0)
    inside = inside[np.abs(inside[:, None] - channel.times[None, :]).min(axis=1) > margin]
    shifted = channel.evaluate(inside + cycles * period)
    scale = 1.0 + np.abs(channel.values).max() + abs(cycles)
    np.testing.assert_allclose(shifted, channel.evaluate(inside), rtol=0, atol=1e-9 * scale)


@settings(settings.get_profile("player-properties"))
@given(
    vector_channels(rules=SMOOTH_RULES, low=2, pre="cycle_offset", post="cycle_offset"), st.integers(-5, 5)
)
def test_cycle_offset_is_continuous_at_the_seams(channel: Channel, cycle: int) -> None:
    period = channel.end - channel.start
    seam = channel.end + cycle * period
    epsilon = 1e-9 * max(period, 1.0)
    before, at, after = channel.evaluate(np.array([seam - epsilon, seam, seam + epsilon]))
    scale = 1.0 + np.abs(channel.values).max() * (abs(cycle) + 2)
    # Steps jump inside spans, never at a seam; smooth rules keep slopes bounded near it.
    np.testing.assert_allclose(before, at, rtol=0, atol=1e-5 * scale)
    np.testing.assert_allclose(after, at, rtol=0, atol=1e-5 * scale)
    delta = channel.values[-1] - channel.values[0]
    np.testing.assert_allclose(at, channel.values[-1] + cycle * delta, rtol=0, atol=1e-9 * scale)


@settings(settings.get_profile("player-properties"))
@given(
    vector_channels(low=2, pre="bounce", post="bounce"),
    st.lists(st.floats(0.0, 1.0), min_size=1, max_size=10),
)
def test_bounce_is_mirror_symmetric_about_both_ends(channel: Channel, where: list[float]) -> None:
    period = channel.end - channel.start
    x = np.array(where) * period
    scale = 1.0 + np.abs(channel.values).max()
    # Steps may flip exactly at a mirrored key time; keep away from those.
    near_key = np.abs((channel.end - x)[:, None] - channel.times[None, :]).min(axis=1) < 1e-9 * (1 + period)
    x = x[~near_key]
    np.testing.assert_allclose(
        channel.evaluate(channel.end + x), channel.evaluate(channel.end - x), rtol=0, atol=1e-9 * scale
    )
    np.testing.assert_allclose(
        channel.evaluate(channel.start - x), channel.evaluate(channel.start + x), rtol=0, atol=1e-9 * scale
    )


@settings(settings.get_profile("player-properties"))
@given(
    st.lists(vector_channels(), min_size=1, max_size=4),
    st.lists(rotation_channels(), min_size=1, max_size=3),
    st.lists(st.floats(-3.0, 3.0), min_size=1, max_size=30),
    st.integers(1, 200),
)
def test_sequential_access_equals_random_access(
    vectors: list[Channel], rotations: list[RotationChannel], steps: list[float], count: int
) -> None:
    tracks = [Track(f"v{i}", f"value{i}", c) for i, c in enumerate(vectors)]
    tracks += [Track(f"r{i}", "rotation", c) for i, c in enumerate(rotations)]
    clip = Clip("fuzz", tracks)
    offsets = np.linspace(-2.0, 2.0, count)
    sequential, random = Sampler(clip, count, offsets=offsets), Sampler(clip, count, offsets=offsets)
    for dt in steps:
        a, b = sequential.update(dt, "sequential"), random.update(dt, "random")
        for name in ("translation", "rotation", "scale", "scalars"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
        assert np.all(np.isfinite(a.scalars)) and np.all(np.isfinite(a.rotation))
