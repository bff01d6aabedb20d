"""Curve fitting and baking: the error bound at every raw sample, few keys, sharp cuts, reports."""

from __future__ import annotations

import json
import tempfile
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from player import Channel, Clip, InvalidArgumentError, RotationChannel, Sampler, Track, load_clip
from player.animation.baking import bake_clip, bake_samples, bake_times
from player.animation.fitting import (
    between,
    curves,
    detect_cuts,
    fit_clip,
    fit_rotation,
    fit_rotation_curve,
    fit_vector,
    fit_vector_curve,
    format_report,
    raw_samples,
    rdp_decimate_rotation,
    rdp_decimate_vector,
    rotation_errors,
    spans,
    vector_errors,
)
from player.animation.fitting.spans import SpanFit, fit_rotation_span, fit_vector_span
from player.loaders.bvh import load_bvh
from player.maths import quaternion as quat

SAMPLES = Path(__file__).resolve().parents[1].parent / "shared" / "samples"
SINUSOIDAL = SAMPLES / "bvh" / "sinusoidal.bvh"

FAST = settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])


# -- data -----------------------------------------------------------------------------------
def frame_times(count: int, fps: float = 30.0) -> np.ndarray:
    """``0 + i / fps``: the grid ``bake_times`` builds, bit for bit."""
    return 0.0 + np.arange(count) / fps


def smooth_function(rng: np.random.Generator, dimension: int) -> Callable[[np.ndarray], np.ndarray]:
    """A random sum of a few sinusoids per component: a function of times (S,) → (S, D)."""
    amplitude = rng.uniform(0.2, 2.0, (3, dimension))
    frequency = rng.uniform(0.1, 1.5, (3, dimension))
    phase = rng.uniform(0, 2 * np.pi, (3, dimension))

    def evaluate(times: np.ndarray) -> np.ndarray:
        angles = 2 * np.pi * frequency * times[:, None, None] + phase
        return np.sum(amplitude * np.sin(angles), axis=1)

    return evaluate


def smooth_curve(rng: np.random.Generator, times: np.ndarray, dimension: int) -> np.ndarray:
    """``smooth_function`` sampled at ``times``, (S, D)."""
    return smooth_function(rng, dimension)(times)


def with_cuts(values: np.ndarray, cuts: list[int], size: float) -> np.ndarray:
    """``values`` shifted after each sample in ``cuts`` by ``size`` times the largest step of ``values``."""
    shifted = values.copy()
    direction = np.ones(values.shape[1]) / np.sqrt(values.shape[1])
    largest = np.linalg.norm(np.diff(values, axis=0), axis=1).max()
    for cut in cuts:
        shifted[cut + 1 :] += size * largest * direction
    return shifted


def smooth_rotations(rng: np.random.Generator, times: np.ndarray, amplitude: float = 1.0) -> np.ndarray:
    """Unit quaternions exp(r(t)/2) of a smooth random rotation vector r(t), (S, 4)."""
    rotation_vector = amplitude * smooth_curve(rng, times, 3) / 3.0
    half = np.concatenate([rotation_vector / 2.0, np.zeros((len(times), 1))], axis=1)
    return quat.exp(half)


def rotation_cuts(quaternions: np.ndarray, cuts: list[int], degrees: float) -> np.ndarray:
    """Rotations turned by ``degrees`` about a fixed axis after each sample in ``cuts``."""
    turned = quaternions.copy()
    turn = quat.from_axis_angle([0.3, 1.0, -0.2], np.radians(degrees))
    for cut in cuts:
        turned[cut + 1 :] = quat.multiply(turn, turned[cut + 1 :])
    return turned


def assert_keys_are_samples(
    channel: Channel | RotationChannel, times: np.ndarray, values: np.ndarray
) -> None:
    """Keys sit on sample times, first and last included, with the raw value (up to sign)."""
    assert channel.times[0] == times[0] and channel.times[-1] == times[-1]
    indices = np.searchsorted(times, channel.times)
    np.testing.assert_array_equal(times[indices], channel.times)
    keys = np.asarray(channel.values).reshape(len(indices), -1)
    raw = values.reshape(len(times), -1)[indices]
    if isinstance(channel, RotationChannel):
        assert np.all(np.abs(np.sum(keys * raw, axis=1)) > 1 - 1e-12)
    else:
        np.testing.assert_array_equal(keys, raw)


# -- vector channels ------------------------------------------------------------------------
def test_a_cubic_is_fitted_with_its_two_end_keys_to_machine_precision() -> None:
    times = np.linspace(-1.0, 2.0, 400)
    coefficients = np.array([[0.7, -1.2, 0.4], [-2.0, 0.5, 1.0], [1.5, 3.0, -0.2], [0.3, -0.8, 2.0]])
    values = sum(c * times[:, None] ** (3 - k) for k, c in enumerate(coefficients))
    channel = fit_vector(times, values, 1e-6)
    assert channel.key_count == 2
    assert vector_errors(channel, times, values).max() < 1e-12
    slope = 3 * coefficients[0] * times[:, None] ** 2 + 2 * coefficients[1] * times[:, None] + coefficients[2]
    np.testing.assert_allclose(channel.tangent_out[0], slope[0], rtol=1e-9)
    np.testing.assert_allclose(channel.tangent_in[-1], slope[-1], rtol=1e-9)
    assert set(channel.rule_in) == set(channel.rule_out) == {"fixed"}


@FAST
@given(
    seed=st.integers(0, 2**32 - 1),
    dimension=st.sampled_from([1, 2, 3]),
    count=st.integers(2, 300),
    tolerance=st.floats(1e-3, 0.3),
)
def test_the_bound_holds_on_random_smooth_curves(
    seed: int, dimension: int, count: int, tolerance: float
) -> None:
    rng = np.random.default_rng(seed)
    times = np.cumsum(rng.uniform(0.01, 0.05, count))
    values = smooth_curve(rng, times, dimension)
    channel = fit_vector(times, values, tolerance)
    assert vector_errors(channel, times, values).max() <= tolerance
    assert_keys_are_samples(channel, times, values)


