"""Fitting between samples: a fitted curve follows the data between its raw samples too (the
source channel of an authored curve, the band between a capture played straight and played
smoothly, the slerp for rotations), and the report says how far it is off there."""

from __future__ import annotations

import json
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

import player
from player import Channel, Clip, InvalidArgumentError, RotationChannel, Track
from player.animation.fitting import fit_clip, fit_rotation, fit_vector, format_report, raw_samples
from player.animation.fitting.curves import fit_vector_curve
from player.animation.fitting.velocities import data_velocities
from player.maths import quaternion as quat

SAMPLES = Path(__file__).resolve().parents[1].parent / "shared" / "samples"
NODES = SAMPLES / "asset-generator" / "Animation_Node"


def dense_errors(source: Clip, fitted: Clip, count: int = 20001) -> dict[str, float]:
    """Each track's largest distance (units or degrees) between source and fit over its range."""
    errors = {}
    for track in source.tracks:
        channel = track.channel
        t = np.linspace(channel.start, channel.end, count)
        fit = fitted.track(track.target, track.path).channel
        want, got = (np.asarray(c.evaluate(t)).reshape(count, -1) for c in (channel, fit))
        if track.path == "rotation":
            errors[track.label] = float(np.degrees(quat.angle_between(want, got)).max())
        else:
            errors[track.label] = float(np.linalg.norm(want - got, axis=1).max())
    return errors


@pytest.mark.parametrize("smooth", [False, True])
@pytest.mark.parametrize("tolerance", [0.5, 0.05, 0.005])
@pytest.mark.parametrize("number", range(6))
def test_authored_curves_are_followed_between_their_samples_and_reported_truly(
    number: int, tolerance: float, smooth: bool
) -> None:
    """The glTF Asset Generator's node animations (linear, step, cubic spline; translation,
    rotation, scale), fitted at each tolerance: the fit stays within it of the source anywhere
    in its range, and the report's error is the true one. Between the 8 points sampled inside
    each source span, a cubic rotation source had been 0.68° off a 0.05° fit that reported
    0.0001°, and a stepped translation 0.099 off a 0.05 fit that reported 0.045."""
    model = player.load_model(NODES / f"Animation_Node_0{number}.gltf")
    source = model.clip()
    fitted, report = fit_clip(source, tolerance, tolerance, smooth=smooth)
    truth = dense_errors(source, fitted)
    for channel in report.channels:
        assert truth[channel.label] <= tolerance * 1.001, channel.label
        assert channel.max_error >= 0.98 * truth[channel.label] - 1e-9, channel.label  # not flattering
    assert report.over_tolerance() == () and report.to_dict()["totals"]["over_tolerance"] == []


def test_a_cubic_rotation_source_is_fitted_with_its_own_keys() -> None:
    """Animation_Node_05 (a CUBICSPLINE rotation with 5 keys): between any two of its samples
    the source is a cubic, which a short span fitted to the source there follows. Held to the
    slerps between its samples instead, the fit took 35 keys and was 0.68° off the source."""
    source = player.load_model(NODES / "Animation_Node_05.gltf").clip()
    fitted, _ = fit_clip(source, 0.05, 0.05)
    assert fitted.tracks[0].channel.key_count == source.tracks[0].channel.key_count == 5
    assert dense_errors(source, fitted)[source.tracks[0].label] < 0.001


def test_a_stepped_source_is_fitted_as_holds() -> None:
    """Animation_Node_03 (a STEP translation, jumps too small at 0.05 to be cuts): each span
    holds its value until the next key (``step`` out rule) exactly, as the source does; a
    ramp across the last interval before each jump had missed the hold by the whole jump."""
    source = player.load_model(NODES / "Animation_Node_03.gltf").clip()
    fitted, report = fit_clip(source, 0.05, 0.05)
    channel = fitted.tracks[0].channel
    assert channel.key_count == source.tracks[0].channel.key_count == 5
    assert list(channel.rule_out[:-1]) == ["step"] * 4
    assert report.channels[0].cuts == 4  # the holds are discontinuities kept sharp
    assert dense_errors(source, fitted)[source.tracks[0].label] == 0.0


