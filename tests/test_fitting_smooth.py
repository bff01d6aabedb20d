"""Smooth (C1) fitting: one tangent per key, the data's own velocity, with the error bound kept."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from test_fitting import (
    FAST,
    SAMPLES,
    assert_keys_are_samples,
    frame_times,
    rotation_cuts,
    smooth_curve,
    smooth_rotations,
    with_cuts,
)

import player
from player import Channel, Clip, InvalidArgumentError, Track
from player.animation.fitting import (
    fit_clip,
    fit_rotation,
    fit_rotation_curve,
    fit_vector,
    fit_vector_curve,
    format_report,
    raw_samples,
    rotation_errors,
    vector_errors,
)
from player.animation.fitting.between import Between
from player.animation.fitting.curves import rotation_fit_errors
from player.animation.fitting.velocities import data_velocities
from player.maths import quaternion as quat

WALK = SAMPLES / "bvh" / "AV_8Walk_Meredith_HVHA_Rep1.bvh"


def one_sided_slopes(channel: object, times: np.ndarray, step: float) -> tuple[np.ndarray, np.ndarray]:
    """Difference quotients of ``channel.evaluate`` just before and just after each of ``times``."""
    at = np.asarray(channel.evaluate(times))
    before = (at - np.asarray(channel.evaluate(times - step))) / step
    after = (np.asarray(channel.evaluate(times + step)) - at) / step
    return before.reshape(len(times), -1), after.reshape(len(times), -1)


# -- the data's velocity ------------------------------------------------------------------------
@FAST
@given(seed=st.integers(0, 2**32 - 1), count=st.integers(3, 60))
def test_the_velocity_of_a_quadratic_is_exact_at_any_spacing(seed: int, count: int) -> None:
    """Intervals from 1e-9 to 1 side by side (normal equations of the parabola had been
    singular there: a LinAlgError, or velocities of the wrong sign)."""
    rng = np.random.default_rng(seed)
    times = np.cumsum(10.0 ** rng.uniform(-9.0, 0.0, count)) - 5.0
    a, b, c = rng.normal(size=(3, 2))
    values = a * times[:, None] ** 2 + b * times[:, None] + c
    expected = 2 * a * times[:, None] + b
    # what rounding the values leaves in a difference quotient over the shortest interval
    rounding = 10 * np.finfo(float).eps * np.abs(values).max() / np.diff(times).min()
    got = data_velocities(times, values, np.zeros(0, np.int64))
    np.testing.assert_allclose(got, expected, rtol=1e-9, atol=rounding + 1e-9)


def test_keys_a_nanosecond_apart_fit_smoothly() -> None:
    """Linear keys with an "instant" change 1e-9 s long, as exporters write them."""
    times = np.array([0.0, 1.0, 1.0 + 1e-9, 2.0, 3.0])
    values = np.outer([0.0, 1.0, 1.2, 2.0, 2.5], [1.0, 0.0, 0.0])
    clip = Clip(
        "near_step",
        [Track("root", "translation", Channel(times, values, rule_in="linear", rule_out="linear"))],
    )
    fitted, report = fit_clip(clip, 0.5, 0.5, smooth=True)
    channel = fitted.tracks[0].channel
    assert report.max_error("units") <= 0.5
    assert vector_errors(channel, times, values).max() <= 0.5
    assert np.all(np.isfinite(channel.tangent_out))


def test_velocities_never_reach_across_a_cut() -> None:
    times = frame_times(40)
    values = np.sin(times)[:, None] * [1.0, 2.0]
    jumped = values.copy()
    jumped[20:] += 100.0  # a cut between samples 19 and 20
    velocities = data_velocities(times, jumped, np.array([19]))
    apart = [
        data_velocities(times[:20], values[:20], np.zeros(0, np.int64)),
        data_velocities(times[20:], values[20:], np.zeros(0, np.int64)),
    ]
    # the same to rounding (the jumped values' bits differ), each run apart
    np.testing.assert_allclose(velocities, np.concatenate(apart), rtol=1e-9, atol=1e-9)
    assert np.abs(velocities).max() < 3.0  # the jump of 100 in 1/30 s shows nowhere


def test_short_runs_get_the_chord_or_stand_still() -> None:
    times = np.array([0.0, 0.5, 2.0, 2.5])
    values = np.array([[0.0], [1.0], [5.0], [9.0]])  # the runs' chords: –, 4 / 1.5, –
    velocities = data_velocities(times, values, np.array([0, 2]))  # runs [0], [1, 2], [3]
    np.testing.assert_array_equal(velocities[:, 0], [0.0, 8.0 / 3.0, 8.0 / 3.0, 0.0])


# -- vector channels ----------------------------------------------------------------------------
@FAST
@given(
    seed=st.integers(0, 2**32 - 1),
    dimension=st.sampled_from([1, 3]),
    count=st.integers(2, 300),
    tolerance=st.floats(1e-3, 0.3),
    noise=st.sampled_from([0.0, 0.5]),
)
def test_smooth_vector_fits_keep_the_bound_with_one_tangent_per_key(
    seed: int, dimension: int, count: int, tolerance: float, noise: float
) -> None:
    rng = np.random.default_rng(seed)
    times = np.cumsum(rng.uniform(0.01, 0.05, count))
    values = smooth_curve(rng, times, dimension) + rng.normal(0.0, noise * tolerance, (count, dimension))
    fitted = fit_vector_curve(times, values, tolerance, smooth=True)
    channel = fitted.channel
    assert vector_errors(channel, times, values).max() <= tolerance
    assert_keys_are_samples(channel, times, values)
    np.testing.assert_array_equal(channel.tangent_in[1:-1], channel.tangent_out[1:-1])
    assert fitted.corners == 0
    # the keys' tangents are the data's velocities there, whichever samples became keys
    keys = np.searchsorted(times, channel.times)
    velocities = data_velocities(times, values.reshape(count, dimension), np.zeros(0, np.int64))
    np.testing.assert_array_equal(np.reshape(channel.tangent_out, (len(keys), -1)), velocities[keys])


def test_the_smooth_curve_has_no_velocity_jump_at_its_keys_where_the_default_fit_does() -> None:
    rng = np.random.default_rng(7)
    times = frame_times(600, 120.0)
    values = smooth_curve(rng, times, 3) + rng.normal(0.0, 0.02, (600, 3))
    step = 1e-8
    jumps = {}
    for smooth in (False, True):
        channel = fit_vector(times, values, 0.05, smooth=smooth)
        before, after = one_sided_slopes(channel, channel.times[1:-1], step)
        jumps[smooth] = np.linalg.norm(after - before, axis=1).max()
    assert jumps[True] < 1e-3  # the curvature times the step: continuous
    assert jumps[False] > 0.5  # the default fit's tangents break at keys


@FAST
@given(
    seed=st.integers(0, 2**32 - 1),
    cuts=st.lists(st.integers(5, 190), min_size=1, max_size=3, unique=True),
    size=st.floats(20.0, 100.0),
)
def test_smooth_fits_keep_cuts_sharp(seed: int, cuts: list[int], size: float) -> None:
    rng = np.random.default_rng(seed)
    times = frame_times(200)
    values = with_cuts(smooth_curve(rng, times, 2), cuts, size)
    fitted = fit_vector_curve(times, values, 0.01, smooth=True)
    assert fitted.cuts == len(cuts) and fitted.corners == 0
    assert vector_errors(fitted.channel, times, values).max() <= 0.01
    for cut in cuts:  # the jump happens at the later sample, not as a ramp before it
        key = int(np.searchsorted(fitted.channel.times, times[cut]))
        assert fitted.channel.times[key] == times[cut] and fitted.channel.rule_out[key] == "step"


# -- rotation channels --------------------------------------------------------------------------
@FAST
@given(
    seed=st.integers(0, 2**32 - 1),
    count=st.integers(2, 240),
    amplitude=st.floats(0.2, 4.0),
    tolerance=st.floats(0.05, 2.0),
)
def test_smooth_rotation_fits_keep_the_bound_between_samples_too(
    seed: int, count: int, amplitude: float, tolerance: float
) -> None:
    rng = np.random.default_rng(seed)
    times = frame_times(count, 60.0)
    quaternions = smooth_rotations(rng, times, amplitude)
    fitted = fit_rotation_curve(times, quaternions, tolerance, smooth=True)
    channel = fitted.channel
    assert (
        rotation_fit_errors(channel, times, quat.align_hemisphere(quaternions), tolerance).max() <= tolerance
    )
    assert_keys_are_samples(channel, times, quaternions)
    differing = np.any(channel.tangent_in[1:-1] != channel.tangent_out[1:-1], axis=1)
    assert int(differing.sum()) == fitted.corners


def test_a_smooth_rotation_turns_without_an_angular_velocity_jump() -> None:
    rng = np.random.default_rng(3)
    times = frame_times(480, 120.0)
    quaternions = quat.multiply(
        smooth_rotations(rng, times, 2.0), quat.from_axis_angle([0.0, 0.0, 1.0], rng.normal(0.0, 0.002, 480))
    )
    step = 1e-6
    jumps = {}
    for smooth in (False, True):
        channel = fit_rotation(times, quaternions, 0.2, smooth=smooth)
        keys = channel.times[1:-1]
        before, after = one_sided_slopes(channel, keys, step)
        at = channel.evaluate(keys)
        # angular velocity 2 q' q* (its vector part), from each side
        omega = [2 * quat.multiply(side, quat.conjugate(at))[:, :3] for side in (before, after)]
        jumps[smooth] = np.linalg.norm(omega[1] - omega[0], axis=1).max()
    assert jumps[True] < 1e-3
    assert jumps[False] > 0.05


@pytest.mark.parametrize("smooth", [False, True])
def test_rotations_stay_within_the_tolerance_between_the_verified_points(smooth: bool) -> None:
    """The verification's 24 points per interval can miss the largest detour between them
    (0.500009° on this capture's RightToeBase, where they saw 0.4992°): intervals near the
    tolerance are measured again densely, and a smooth span there takes the chord."""
    clip = player.load_model(SAMPLES / "bvh" / "test_freebvh.bvh").clip()
    fitted, _ = fit_clip(clip, 0.5, 0.5, smooth=smooth)
    for track in clip.tracks:
        if track.path != "rotation":
            continue
        times, values = raw_samples(track.channel)
        channel = fitted.track(track.target, track.path).channel
        raw = quat.align_hemisphere(quat.normalize(values))
        assert np.degrees(Between(times, raw, rotation=True).detours(channel.evaluate, 400)).max() <= 0.5, (
            track.label
        )


def test_a_rotation_span_that_strays_from_its_slerp_takes_the_slerps_tangents_and_counts_a_corner() -> None:
    """Rotations jumping far from sample to sample: the shared tangents would swing a span of
    two adjacent samples off the slerp between them, so it takes the slerp's own tangents (a
    counted corner)."""
    rng = np.random.default_rng(11)
    times = frame_times(60, 10.0)
    quaternions = quat.align_hemisphere(quat.normalize(rng.normal(size=(60, 4))))
    fitted = fit_rotation_curve(times, quaternions, 0.5, smooth=True, cut_ratio=None)
    channel = fitted.channel
    assert fitted.corners > 0
    assert rotation_fit_errors(channel, times, quaternions, 0.5).max() <= 0.5
    differing = np.any(channel.tangent_in != channel.tangent_out, axis=1)
    assert int(differing.sum()) == fitted.corners and not differing[[0, -1]].any()


# -- clips, report, command ---------------------------------------------------------------------
def test_a_smooth_fit_of_the_walk_keeps_the_bound_and_reports_its_corners() -> None:
    clip = player.load_model(WALK).clip()
    fitted, report = fit_clip(clip, 0.5, 0.5, smooth=True)
    _, default_report = fit_clip(clip, 0.5, 0.5)
    assert report.max_error("units") <= 0.5 and report.max_error("deg") <= 0.5
    assert default_report.keys < report.keys < 0.15 * report.raw_samples  # more keys, still few
    corners = sum(channel.corners for channel in report.channels)
    assert corners < 0.02 * report.keys < sum(channel.corners for channel in default_report.channels)
    for track in clip.tracks:  # re-measured through the runtime sampler's channels
        times, values = raw_samples(track.channel)
        channel = fitted.track(track.target, track.path).channel
        if track.path == "rotation":
            assert rotation_errors(channel, times, values).max() <= 0.5
        else:
            assert vector_errors(channel, times, values).max() <= 0.5
    table = format_report(report)
    assert table.splitlines()[0].split()[-1] == "corners"
    assert report.to_dict()["channels"][0]["corners"] == report.channels[0].corners


@pytest.mark.parametrize("value", ["yes", 1, None])
def test_smooth_must_be_a_bool(value: object) -> None:
    times = frame_times(10)
    with pytest.raises(InvalidArgumentError) as caught:
        fit_vector(times, np.sin(times), 0.1, smooth=value)
    assert caught.value.field == "smooth"
    with pytest.raises(InvalidArgumentError):
        fit_clip(player.load_model(WALK).clip(), 0.5, 0.5, smooth=value)


def test_player_fit_smooth_writes_a_clip_with_one_tangent_per_key(tmp_path: Path) -> None:
    out = tmp_path / "smooth.clip.json"
    sinusoidal = SAMPLES / "bvh" / "sinusoidal.bvh"
    result = subprocess.run(
        [sys.executable, "-m", "player", "fit", str(sinusoidal), "--smooth", "--out", str(out), "--json"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    fitted = player.load_clip(out)
    corners = 0
    for track in fitted.tracks:
        channel = track.channel
        inner = np.reshape(channel.tangent_in, (channel.key_count, -1))[1:-1]
        outer = np.reshape(channel.tangent_out, (channel.key_count, -1))[1:-1]
        corners += int(np.any(inner != outer, axis=1).sum())
    assert corners == sum(channel["corners"] for channel in report["channels"])
    assert report["totals"]["corners"] == corners and report["smooth"] is True
    assert report["totals"]["cuts"] == sum(channel["cuts"] for channel in report["channels"])
    assert report["totals"]["keys"] == sum(t.channel.key_count for t in fitted.tracks)
    raw = player.load_model(sinusoidal).clip()
    default, _ = fit_clip(raw, 0.5, 0.5)
    assert sum(t.channel.key_count for t in fitted.tracks) >= sum(t.channel.key_count for t in default.tracks)


def test_rotation_cuts_stay_in_smooth_fits() -> None:
    rng = np.random.default_rng(5)
    times = frame_times(200, 60.0)
    smooth = smooth_rotations(rng, times, 0.2)
    degrees = 20.0 * np.degrees(quat.angle_between(smooth[:-1], smooth[1:])).max()
    raw = rotation_cuts(smooth, [60, 130], degrees)
    fitted = fit_rotation_curve(times, raw, 0.2, smooth=True)
    assert fitted.cuts == 2 and fitted.corners == 0
    cut_intervals = np.array([60, 130])  # eased across on purpose: not measured against the slerp
    assert (
        rotation_fit_errors(fitted.channel, times, quat.align_hemisphere(raw), 0.2, cut_intervals).max()
        <= 0.2
    )
    channel = fitted.channel
    for cut in (60, 130):  # both keys of the cut are there, with the ease between them
        k = int(np.searchsorted(channel.times, times[cut]))
        assert channel.times[k] == times[cut] and channel.times[k + 1] == times[cut + 1]
        np.testing.assert_array_equal(channel.tangent_out[k], 0.0)
        np.testing.assert_array_equal(channel.tangent_in[k + 1], 0.0)