@FAST
@given(seed=st.integers(0, 2**32 - 1), tolerance=st.floats(0.01, 0.3))
def test_between_dense_samples_the_curve_follows_the_sampled_function(seed: int, tolerance: float) -> None:
    """Where the samples pin the function down, the unchecked stretches between them hold too."""
    rng = np.random.default_rng(seed)
    function = smooth_function(rng, 3)
    times = frame_times(360, 120.0)
    channel = fit_vector(times, function(times), tolerance)
    middles = (times[1:] + times[:-1]) / 2
    assert np.linalg.norm(channel.evaluate(middles) - function(middles), axis=1).max() <= 1.5 * tolerance


@FAST
@given(seed=st.integers(0, 2**32 - 1), noise=st.floats(0.05, 3.0), tolerance=st.floats(0.01, 0.2))
def test_the_bound_holds_on_noisy_curves(seed: int, noise: float, tolerance: float) -> None:
    rng = np.random.default_rng(seed)
    times = frame_times(240)
    values = smooth_curve(rng, times, 3) + rng.normal(0.0, noise * tolerance, (240, 3))
    channel = fit_vector(times, values, tolerance)
    assert vector_errors(channel, times, values).max() <= tolerance
    assert channel.key_count <= len(rdp_decimate_vector(times, values, tolerance))


@FAST
@given(
    seed=st.integers(0, 2**32 - 1),
    cuts=st.lists(st.integers(5, 190), min_size=1, max_size=3, unique=True),
    size=st.floats(10.0, 100.0),
)
def test_the_bound_holds_and_cuts_stay_sharp_on_curves_with_cuts(
    seed: int, cuts: list[int], size: float
) -> None:
    rng = np.random.default_rng(seed)
    times = frame_times(200, 60.0)
    values = with_cuts(smooth_curve(rng, times, 2), cuts, size)
    tolerance = 0.02
    fitted = fit_vector_curve(times, values, tolerance)
    assert fitted.errors.max() <= tolerance
    assert vector_errors(fitted.channel, times, values).max() <= tolerance
    assert fitted.cuts == len(cuts)
    channel = fitted.channel
    for cut in cuts:
        before, after = times[cut], times[cut + 1]
        k = int(np.searchsorted(channel.times, before))
        assert channel.times[k] == before and channel.times[k + 1] == after
        assert channel.rule_out[k] == "step"
        # The value holds right up to the next sample, then jumps by the data's jump.
        np.testing.assert_array_equal(channel.evaluate(after - 1e-9), values[cut])
        np.testing.assert_array_equal(channel.evaluate(after), values[cut + 1])


def test_a_step_signal_is_kept_as_holds_and_jumps() -> None:
    times = frame_times(90)
    values = np.where(times < 1.0, 0.0, 5.0) + np.where(times < 2.0, 0.0, -3.0)
    channel = fit_vector(times, values, 0.01)
    assert channel.is_scalar
    assert channel.key_count <= 6
    assert vector_errors(channel, times, values).max() <= 0.01
    np.testing.assert_allclose(channel.evaluate([0.5, 1.5, 2.5]), [0.0, 5.0, 2.0], atol=0.01)
    assert channel.evaluate(times[30] - 1e-6) == 0.0 and channel.evaluate(times[30]) == 5.0


def test_cuts_at_the_first_and_last_step() -> None:
    times = frame_times(40)
    values = np.concatenate([[10.0], np.sin(times[1:-1]), [-10.0]])
    fitted = fit_vector_curve(times, values, 0.01)
    assert fitted.cuts == 2 and fitted.errors.max() <= 0.01
    channel = fitted.channel
    assert channel.rule_out[0] == "step" and channel.rule_out[-2] == "step"
    assert channel.evaluate(times[1] - 1e-9) == 10.0 and channel.evaluate(times[-1] - 1e-9) == values[-2]


def test_cut_detection_finds_jumps_and_ignores_smooth_motion() -> None:
    steps = np.array([0.1, 0.12, 0.11, 3.0, 0.1, 0.09, 0.1, 0.11, 0.1])
    np.testing.assert_array_equal(detect_cuts(steps, 0.5, 8.0), [3])
    assert len(detect_cuts(steps, 1.0, 8.0)) == 0  # a jump under 4 tolerances needs no sharp key
    assert len(detect_cuts(steps, 0.5, None)) == 0
    np.testing.assert_array_equal(detect_cuts(np.array([0.1] * 5 + [4.0, 4.0] + [0.1] * 5), 0.5, 8.0), [5, 6])
    np.testing.assert_array_equal(detect_cuts(np.array([0.0] * 4 + [3.0] + [0.0] * 3), 0.5, 8.0), [4])
    start = np.array([0.0] * 6 + [0.1 * k for k in range(1, 10)])  # at rest, then accelerating
    assert len(detect_cuts(start, 0.01, 8.0)) == 0
    ramp = np.linspace(0.1, 3.0, 20)  # fast but smooth acceleration
    assert len(detect_cuts(ramp, 0.01, 8.0)) == 0


def test_smooth_curves_keep_few_keys_and_fewer_than_rdp() -> None:
    rng = np.random.default_rng(7)
    times = frame_times(600, 120.0)
    values = smooth_curve(rng, times, 3)
    channel = fit_vector(times, values, 0.01)
    rdp = rdp_decimate_vector(times, values, 0.01)
    assert channel.key_count <= 0.05 * len(times)
    assert 2 * channel.key_count <= len(rdp)