def segment_distances(points: np.ndarray, starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
    """Oracle: distance from each point to the segment from ``starts`` to ``ends`` (by projection)."""
    out = np.empty(len(points))
    for i, (p, a, b) in enumerate(zip(points, starts, ends, strict=True)):
        d = b - a
        s = 0.0 if not d.any() else float(np.clip(np.dot(p - a, d) / np.dot(d, d), 0.0, 1.0))
        out[i] = np.linalg.norm(p - (a + s * d))
    return out


@pytest.mark.parametrize("smooth", [False, True])
def test_a_captures_positions_stay_within_the_tolerance_between_samples(smooth: bool) -> None:
    """test_freebvh's hips at 30 fps and 0.05 units: between two samples the fit stays within the
    tolerance of the band between the samples played straight (as the capture plays) and
    played smoothly (the cubic through them with the data's velocities). It had bulged 0.104
    beyond both (0.15 off the straight line) while the report said 0.0496."""
    clip = player.load_model(SAMPLES / "bvh" / "test_freebvh.bvh").clip()
    hips = next(track for track in clip.tracks if track.path == "translation")
    times, values = raw_samples(hips.channel)
    fitted, report = fit_clip(Clip("hips", [hips]), 0.05, 0.5, smooth=smooth)
    fractions = np.linspace(0.0, 1.0, 52)[1:-1]
    inside = (times[:-1, None] + np.diff(times)[:, None] * fractions).reshape(-1)
    straight = np.stack([np.interp(inside, times, values[:, axis]) for axis in range(3)], axis=1)
    velocities = data_velocities(times, values, np.zeros(0, dtype=np.int64))
    smoothly = Channel(
        times, values, rule_in="fixed", rule_out="fixed", tangent_in=velocities, tangent_out=velocities
    )
    band = segment_distances(
        np.asarray(fitted.tracks[0].channel.evaluate(inside)), straight, np.asarray(smoothly.evaluate(inside))
    )
    assert band.max() <= 0.05 + 1e-9
    assert report.channels[0].max_error <= 0.05


def test_a_sampled_cubic_is_not_held_to_the_lines_between_its_samples() -> None:
    """400 samples of a cubic at 1e-6: the cubic itself is within the band (it is the smooth
    reading), so two keys still do; held to the straight lines alone it took all 400."""
    times = np.linspace(-1.0, 2.0, 400)
    values = 0.7 * times**3 - 2.0 * times**2 + 1.5 * times + 0.3
    channel = fit_vector(times, values, 1e-6)
    assert channel.key_count == 2


def test_a_rotation_step_too_small_for_a_cut_is_reported_over_the_tolerance() -> None:
    """A STEP rotation turning 1° at a time (a cut needs 4 tolerances): a cubic rotation
    channel has no hold, so between the sample before each jump and the jump the fit cannot
    follow. The samples themselves stay within the tolerance, and the report says where the
    fit is off and by how much (it had said every rotation was within it)."""
    angles = np.radians([0.0, 1.0, 2.0, 3.0, 1.5])
    keys = quat.from_axis_angle([0.0, 1.0, 0.0], angles)
    source = Clip(
        "steps", [Track("a", "rotation", RotationChannel(np.arange(5.0), keys, interpolation="step"))]
    )
    fitted, report = fit_clip(source, 0.05, 0.5)
    truth = dense_errors(source, fitted, 40001)["a.rotation"]
    assert truth > 0.5 and report.over_tolerance() == report.channels
    assert 0.95 * truth <= report.channels[0].max_error <= truth + 1e-9
    assert "over the tolerance between two samples" in format_report(report)
    assert report.to_dict()["totals"]["over_tolerance"] == ["a.rotation"]
    times, values = raw_samples(source.tracks[0].channel)
    at_samples = quat.angle_between(fitted.tracks[0].channel.evaluate(times), values)
    assert np.degrees(at_samples).max() <= 0.5


def test_fit_vector_and_fit_rotation_follow_a_given_source() -> None:
    """``source=``: between the samples the fit follows it (here a sine sampled at 5 points,
    the line between them 0.2 off it), not the samples' own readings."""
    times = np.linspace(0.0, np.pi, 5)
    channel = fit_vector(times, np.sin(times), 0.001, source=np.sin)
    t = np.linspace(0.0, np.pi, 10001)
    assert np.abs(channel.evaluate(t) - np.sin(t)).max() <= 0.001 * 1.001
    unguided = fit_vector(times, np.sin(times), 0.001)
    assert np.abs(unguided.evaluate(t) - np.sin(t)).max() > 0.001  # the samples alone say less

    def turning(at: np.ndarray) -> np.ndarray:
        return quat.from_axis_angle([0.0, 0.0, 1.0], 2.0 * np.sin(at))

    rotation = fit_rotation(times, turning(times), 0.01, source=turning)
    assert np.degrees(quat.angle_between(rotation.evaluate(t), turning(t))).max() <= 0.01 * 1.001


@pytest.mark.parametrize(
    ("source", "says"),
    [
        (3.0, "must be a function"),
        (lambda at: np.zeros((len(at), 2)), "must give"),
        (lambda at: np.full(len(at), np.nan), "not finite"),
        (lambda at: "text", "no numbers"),
    ],
)
def test_a_bad_source_is_refused_by_name(source: object, says: str) -> None:
    with pytest.raises(InvalidArgumentError, match=says) as raised:
        fit_vector([0.0, 1.0, 2.0], [0.0, 1.0, 0.0], 0.1, source=source)
    assert raised.value.field == "source"


def test_a_source_giving_one_number_for_many_components_is_refused_by_name() -> None:
    """A scalar where (times, D) values are due: for D > 1 its shape () had passed the check and
    a raw ValueError (cannot reshape) came out of the fit."""
    with pytest.raises(InvalidArgumentError, match="must give") as raised:
        fit_vector([0.0, 1.0, 2.0], [[0.0, 0.0], [1.0, 1.0], [0.0, 0.0]], 0.1, source=lambda at: 0.0)
    assert raised.value.field == "source"
    with pytest.raises(InvalidArgumentError, match="must give") as raised:
        fit_rotation([0.0, 1.0], [[0, 0, 0, 1], [0, 0, 0, 1]], 0.1, source=lambda at: 1.0)
    assert raised.value.field == "source"


def test_a_rotation_source_of_zero_quaternions_is_refused_by_name() -> None:
    with pytest.raises(InvalidArgumentError, match="zero length") as raised:
        fit_rotation([0.0, 1.0], [[0, 0, 0, 1], [0, 0, 0, 1]], 0.1, source=lambda at: np.zeros((len(at), 4)))
    assert raised.value.field == "source"


def test_the_cli_reports_channels_over_the_tolerance(tmp_path: Path) -> None:
    """``player fit --json`` lists them (``totals.over_tolerance``), and its table says so."""
    angles = np.radians([0.0, 1.0, 2.0, 3.0, 1.5])
    keys = quat.from_axis_angle([0.0, 1.0, 0.0], angles)
    clip = Clip(
        "steps", [Track("a", "rotation", RotationChannel(np.arange(5.0), keys, interpolation="step"))]
    )
    path = tmp_path / "steps.clip.json"
    player.save_clip(clip, path)
    out = tmp_path / "fit.clip.json"
    table = subprocess.run(
        [sys.executable, "-m", "player", "fit", str(path), "--out", str(out)],
        capture_output=True,
        text=True,
        check=True,
    )
    assert (
        "over the tolerance between two samples, where one span cannot follow the data: a.rotation"
        in table.stdout
    )
    listed = subprocess.run(
        [sys.executable, "-m", "player", "fit", str(path), "--out", str(out), "--json", "--force"],
        capture_output=True,
        text=True,
        check=True,
    )
    assert json.loads(listed.stdout)["totals"]["over_tolerance"] == ["a.rotation"]


def test_fit_clip_reports_its_progress_in_raw_samples() -> None:
    """``progress(done, total)``: before the first channel, then after each, up to the total."""
    clip = player.load_model(SAMPLES / "bvh" / "test_freebvh.bvh").clip()
    calls: list[tuple[int, int]] = []
    _, report = fit_clip(clip, 0.5, 0.5, progress=lambda done, total: calls.append((done, total)))
    sizes = [channel.raw_samples for channel in report.channels]
    assert calls == [(int(sum(sizes[:k])), sum(sizes)) for k in range(len(sizes) + 1)]
    with pytest.raises(InvalidArgumentError) as raised:
        fit_clip(clip, 0.5, 0.5, progress="yes")
    assert raised.value.field == "progress"


def test_fit_clip_checks_every_channels_samples_before_fitting_any() -> None:
    """A bad last channel is refused, by name, before the first is fitted (and before a
    progress callback hears of any work): behind a long capture it had been refused only once
    the rest was fitted, after the CLI's progress bar had drawn."""
    times = np.arange(5.0) / 30.0  # a capture's rate: the keys are the samples
    good = Channel(times, np.zeros((5, 3)), rule_in="linear", rule_out="linear")
    bad = Channel(
        times, np.array([[0.0, 0.0, 0.0]] * 4 + [[1e200, 0.0, 0.0]]), rule_in="linear", rule_out="linear"
    )
    clip = Clip("late", [Track("a", "translation", good), Track("b", "translation", bad)])
    calls: list[tuple[int, int]] = []
    with pytest.raises(InvalidArgumentError, match=r"^b\.translation: values beyond") as raised:
        fit_clip(clip, 0.5, 0.5, progress=lambda done, total: calls.append((done, total)))
    assert raised.value.field == "values" and raised.value.key == 4
    assert calls == []


def within_or_reported(source: Clip, fitted: Clip, report: object, share: float = 0.98) -> None:
    """Every channel is within its tolerance of the source everywhere in its range or listed
    over it, and its reported error is the true one (at least ``share`` of it)."""
    truth = dense_errors(source, fitted, 40001)
    listed = {channel.label for channel in report.over_tolerance()}
    limits = {"units": report.tolerance, "deg": report.angle_tolerance}
    for channel in report.channels:
        assert truth[channel.label] <= 1.001 * limits[channel.unit] or channel.label in listed, channel.label
        assert channel.max_error >= share * truth[channel.label] - 1e-12, channel.label


def test_a_sources_corners_between_the_samples_of_a_rate_grid_are_measured() -> None:
    """``fit_clip(rate=)``: a linear source's corners (its keys) fall between the grid's samples,
    where evenly spaced points step over them: the report said 0.0382 where the fit was 0.0464
    off, and a Khronos sample's rotation was 0.0517° off at 0.05° while listed as within it."""
    times = np.array([0.0, 0.5, 1.0, 1.5, 2.0])
    values = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 0.0]])
    keys = quat.from_axis_angle([0.0, 0.0, 1.0], np.radians([0.0, 40.0, 0.0, 40.0, 0.0]))
    source = Clip(
        "corners",
        [
            Track("a", "translation", Channel(times, values, rule_in="linear", rule_out="linear")),
            Track("a", "rotation", RotationChannel(times, keys, interpolation="slerp")),
        ],
    )
    for rate in (2.5, 7.0):
        fitted, report = fit_clip(source, 0.05, 0.5, rate=rate)
        within_or_reported(source, fitted, report)