def test_one_and_two_samples_and_scalars() -> None:
    one = fit_vector([0.5], [[1.0, 2.0]], 0.1)
    assert one.key_count == 1 and np.array_equal(one.evaluate(3.0), [1.0, 2.0])
    two = fit_vector([0.0, 1.0], [0.0, 2.0], 0.1)
    assert two.key_count == 2 and two.is_scalar
    assert two.evaluate(0.5) == pytest.approx(1.0)  # a straight span between two samples
    line = fit_vector(frame_times(50), 3.0 * frame_times(50) - 1.0, 1e-9, post="linear")
    assert line.key_count == 2
    assert line.evaluate(frame_times(50)[-1] + 1.0) == pytest.approx(3.0 * (49 / 30 + 1.0) - 1.0)


def test_the_final_verification_splits_spans_until_the_bound_holds(monkeypatch: pytest.MonkeyPatch) -> None:
    """A span fitter that claims every fit is exact: only the check on the finished channel is left."""

    def optimistic(times: np.ndarray, values: np.ndarray, a: int, b: int, target: float, between) -> SpanFit:
        fit = fit_vector_span(times, values, a, b, target, between)
        return SpanFit(fit.tangent_out, fit.tangent_in, 0.0)

    def optimistic_rotation(
        times: np.ndarray, quaternions: np.ndarray, a: int, b: int, target: float, between
    ) -> SpanFit:
        fit = fit_rotation_span(times, quaternions, a, b, target, between)
        return SpanFit(fit.tangent_out, fit.tangent_in, 0.0)

    monkeypatch.setattr(curves, "fit_vector_span", optimistic)
    monkeypatch.setattr(curves, "fit_rotation_span", optimistic_rotation)
    rng = np.random.default_rng(4)
    times = frame_times(300, 60.0)
    values = smooth_curve(rng, times, 3)
    fitted = fit_vector_curve(times, values, 0.01)
    assert fitted.channel.key_count > 2  # the single span planned first was split
    assert vector_errors(fitted.channel, times, values).max() <= 0.01
    raw = smooth_rotations(rng, times)
    rotation = fit_rotation_curve(times, raw, 0.1)
    assert rotation.channel.key_count > 2
    assert rotation_errors(rotation.channel, times, raw).max() <= 0.1


# -- rotation channels ----------------------------------------------------------------------
@FAST
@given(
    seed=st.integers(0, 2**32 - 1),
    count=st.integers(2, 300),
    amplitude=st.floats(0.1, 3.0),
    tolerance=st.floats(0.05, 2.0),
)
def test_the_rotation_bound_holds_on_random_smooth_rotations(
    seed: int, count: int, amplitude: float, tolerance: float
) -> None:
    rng = np.random.default_rng(seed)
    times = np.cumsum(rng.uniform(0.005, 0.04, count))
    raw = smooth_rotations(rng, times, amplitude)
    raw *= rng.choice([-1.0, 1.0], (count, 1))  # q and -q are the same rotation
    channel = fit_rotation(times, raw, tolerance)
    assert channel.interpolation == "cubic"
    assert rotation_errors(channel, times, raw).max() <= tolerance
    assert_keys_are_samples(channel, times, raw)


@FAST
@given(seed=st.integers(0, 2**32 - 1), noise=st.floats(0.05, 3.0), tolerance=st.floats(0.1, 1.0))
@example(seed=1, noise=2.0, tolerance=1.0)  # a span exact at its samples: Lawson divided 0 by 0
def test_the_rotation_bound_holds_on_noisy_rotations(seed: int, noise: float, tolerance: float) -> None:
    rng = np.random.default_rng(seed)
    times = frame_times(240, 60.0)
    jitter = quat.exp(
        np.concatenate([rng.normal(0, np.radians(noise * tolerance) / 2, (240, 3)), np.zeros((240, 1))], 1)
    )
    raw = quat.multiply(smooth_rotations(rng, times), jitter)
    channel = fit_rotation(times, raw, tolerance)
    assert rotation_errors(channel, times, raw).max() <= tolerance
    assert channel.key_count <= len(rdp_decimate_rotation(times, raw, tolerance))


@FAST
@given(
    seed=st.integers(0, 2**32 - 1),
    cuts=st.lists(st.integers(5, 190), min_size=1, max_size=3, unique=True),
    size=st.floats(10.0, 40.0),
)
def test_the_rotation_bound_holds_and_cuts_stay_sharp(seed: int, cuts: list[int], size: float) -> None:
    rng = np.random.default_rng(seed)
    times = frame_times(200, 60.0)
    smooth = smooth_rotations(rng, times, 0.2)
    degrees = size * np.degrees(quat.angle_between(smooth[:-1], smooth[1:])).max()
    raw = rotation_cuts(smooth, cuts, degrees)
    fitted = fit_rotation_curve(times, raw, 0.2)
    assert fitted.errors.max() <= 0.2
    assert fitted.cuts == len(cuts)
    channel = fitted.channel
    dt = times[1] - times[0]
    for cut in cuts:
        k = int(np.searchsorted(channel.times, times[cut]))
        assert channel.times[k] == times[cut] and channel.times[k + 1] == times[cut + 1]
        # The whole turn happens inside the one sample interval of the cut, easing out and in.
        near_before = channel.evaluate(times[cut] + 0.02 * dt)
        near_after = channel.evaluate(times[cut + 1] - 0.02 * dt)
        assert np.degrees(quat.angle_between(near_before, raw[cut])) < 0.01 * degrees
        assert np.degrees(quat.angle_between(near_after, raw[cut + 1])) < 0.01 * degrees


def test_smooth_rotations_keep_few_keys_and_fewer_than_slerp_rdp() -> None:
    rng = np.random.default_rng(3)
    times = frame_times(600, 120.0)
    raw = smooth_rotations(rng, times, 1.5)
    channel = fit_rotation(times, raw, 0.5)
    rdp = rdp_decimate_rotation(times, raw, 0.5)
    assert channel.key_count <= 0.05 * len(times)
    assert 2 * channel.key_count <= len(rdp)


def test_one_rotation_sample_makes_a_constant_channel() -> None:
    channel = fit_rotation([1.0], [[0.0, 0.0, 0.6, 0.8]], 0.5)
    assert channel.key_count == 1 and channel.interpolation == "cubic"
    np.testing.assert_allclose(channel.evaluate([0.0, 5.0]), [[0.0, 0.0, 0.6, 0.8]] * 2)


def test_a_constant_rotation_keeps_its_two_end_keys() -> None:
    raw = np.tile(quat.from_axis_angle([0, 1, 0], 0.3), (50, 1))
    channel = fit_rotation(frame_times(50), raw, 0.1)
    assert channel.key_count == 2
    assert rotation_errors(channel, frame_times(50), raw).max() < 1e-6


# -- baseline -------------------------------------------------------------------------------
def test_rdp_keeps_the_ends_and_holds_the_bound_with_linear_keys() -> None:
    rng = np.random.default_rng(11)
    times = frame_times(300)
    values = smooth_curve(rng, times, 3)
    kept = rdp_decimate_vector(times, values, 0.05)
    assert kept[0] == 0 and kept[-1] == 299
    linear = Channel(times[kept], values[kept], rule_in="linear", rule_out="linear")
    assert vector_errors(linear, times, values).max() <= 0.05
    np.testing.assert_array_equal(rdp_decimate_vector(times, 2.0 * times, 0.01), [0, 299])
    raw = smooth_rotations(rng, times)
    kept = rdp_decimate_rotation(times, raw, 0.3)
    slerped = RotationChannel(times[kept], raw[kept], interpolation="slerp")
    assert rotation_errors(slerped, times, raw).max() <= 0.3


# -- clips, reports, baking -----------------------------------------------------------------
def synthetic_mocap(rng: np.random.Generator, frames: int = 180, fps: float = 60.0) -> Clip:
    """A BVH-like clip: one key per frame, linear translation and slerp rotation channels."""
    times = frame_times(frames, fps)
    tracks = [
        Track(
            "hips",
            "translation",
            Channel(times, smooth_curve(rng, times, 3), rule_in="linear", rule_out="linear", post="cycle"),
        )
    ]
    for name in ("spine", "arm", "leg"):
        rotation = RotationChannel(times, smooth_rotations(rng, times), interpolation="slerp", pre="linear")
        tracks.append(Track(name, "rotation", rotation))
    blink = np.clip(smooth_curve(rng, times, 1)[:, 0], 0, 1)
    tracks.append(Track("face", "blink", Channel(times, blink, rule_in="linear", rule_out="linear")))
    return Clip("mocap", tracks)


def test_fit_clip_on_a_bvh_keeps_the_bound_and_reports_consistent_totals() -> None:
    clip = load_bvh(SINUSOIDAL).clip()
    fitted, report = fit_clip(clip, 0.01, 0.05)
    assert [(t.target, t.path) for t in fitted.tracks] == [(t.target, t.path) for t in clip.tracks]
    assert fitted.start == clip.start and fitted.end == clip.end
    for track, new, entry in zip(clip.tracks, fitted.tracks, report.channels, strict=True):
        times, values = raw_samples(track.channel)
        pose = Sampler(fitted, len(times)).sample(times, mode="random")
        got = pose.get(track.target, track.path)
        if track.path == "rotation":
            error = np.degrees(quat.angle_between(got, values))
            assert entry.unit == "deg" and error.max() <= 0.05
        else:
            error = np.linalg.norm(got - values, axis=1)
            assert entry.unit == "units" and error.max() <= 0.01
        assert entry.raw_samples == len(times) == 120
        assert entry.keys == new.channel.key_count
        if track.path == "rotation":  # the report counts the instants between samples too
            assert error.max() - 1e-12 <= entry.max_error <= 0.05
        else:
            assert entry.max_error == pytest.approx(error.max(), abs=1e-9)
        assert (new.channel.pre, new.channel.post) == (track.channel.pre, track.channel.post)
    assert report.raw_samples == 600 and report.keys == sum(c.keys for c in report.channels)
    assert report.keys <= 0.05 * report.raw_samples


def test_report_totals_match_the_channels() -> None:
    _, report = fit_clip(synthetic_mocap(np.random.default_rng(5)), 0.02, 0.3)
    data = report.to_dict()
    assert json.loads(json.dumps(data)) == data
    channels = data["channels"]
    assert data["totals"]["raw_samples"] == sum(c["raw_samples"] for c in channels) == 5 * 180
    assert data["totals"]["keys"] == sum(c["keys"] for c in channels) == report.keys
    for unit, tolerance in (("units", 0.02), ("deg", 0.3)):
        chosen = [c for c in channels if c["unit"] == unit]
        assert report.max_error(unit) == max(c["max_error"] for c in chosen) <= tolerance
        mean_square = sum(c["raw_samples"] * c["rms_error"] ** 2 for c in chosen) / sum(
            c["raw_samples"] for c in chosen
        )
        assert report.rms_error(unit) == pytest.approx(np.sqrt(mean_square))
        assert 0 < report.rms_error(unit) <= report.max_error(unit)
    assert len(chosen) == 3
    text = format_report(report)
    assert "spine.rotation" in text and "face.blink" in text and str(report.keys) in text.splitlines()[-1]