def test_a_cut_is_measured_where_a_source_says_what_its_interval_does() -> None:
    """A ``step_next`` source jumps just after its key, and a fast authored move between two
    samples of a ``rate`` grid is taken for a cut: its interval had not been measured, so the
    fit was 1.0 and 0.74 off while the report said 0 and listed nothing. Following a source, a
    cut takes the closest of its holds and the two-sample fits, and is measured like any span:
    the ``step_next`` source, which neither a hold of the first value nor a curve could follow
    (1.0 off, reported), is fitted with its own jumps."""
    times = np.array([0.0, 0.5, 1.0, 1.5, 2.0])
    values = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 0.0]])
    stepped = Clip("next", [Track("a", "translation", Channel(times, values, rule_out="step_next"))])
    fitted, report = fit_clip(stepped, 0.05, 0.5)
    within_or_reported(stepped, fitted, report)
    assert report.over_tolerance() == ()
    channel = fitted.track("a", "translation").channel
    np.testing.assert_array_equal(channel.times, times)  # its own keys: each jump is one key
    assert list(channel.rule_out[:-1]) == ["step_next"] * 4
    dense = np.linspace(0.0, 2.0, 2001)
    assert np.abs(channel.evaluate(dense) - stepped.tracks[0].channel.evaluate(dense)).max() == 0.0
    move = Channel([0.0, 1.0, 1.05, 2.0], [[0.0] * 3, [0.0] * 3, [1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    fast = Clip("fast", [Track("a", "translation", move)])
    for smooth in (False, True):
        fitted, report = fit_clip(fast, 0.01, 0.5, rate=30.0, smooth=smooth)
        within_or_reported(fast, fitted, report)
        assert report.over_tolerance() == ()
        # Followed by a curve, the move is no cut kept sharp: it had been counted as two.
        assert (
            report.channels[0].cuts == 0
            and fitted.track("a", "translation").channel.rule_out.count("step") == 0
        )


@pytest.mark.parametrize("rule", ["step", "step_next"])
def test_a_source_that_steps_keeps_its_own_keys(rule: str) -> None:
    """Sampled at a rate, each jump of a stepped source is taken for a cut, whose own span had
    cost a key more than the source has (a hold, then the cut's interval): neighbouring spans
    that hold one value are joined, the same curve in fewer keys."""
    times = np.array([0.0, 0.5, 1.0, 2.0])
    values = np.array([[0.0, 1.0, 0.0], [2.0, 1.0, 0.0], [2.0, -3.0, 0.0], [5.0, 5.0, 1.0]])
    source = Clip("s", [Track("a", "translation", Channel(times, values, rule_out=rule))])
    fitted, report = fit_clip(source, 0.001, 0.5, rate=30.0)
    channel = fitted.track("a", "translation").channel
    np.testing.assert_array_equal(channel.times, times)
    assert list(channel.rule_out[:-1]) == [rule] * 3 and report.over_tolerance() == ()
    dense = np.linspace(-0.5, 2.5, 3001)
    assert np.abs(channel.evaluate(dense) - source.tracks[0].channel.evaluate(dense)).max() == 0.0


def test_a_captured_jump_between_holds_takes_one_key_at_the_jump() -> None:
    """A capture that holds, jumps between two samples and holds again: the hold up to the cut
    and the cut's own span had been two spans (keys at 0, 9, 10 and 19); joined, the one hold
    jumps at sample 10, exactly as the samples played straight do."""
    times = np.arange(20) / 30.0
    values = np.where(np.arange(20) < 10, 0.0, 1.0)[:, None] * np.array([1.0, -2.0, 0.5])
    fitted = fit_vector_curve(times, values, 0.01)
    np.testing.assert_array_equal(fitted.channel.times, times[[0, 10, 19]])
    assert fitted.channel.rule_out[0] == "step" and fitted.cuts == 1
    dense = np.linspace(0.0, times[-1], 1901)
    expected = np.where(dense < times[10], 0.0, 1.0)[:, None] * np.array([1.0, -2.0, 0.5])
    assert np.abs(fitted.channel.evaluate(dense) - expected).max() == 0.0


@pytest.mark.parametrize("smooth", [False, True])
def test_a_source_that_jumps_after_some_keys_and_holds_at_others(smooth: bool) -> None:
    """Holds of either kind in one channel, beside smooth spans: each span takes the rule that
    follows its source (``step`` where it holds the key, ``step_next`` where it jumps to the
    next one at once), and the fit is exact between the samples, not only at them."""
    times = np.arange(7.0)
    values = np.array([0.0, 2.0, 2.5, 3.0, -1.0, 4.0, 4.0])
    rules = ["step_next", "linear", "linear", "step", "step_next", "linear", "linear"]
    source = Channel(times, values, rule_in="linear", rule_out=rules)
    channel = fit_vector(times, values, 0.01, smooth=smooth, source=source.evaluate, knots=times)
    dense = np.linspace(0.0, 6.0, 6001)
    assert np.abs(channel.evaluate(dense) - source.evaluate(dense)).max() <= 0.01
    kept = {float(t): rule for t, rule in zip(channel.times, channel.rule_out, strict=True)}
    assert kept[0.0] == "step_next" and kept[3.0] == "step" and kept[4.0] == "step_next"


@pytest.mark.parametrize("smooth", [False, True])
def test_samples_one_float_step_apart_with_a_source(smooth: bool) -> None:
    """Two samples a float64 step apart: the source's points inside their interval round onto
    the samples' times, which had made a singular system (a raw LinAlgError) and a warning."""
    times = np.array([1.0, np.nextafter(1.0, 2.0), 2.0, 3.0])
    values = np.array([0.0, 0.0001, 1.0, 2.0])

    def source(at: np.ndarray) -> np.ndarray:
        return np.interp(at, times, values)

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        channel = fit_vector(times, values, 0.01, smooth=smooth, source=source)
        angles = quat.from_axis_angle([0.0, 0.0, 1.0], values)
        turning = lambda at: quat.from_axis_angle([0.0, 0.0, 1.0], source(at))  # noqa: E731
        rotation = fit_rotation(times, angles, 0.01, smooth=smooth, source=turning)
    assert np.abs(channel.evaluate(times) - values).max() <= 0.01
    assert np.degrees(quat.angle_between(rotation.evaluate(times), angles)).max() <= 0.01


@pytest.mark.parametrize(
    ("source", "says"),
    [
        (lambda at: np.sin(at) + 1j, "complex"),
        (lambda at: at > 0.5, "booleans"),
        (lambda at: np.full(len(at), 1e200), "beyond"),
    ],
)
def test_a_source_gives_real_numbers_of_a_fittable_size(source: object, says: str) -> None:
    """As for the samples: no complex numbers (numpy dropped the imaginary part with a
    ComplexWarning), no booleans, nothing beyond ±1e100 (an overflow warning)."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(InvalidArgumentError, match=says) as raised:
            fit_vector([0.0, 1.0, 2.0], [0.0, 1.0, 0.0], 0.1, source=source)
    assert raised.value.field == "source"


def test_a_tiny_source_quaternion_is_scaled_not_refused() -> None:
    """1e-170 long: its squares underflow, but it is a rotation (raw samples that short are
    scaled too); it had been refused as of zero length."""
    times = np.linspace(0.0, 1.0, 5)

    def source(at: np.ndarray) -> np.ndarray:
        return 1e-170 * quat.from_axis_angle([0.0, 0.0, 1.0], at)

    rotation = fit_rotation(times, source(times) * 1e170, 0.01, source=source)
    t = np.linspace(0.0, 1.0, 1001)
    assert np.degrees(quat.angle_between(rotation.evaluate(t), source(t) * 1e170)).max() <= 0.01 * 1.001


def test_a_hold_is_measured_as_the_curves_it_competes_with_are() -> None:
    """Two samples of a source that holds, with a narrow spike between the 9 points a span is
    measured at but on one of the verification's 24: the hold had been measured at the 9 alone
    and claimed 0 while the curves beside it were measured at the 24 and 240 too."""
    from player.animation.fitting.between import Between
    from player.animation.fitting.spans import fit_vector_span

    def source(at: np.ndarray) -> np.ndarray:
        spike = 0.3 * (np.abs(at - 0.52) < 0.005)
        return np.where(at < 1.0, spike, 1.0)[:, None]

    times, values = np.array([0.0, 1.0, 2.0]), np.array([[0.0], [1.0], [1.0]])
    fit = fit_vector_span(times, values, 0, 1, 0.05, Between(times, values, rotation=False, source=source))
    assert fit.step and fit.max_error >= 0.29


def test_quaternion_angles_are_numpy_s_to_the_bit() -> None:
    """The compiled angle measure gives the numpy formula's bits (so fits keep their keys):
    random points of any length, near and opposite the samples, zero-length and NaN rows, and
    one sample broadcast against many points."""
    from player.animation.fitting.between import quaternion_angles

    def numpy_angles(curve: np.ndarray, samples: np.ndarray) -> np.ndarray:
        lengths = np.linalg.norm(curve, axis=1, keepdims=True)
        unit = curve / np.where(lengths == 0.0, 1.0, lengths)
        diff = np.linalg.norm(unit - samples, axis=1)
        summ = np.linalg.norm(unit + samples, axis=1)
        angles = 4.0 * np.arctan2(np.minimum(diff, summ), np.maximum(diff, summ))
        return np.where(lengths[:, 0] == 0.0, np.pi, angles)

    rng = np.random.default_rng(7)
    samples = quat.normalize(rng.normal(size=(20_000, 4)))
    near = samples + rng.normal(size=samples.shape) * 1e-9
    for curve in (rng.normal(size=samples.shape) * 1e-3, rng.normal(size=samples.shape) * 1e3, near, -near):
        np.testing.assert_array_equal(quaternion_angles(curve, samples), numpy_angles(curve, samples))
    odd = np.array(
        [[0.0, 0.0, 0.0, 0.0], [np.nan, 0.0, 0.0, 1.0], [1e-200, 0.0, 0.0, 0.0], [0.0, 0.6, 0.0, 0.8]]
    )
    one = samples[0]
    np.testing.assert_array_equal(quaternion_angles(odd, one), numpy_angles(odd, one))
    assert quaternion_angles(odd, one)[0] == np.pi