def test_fit_clip_with_a_rate_samples_each_channel_on_a_grid() -> None:
    clip = Clip(
        "keys",
        [
            Track("a", "translation", Channel([0.0, 0.4, 1.0], [[0, 0, 0], [1, 2, 0], [0, 1, 1]])),
            Track("a", "rotation", RotationChannel([0.0, 1.0], [[0, 0, 0, 1], [0, 0.6, 0, 0.8]])),
        ],
        start=-1.0,
    )
    fitted, report = fit_clip(clip, 1e-3, 0.01, rate=100)
    assert fitted.start == clip.start == -1.0  # the clip still begins where it did
    assert [c.raw_samples for c in report.channels] == [101, 101]
    grid = bake_times(0.0, 1.0, 100)
    for track, new in zip(clip.tracks, fitted.tracks, strict=True):
        if track.path == "rotation":
            assert rotation_errors(new.channel, grid, track.channel.evaluate(grid)).max() <= 0.01
        else:
            assert vector_errors(new.channel, grid, track.channel.evaluate(grid)).max() <= 1e-3
    assert report.keys < 20


def test_raw_fit_bake_stays_within_the_tolerance_of_the_raw() -> None:
    clip = synthetic_mocap(np.random.default_rng(9), frames=150, fps=30.0)
    fitted, _ = fit_clip(clip, 0.01, 0.2)
    baked = bake_clip(fitted, 30.0)
    for raw_track, track in zip(clip.tracks, baked.tracks, strict=True):
        times, values = raw_samples(raw_track.channel)
        np.testing.assert_array_equal(track.channel.times, times)
        if track.path == "rotation":
            assert track.channel.interpolation == "slerp"
            assert rotation_errors(track.channel, times, values).max() <= 0.2
        else:
            assert set(track.channel.rule_in) == set(track.channel.rule_out) == {"linear"}
            assert vector_errors(track.channel, times, values).max() <= 0.01
        assert (track.channel.pre, track.channel.post) == (raw_track.channel.pre, raw_track.channel.post)


def test_bake_times_cover_the_range_and_end_exactly() -> None:
    np.testing.assert_array_equal(bake_times(0.0, 1.0, 4), [0.0, 0.25, 0.5, 0.75, 1.0])
    times = bake_times(0.1, 1.05, 10)
    assert times[0] == 0.1 and times[-1] == 1.05 and len(times) == 11
    np.testing.assert_array_equal(times[1:-1], 0.1 + np.arange(1, 10) / 10)
    np.testing.assert_array_equal(bake_times(2.0, 2.0, 30), [2.0])
    channel = Channel([0.0, 1.0], [0.0, 2.0], rule_in="linear", rule_out="linear")
    np.testing.assert_allclose(bake_samples(channel, [0.0, 0.5, 1.0]), [0.0, 1.0, 2.0])


def test_a_baked_clip_keeps_each_channel_range_and_modes() -> None:
    short = Channel([0.0, 0.5], [0.0, 1.0], rule_in="linear", rule_out="linear", post="cycle")
    long = Channel([0.0, 2.0], [[0.0, 0, 0], [2.0, 0, 0]], rule_in="linear", rule_out="linear")
    baked = bake_clip(Clip("c", [Track("n", "w", short), Track("n", "translation", long)]), 10)
    first, second = baked.tracks[0].channel, baked.tracks[1].channel
    assert first.end == 0.5 and first.post == "cycle" and first.key_count == 6
    assert second.end == 2.0 and second.key_count == 21
    np.testing.assert_allclose(first.evaluate([0.75, 1.2]), short.evaluate([0.75, 1.2]))


def test_a_fitted_clip_saves_and_loads_unchanged() -> None:
    rng = np.random.default_rng(2)
    clip = synthetic_mocap(rng, frames=120)
    times = frame_times(120, 60.0)
    jumpy = Channel(
        times, with_cuts(smooth_curve(rng, times, 3), [60], 20.0), rule_in="linear", rule_out="linear"
    )
    clip = Clip("mocap", [*clip.tracks, Track("root", "translation", jumpy)])
    fitted, report = fit_clip(clip, 0.01, 0.2)
    assert report.channels[-1].cuts == 1
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "fitted.clip.json"
        fitted.save(str(path))
        assert load_clip(str(path)) == fitted


# -- invalid input --------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("call", "field"),
    [
        (lambda: fit_vector([0.0, 0.0, 1.0], [0, 1, 2], 0.1), "times"),
        (lambda: fit_vector([0.0, 2.0, 1.0], [0, 1, 2], 0.1), "times"),
        (lambda: fit_vector([0.0, np.inf], [0, 1], 0.1), "times"),
        (lambda: fit_vector([], [], 0.1), "times"),
        (lambda: fit_vector([0.0, 1.0], [0.0, np.nan], 0.1), "values"),
        (lambda: fit_vector([0.0, 1.0], [0.0, 1.0, 2.0], 0.1), "values"),
        (lambda: fit_vector([0.0, 1.0], [[[0.0]], [[1.0]]], 0.1), "values"),
        (lambda: fit_vector([0.0, 1.0], ["a", "b"], 0.1), "values"),
        (lambda: fit_vector([0.0, 1.0], [0.0, 1.0], 0.0), "tolerance"),
        (lambda: fit_vector([0.0, 1.0], [0.0, 1.0], -1.0), "tolerance"),
        (lambda: fit_vector([0.0, 1.0], [0.0, 1.0], np.nan), "tolerance"),
        (lambda: fit_vector([0.0, 1.0], [0.0, 1.0], np.inf), "tolerance"),
        (lambda: fit_vector([0.0, 1.0], [0.0, 1.0], True), "tolerance"),
        (lambda: fit_vector([0.0, 1.0], [0.0, 1.0], "0.1"), "tolerance"),
        (lambda: fit_vector([0.0, 1.0], [0.0, 1.0], 0.1, cut_ratio=1.0), "cut_ratio"),
        (lambda: fit_rotation([0.0, 1.0], [[0, 0, 0, 1], [0, 0, 0, 0]], 0.1), "quaternions"),
        (lambda: fit_rotation([0.0, 1.0], [[0, 0, 1], [0, 0, 1]], 0.1), "quaternions"),
        (lambda: fit_rotation([0.0, 1.0], [0, 1], 0.1), "quaternions"),
        (lambda: fit_rotation([0.0, 1.0], [[0, 0, 0, 1], [0, 0, 0, 1]], 0.0), "angle_tolerance"),
        (lambda: rdp_decimate_vector([1.0, 0.0], [0, 1], 0.1), "times"),
        (lambda: rdp_decimate_rotation([0.0, 1.0], [[0, 0, 0, 1], [0, 0, 0, 1]], -2), "angle_tolerance"),
        (lambda: fit_clip("clip", 0.1, 0.1), "clip"),
        (lambda: fit_clip(Clip("c", []), 0.1, 0.1, rate=0), "rate"),
        (lambda: bake_clip(Clip("c", []), 0), "fps"),
        (lambda: bake_clip(Clip("c", []), np.nan), "fps"),
        (lambda: bake_times(0.0, 1e9, 1000.0), "fps"),
        (lambda: bake_samples(Channel([0.0], [1.0]), [1.0, 0.0]), "time"),
    ],
)
def test_invalid_input_raises_invalid_argument_error(call, field: str) -> None:
    with pytest.raises(InvalidArgumentError) as raised:
        call()
    assert raised.value.field == field


def test_values_too_large_to_fit_are_refused_by_name() -> None:
    x = np.linspace(0.0, 1.0, 50)
    with pytest.raises(InvalidArgumentError, match="cannot be fitted") as caught:
        fit_vector_curve(x, 1e160 * np.sin(7 * x), 1e157)  # before: a TypeError from deep inside
    assert caught.value.field == "values"
    assert fit_vector_curve(x, 1e99 * np.sin(7 * x), 1e96).errors.max() <= 1e96  # large but fittable
    clip = Clip("big", [Track("a", "x", Channel(x, 1e160 * np.sin(7 * x)))])
    with pytest.raises(InvalidArgumentError, match=r"^a\.x: values beyond"):
        fit_clip(clip, 1.0, 1.0)


def test_samples_too_close_and_tiny_quaternions_are_judged_as_channels_judge_them() -> None:
    """Samples 1.7e-312 apart gave ~90 RuntimeWarnings and blamed the internal tangent_in;
    quaternions 1e-200 long were called zero-length (a plain norm's squares underflow)."""
    t = np.linspace(0.0, 2.0, 121)
    turning = quat.from_axis_angle([0, 0, 1], 3 * t)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for fit, values, tolerance in ((fit_vector, np.sin(3 * t), 1e-3), (fit_rotation, turning, 0.1)):
            with pytest.raises(InvalidArgumentError, match=r"1\.66667e-312 apart") as caught:
                fit(t * 1e-310, values, tolerance)
            assert (caught.value.field, caught.value.key) == ("times", 1)
    tiny = fit_rotation(t, turning * 1e-200, 0.1)
    np.testing.assert_allclose(tiny.values, fit_rotation(t, turning, 0.1).values, atol=1e-12)
    # Just far enough apart (6e-308 apart, 1/(t1 - t0) finite): fitted, with no warning
    # (the cut detection's speeds overflowed); the fit is the one of the same samples in seconds.
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for fit, values, tolerance in ((fit_vector, np.sin(3 * t), 1e-3), (fit_rotation, turning, 0.1)):
            near = fit(t * 3.6e-306, values, tolerance)
            np.testing.assert_allclose(near.values, fit(t, values, tolerance).values, atol=1e-12)


def _distance_to_arcs(
    curve: np.ndarray, before: np.ndarray, after: np.ndarray, refine_above: float = 0.0
) -> np.ndarray:
    """Oracle: degrees from each rotation of ``curve`` (I, P, 4) to the slerp arc from
    ``before[i]`` to ``after[i]`` (I, 4): the arc sampled at 257 points, then, where that is
    over ``refine_above`` degrees, again at 257 around the nearest (to 1/65 000 of the arc)."""

    def angles(start: np.ndarray, end: np.ndarray, steps: np.ndarray, points: np.ndarray) -> np.ndarray:
        arc = quat.slerp(start[None].repeat(len(steps), 0), end[None].repeat(len(steps), 0), steps)
        return quat.angle_between(points[:, None, :], arc[None])

    coarse = np.linspace(0.0, 1.0, 257)
    worst = np.empty(curve.shape[:2])
    for i in range(len(curve)):
        distances = angles(before[i], after[i], coarse, curve[i])
        worst[i] = distances.min(axis=1)
        # The coarse minimum is never below the true one: refine only where it is not small.
        for p in np.flatnonzero(worst[i] > np.radians(refine_above)):
            middle = coarse[distances[p].argmin()]
            fine = np.clip(np.linspace(middle - 1 / 256, middle + 1 / 256, 257), 0.0, 1.0)
            worst[i, p] = angles(before[i], after[i], fine, curve[i][p : p + 1]).min()
    return np.degrees(worst)


def test_fitted_rotations_stay_on_course_between_samples() -> None:
    """The tolerance holds between samples too: anywhere between two samples the fitted
    rotation strays from the arc joining them by at most the tolerance. The component-wise
    cubic could pass near zero length there and swing round: 42.9° at a midpoint on the left
    toe at 0.5°, and, with the midpoints checked, still 72.6° on the right toe between two
    samples (15° at u = 0.9 of an interval whose midpoint was 0.2° off)."""
    walk = next(iter(load_bvh(SAMPLES / "bvh" / "AV_8Walk_Meredith_HVHA_Rep1.bvh").clips.values()))
    toes = Clip("toes", [walk.track(name, "rotation") for name in ("LeftToeBase", "RightToeBase")])
    fitted, _ = fit_clip(toes, 0.5, 0.5)
    times = np.asarray(toes.tracks[0].channel.times)
    fractions = np.linspace(0.0, 1.0, 34)[1:-1]
    inside = (times[:-1, None] + np.diff(times)[:, None] * fractions).reshape(-1)
    raw = Sampler(toes, len(times)).sample(times, mode="random")
    between = Sampler(fitted, len(inside)).sample(inside, mode="random")
    for name in ("LeftToeBase", "RightToeBase"):
        samples = quat.align_hemisphere(raw.get(name, "rotation"))
        curve = between.get(name, "rotation").reshape(len(times) - 1, len(fractions), 4)
        assert _distance_to_arcs(curve, samples[:-1], samples[1:], refine_above=0.4).max() <= 0.5 + 1e-9, name
        # and at the same instant as the slerp between the samples: it led or lagged by 2.26°
        start, end = (np.repeat(side, len(fractions), axis=0) for side in (samples[:-1], samples[1:]))
        timed = quat.slerp(start, end, np.tile(fractions, len(times) - 1))
        assert np.degrees(quat.angle_between(curve.reshape(-1, 4), timed)).max() <= 0.5 + 1e-6, name


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), spread=st.floats(1e-6, 1.5))
def test_slerp_points_are_the_slerp_at_that_instant(seed: int, spread: float) -> None:
    """``between.slerp_points`` (closed form), measured by ``between.quaternion_angles``, against
    ``quaternion.slerp`` at the same fractions; 0 on the slerp, at any length and either sign
    (to 1e-6°)."""
    rng = np.random.default_rng(seed)
    starts = quat.normalize(rng.normal(size=(20, 4)))
    ends = quat.normalize(starts + spread * rng.normal(size=(20, 4)))
    ends = np.where(np.sum(starts * ends, axis=1, keepdims=True) < 0, -ends, ends)
    fractions = rng.uniform(0.0, 1.0, 20)
    points = rng.normal(size=(20, 4)) * rng.uniform(0.1, 3.0, (20, 1))
    expected = quat.angle_between(quat.normalize(points), quat.slerp(starts, ends, fractions))
    timed = between.slerp_points(starts, ends, fractions)
    np.testing.assert_allclose(between.quaternion_angles(points, timed), expected, atol=1e-9)
    on_slerp = quat.slerp(starts, ends, fractions) * rng.choice([-2.0, 0.5], (20, 1))
    assert np.degrees(between.quaternion_angles(on_slerp, timed)).max() < 1e-6


@pytest.mark.parametrize("degrees", [5.0, 60.0, 90.0, 170.0])
def test_a_span_of_two_samples_keeps_time_with_their_slerp(degrees: float) -> None:
    """The chord's tangents (the normalized straight line) led and lagged the slerp between two
    samples by 0.27° over 60° and 0.92° over 90°; the slerp's own end tangents keep to it."""
    keys = quat.from_axis_angle([[0.0, 0.6, 0.8]] * 2, np.radians([10.0, 10.0 + degrees]))
    fit = spans.fit_rotation_span(np.array([0.0, 0.5]), keys, 0, 1, 0.0)
    channel = RotationChannel(
        [0.0, 0.5],
        keys,
        interpolation="cubic",
        tangent_in=[fit.tangent_in] * 2,
        tangent_out=[fit.tangent_out] * 2,
    )
    u = np.linspace(0.0, 1.0, 101)
    off = np.degrees(quat.angle_between(channel.evaluate(0.5 * u), quat.slerp(keys[0], keys[1], u)))
    assert off.max() <= {5.0: 1e-5, 60.0: 2e-3, 90.0: 0.011, 170.0: 0.24}[degrees]


@pytest.mark.parametrize(
    "source",
    [
        Channel([0, 1, 2], [0.0, 1.0, 0.0], post="linear"),
        Channel(
            [0, 1, 2],
            [0.0, 1.0, 0.0],
            rule_in=["constant", "smooth", "smooth"],
            rule_out=["smooth", "smooth", "step"],
            pre="linear",
            post="linear",
        ),
        Channel([0, 1, 2], [[0.0, 1.0], [1.0, 0.0], [0.0, 3.0]], pre="linear", post="cycle"),
        Channel([0, 1, 2], [[0.0, 1.0], [1.0, 0.0], [0.0, 3.0]], pre="bounce", post="linear"),
    ],
)
def test_bake_and_fit_keep_linear_extrapolation(source: Channel) -> None:
    """Baked and fitted channels extrapolate along the source's end tangents (the lecture's
    "usa tangente en primera y última clave"), not along their own end spans: baking the
    default smooth channel gave -101.16 at t = 100 where the source gives -98."""
    clip = Clip("c", [Track("n", "w", source)])
    baked = bake_clip(clip, 30.0).tracks[0].channel
    fitted = fit_clip(clip, 1e-3, 0.1, rate=30.0)[0].tracks[0].channel
    outside = np.array([-100.0, -1.0, 2.5, 10.0, 100.0])
    inside = np.linspace(0.0, 2.0, 61)
    linear = np.where(outside < 0, source.pre == "linear", source.post == "linear")
    for made in (baked, fitted):
        error = (
            np.abs(made.evaluate(outside) - source.evaluate(outside)).reshape(len(outside), -1).max(axis=1)
        )
        assert np.all(error[linear] <= 1e-9) and np.all(error <= 1e-3)  # exact on the linear side
        np.testing.assert_allclose(made.evaluate(inside), source.evaluate(inside), rtol=0, atol=1e-3)
    # the curve inside the range is what it was without the end tangents
    plain = Channel(baked.times, baked.values, rule_in="linear", rule_out="linear")
    np.testing.assert_array_equal(baked.evaluate(inside), plain.evaluate(inside))


def test_lawson_step_with_all_errors_zero_keeps_the_weights() -> None:
    """A rotation span exact at its samples but off between them (its detour) has zero sample
    errors: the step divided 0 by 0 and the fit failed with a RuntimeWarning (seed 1, noise 2,
    tolerance 1 of the noisy-rotation property)."""
    weights = np.array([0.25, 0.75])
    np.testing.assert_array_equal(spans.lawson_weights(weights, np.zeros(2)), weights)
    np.testing.assert_allclose(spans.lawson_weights(weights, np.array([1.0, 3.0])), [0.1, 0.9])


def _turning(angles: list[float], **options: object) -> RotationChannel:
    """Turns about z by ``angles`` (degrees) at keys 0, 1, 2, ..."""
    keys = quat.from_axis_angle([[0.0, 0.0, 1.0]] * len(angles), np.radians(angles))
    return RotationChannel(np.arange(len(angles), dtype=np.float64), keys, **options)


@pytest.mark.parametrize(
    "source",
    [
        _turning([0, 10, 25, 60], pre="linear", post="linear"),  # 35°/s at the end: fit gave 110° at t = 4
        _turning([0, 10, 25, 60], interpolation="squad", pre="linear", post="cycle"),
        RotationChannel(  # the last baked span crossed the key at 0.95: 99.5° instead of 160° at 1.1
            [0, 0.95, 0.99], quat.from_axis_angle([[0, 0, 1]] * 3, np.radians([0, 10, 50])), post="linear"
        ),
        RotationChannel([0, 1], [[0, 0, 0, 1], [0, 0, 1, 0]], interpolation="step", post="linear"),  # holds
    ],
)
def test_bake_and_fit_keep_a_rotations_linear_extrapolation(source: RotationChannel) -> None:
    """A baked or fitted rotation keeps turning at its source's end angular velocity: they
    turned at their own end spans' (ten seconds out, 148° off)."""
    clip = Clip("c", [Track("n", "rotation", source)])
    baked = bake_clip(clip, 10.0).tracks[0].channel
    fitted = fit_clip(clip, 1e-3, 0.01, rate=30.0)[0].tracks[0].channel
    outside = source.start + np.array([-100.0, -1.0]), source.end + np.array([0.11, 1.0, 10.0, 100.0])
    linear = np.concatenate([np.full(2, source.pre == "linear"), np.full(4, source.post == "linear")])
    outside = np.concatenate(outside)
    for made in (baked, fitted):
        assert made.pre == source.pre and made.post == source.post
        angle = np.degrees(quat.angle_between(made.evaluate(outside), source.evaluate(outside)))
        assert np.all(angle[linear] < 1e-6), angle
        for side in ("pre", "post"):  # given only where linear extrapolation needs them
            given = getattr(made, f"velocity_{side}")
            assert (given is not None) == (getattr(source, side) == "linear")


def test_a_bake_is_refused_whole_before_any_channel_is_baked(monkeypatch: pytest.MonkeyPatch) -> None:
    """The sample limit was checked channel by channel, as each was baked: ``bake --fps 8e6`` of
    the wave clip filled 5.4 GB before the one channel over the limit was refused. Every channel
    and the clip's total are checked first."""
    from player.animation import baking

    monkeypatch.setattr(baking, "MAX_SAMPLES", 1000)
    monkeypatch.setattr(baking, "MAX_CLIP_SAMPLES", 4000)
    baked: list[float] = []
    real_bake = baking.bake_channel
    monkeypatch.setattr(baking, "bake_channel", lambda *a: baked.append(a[1]) or real_bake(*a))
    short = [Track(f"n{i}", "w", Channel([0.0, 1.0], [0.0, 1.0])) for i in range(5)]
    clip = Clip("five", [*short, Track("long", "w", Channel([0.0, 4.0], [0.0, 1.0]))])
    refused = pytest.raises(
        InvalidArgumentError, match=r"long/w: baking \[0, 4\] at 300 fps makes more than 1000"
    )
    with refused as caught:
        bake_clip(clip, 300.0)  # 302 samples a short channel, 1202 the long one (the last)
    assert caught.value.field == "fps" and baked == []
    with pytest.raises(
        InvalidArgumentError, match=r"baking 'five' \(5 channels\) at 900 fps makes more than 4000"
    ):
        bake_clip(Clip("five", short), 900.0)  # 902 a channel, 4510 in all
    assert baked == []
    assert len(bake_clip(Clip("five", short), 150.0).tracks) == 5 and baked == [150.0] * 5


def test_sparse_straight_keys_are_followed_between_keys_too() -> None:
    """Straight keys 1 to 1.5 s apart (glTF LINEAR) are an authored curve: fitted from the keys
    alone, the cubic left the line between them (Animation_Node_00: 50 times the tolerance,
    Animation_Node_01: 22° off at 0.05°) while the report said 0. Dense ones (BVH) stay samples."""
    keys = [0.0, 1.0, 2.5]
    turning = quat.from_axis_angle([0, 1, 0], [0.0, np.pi / 2, 0.3])
    source = Clip(
        "authored",
        [
            Track(
                "a",
                "translation",
                Channel(keys, [[0, 0, 0], [0, 0, 0], [1, 2, 0]], rule_in="linear", rule_out="linear"),
            ),
            Track("a", "rotation", RotationChannel(keys, turning)),
        ],
    )
    fitted, report = fit_clip(source, 0.001, 0.05)
    assert report.raw_samples == 2 * (3 + 2 * 8)  # the keys and 8 points inside each span
    t = np.linspace(-0.2, 2.7, 5001)
    (moved, turned), (moved_fit, turned_fit) = (
        [track.channel.evaluate(t) for track in clip.tracks] for clip in (source, fitted)
    )
    assert np.abs(moved - moved_fit).max() <= 0.001
    assert np.degrees(quat.angle_between(turned, turned_fit)).max() <= 0.05
    frames = np.arange(200) / 120.0  # a capture's rate: its keys are all of its data
    walked = Channel(frames, np.sin(frames)[:, None] * [1, 0, 0], rule_in="linear", rule_out="linear")
    capture = Clip("capture", [Track("a", "translation", walked)])
    assert fit_clip(capture, 0.001, 0.05)[1].raw_samples == 200
