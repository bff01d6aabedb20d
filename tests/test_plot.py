"""Curve plots: real PNGs with keys, handles and shaded extrapolation; deterministic output."""

from __future__ import annotations

from pathlib import Path

import matplotlib.image as mpimg
import numpy as np
import pytest

import player
from player import Channel, Clip, InvalidArgumentError, Track
from player.apps.cli import main
from player.apps.plot import MAX_PANELS, plot_fit, plot_tracks, select_tracks

SHADE = np.array([0.85, 0.85, 0.85])


def _read(path: Path) -> np.ndarray:
    return mpimg.imread(path)[..., :3]


def test_plot_shows_shaded_extrapolation_on_both_sides(tmp_path: Path) -> None:
    channel = Channel([0.0, 1.0, 2.0], [0.0, 1.0, 0.0], pre="cycle", post="bounce")
    out = plot_tracks([Track("n", "x", channel)], tmp_path / "plot.png")
    image = _read(out)
    height, width = image.shape[:2]
    assert (width, height) == (1000, 240)
    grey = np.all(np.abs(image[height // 2] - (SHADE * 0.6 + 0.4)) < 0.05, axis=-1)  # 0.85 grey, alpha 0.6
    columns = np.flatnonzero(grey)
    runs = [run for run in np.split(columns, np.flatnonzero(np.diff(columns) > 1) + 1) if len(run) > 20]
    assert runs, "no shaded band"
    middle = width // 2
    assert min(run[0] for run in runs) < middle - 200  # a band on the left (pre) ...
    assert max(run[-1] for run in runs) > middle + 200  # ... and one on the right (post)
    assert all(
        not (run[0] < middle < run[-1]) for run in runs
    )  # none over the keyed range (grid lines are 1 px)


def test_plot_is_deterministic(tmp_path: Path, wave_clip_path: Path) -> None:
    clip = player.load_clip(wave_clip_path)
    first = plot_tracks(clip.tracks, tmp_path / "a.png").read_bytes()
    second = plot_tracks(clip.tracks, tmp_path / "b.png").read_bytes()
    assert first == second


def test_key_and_handle_markers_are_drawn(tmp_path: Path) -> None:
    flat = Channel([0.0, 1.0], [0.0, 0.0], rule_in="constant", rule_out="constant")
    sloped = Channel([0.0, 1.0], [0.0, 0.0], tangent_in=[3.0, 3.0], tangent_out=[3.0, 3.0])
    plain, handles = (
        _read(plot_tracks([Track("n", "x", c)], tmp_path / f"{i}.png")) for i, c in enumerate([flat, sloped])
    )
    assert np.abs(plain - handles).max() > 0.5  # the sloped handles change the picture


def test_plot_fit_draws_raw_samples_and_error(tmp_path: Path) -> None:
    times = np.linspace(0, 1, 50)
    raw = np.sin(times * 6)
    fitted = Track("n", "x", Channel([0.0, 0.5, 1.0], np.sin(np.array([0.0, 3.0, 6.0]))))
    out = plot_fit([("n/x", times, raw)], [fitted], tmp_path / "fit.png")
    image = _read(out)
    red = np.all(np.abs(image - np.array([0.84, 0.15, 0.16])) < 0.08, axis=-1)  # tab:red error line
    assert red.sum() > 100


def test_channel_selection_and_limits(wave_clip_path: Path) -> None:
    clip = player.load_clip(wave_clip_path)
    assert [t.path for t in select_tracks(clip.tracks, "head/blink")] == ["blink"]
    assert [t.target for t in select_tracks(clip.tracks, "upper_arm.R/rotation")] == ["upper_arm.R"]
    with pytest.raises(InvalidArgumentError, match="no channel"):
        select_tracks(clip.tracks, "head/nod")
    many = Clip("many", [Track(f"n{i}", "x", Channel([0.0], [1.0])) for i in range(MAX_PANELS + 1)])
    with pytest.raises(InvalidArgumentError, match="too many"):
        plot_tracks(many.tracks, "unused.png")


def test_cli_plot(tmp_path: Path, wave_clip_path: Path, capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "wave.png"
    assert main(["plot", str(wave_clip_path), "--channel", "root/translation", "--out", str(out)]) == 0
    assert _read(out).shape[0] > 100
    assert main(["plot", str(wave_clip_path), "--channel", "nope/x", "--out", str(out), "--force"]) == 2
    assert "no channel" in capsys.readouterr().err


def _figure(monkeypatch: pytest.MonkeyPatch, draw):
    """The matplotlib figure a plot call makes, laid out as it would be saved (kept instead)."""
    from player.apps import plot

    kept = []

    def keep(plt, figure, out, overwrite=True, write=None):
        figure.canvas.draw()
        kept.append(figure)
        return Path(out)

    monkeypatch.setattr(plot, "_save", keep)
    draw()
    return kept[-1]


def _figure_lines(monkeypatch: pytest.MonkeyPatch, draw) -> list:
    """The matplotlib lines a plot call draws."""
    figure = _figure(monkeypatch, draw)
    lines = [line for axes in figure.axes for line in axes.get_lines()]
    figure.clf()
    return lines


def test_rotation_key_markers_sit_on_the_drawn_curve(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    """A wheel turning 360 degrees in 60-degree keys, cycling: the curve enters the first key on
    the opposite sign to the keys aligned on their own (its marker was 2.0 off the curve)."""
    angles = np.radians(np.arange(0, 361, 60))
    keys = np.stack(
        [np.zeros_like(angles), np.zeros_like(angles), np.sin(angles / 2), np.cos(angles / 2)], axis=1
    )
    wheel = player.RotationChannel(np.arange(7.0), keys, pre="cycle")
    lines = _figure_lines(
        monkeypatch, lambda: plot_tracks([Track("w", "rotation", wheel)], tmp_path / "w.png")
    )
    curves = [line for line in lines if line.get_linestyle() == "-" and len(line.get_xdata()) > 100]
    markers = [line for line in lines if line.get_marker() == "o"]
    assert len(curves) == len(markers) == 4
    for curve, marker in zip(curves, markers, strict=True):
        at = np.searchsorted(curve.get_xdata(), marker.get_xdata())
        np.testing.assert_allclose(curve.get_ydata()[at], marker.get_ydata(), atol=1e-12)


def test_cubic_rotation_handles_follow_the_normalized_curve(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    """The drawn curve is the normalized cubic: a handle's slope is the tangent less its part
    along the key (a raw tangent with a large w part pointed far off the curve)."""
    keys = np.array([[0, 0, 0, 1], [0, 0, 0.6, 0.8]])
    tangent = np.array([[0, 0, 0.5, 3.0], [0, 0, 0.5, 3.0]])  # w part: only changes the length
    cubic = player.RotationChannel(
        [0.0, 1.0], keys, interpolation="cubic", tangent_in=tangent, tangent_out=tangent
    )
    lines = _figure_lines(
        monkeypatch, lambda: plot_tracks([Track("c", "rotation", cubic)], tmp_path / "c.png")
    )
    curve_w = [line for line in lines if line.get_linestyle() == "-" and len(line.get_xdata()) > 100][3]
    handles = [
        line for line in lines if len(line.get_xdata()) == 2 and line.get_color() == curve_w.get_color()
    ]
    t, w = curve_w.get_xdata(), curve_w.get_ydata()
    first = np.searchsorted(t, 0.0)
    curve_slope = (w[first + 1] - w[first]) / (t[first + 1] - t[first])
    out_handle = next(h for h in handles if h.get_xdata()[0] == 0.0 and h.get_xdata()[1] > 0.0)
    handle_slope = np.diff(out_handle.get_ydata())[0] / np.diff(out_handle.get_xdata())[0]
    assert handle_slope == pytest.approx(curve_slope, abs=0.05)


def test_a_key_far_out_in_time_still_gets_a_window(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    far = Channel([1e17], [2.0], pre="linear", post="linear")
    lines = _figure_lines(monkeypatch, lambda: plot_tracks([Track("n", "x", far)], tmp_path / "far.png"))
    times = lines[0].get_xdata()
    assert times.max() - times.min() > 0  # before: ±5e-4 s around 1e17 rounded to one time


def test_every_panel_shows_the_clip_window(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Each panel had its own range: a track ending at 1.5 s of a 1.9 s clip never showed its
    last 0.4 s, and a one-key channel spanned a millisecond."""
    tracks = [
        Track("a", "x", Channel([0.0, 1.5], [0.0, 1.0])),
        Track("b", "x", Channel([0.5], [2.0])),
        Track("c", "x", Channel([0.2, 1.9], [1.0, 0.0])),
    ]
    figure = _figure(monkeypatch, lambda: plot_tracks(tracks, tmp_path / "p.png", clip_range=(0.0, 1.9)))
    limits = {tuple(axes.get_xlim()) for axes in figure.axes}
    assert len(limits) == 1
    low, high = limits.pop()
    assert low < 0.0 and high > 1.9


def test_the_title_sits_above_the_first_panel(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, wave_clip_path: Path
) -> None:
    """On tall figures the title was drawn inside the first panel, over its curves."""
    clip = player.load_clip(wave_clip_path)
    tracks = [Track(f"n{i}", "x", clip.tracks[0].channel) for i in range(15)]
    figure = _figure(monkeypatch, lambda: plot_tracks(tracks, tmp_path / "p.png", title="a title"))
    renderer = figure._get_renderer()
    title = figure._suptitle.get_window_extent(renderer)
    first = figure.axes[0].get_tightbbox(renderer)
    assert title.y0 >= first.y1 - 1


def test_end_handles_only_where_linear_extrapolation_follows_them(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The last key's out handle pointed into a flat 'post: constant' (and the first key's in
    handle into 'pre'): they shape nothing there."""

    def handle_ends(pre: str, post: str) -> list[float]:
        channel = Channel(
            [0.0, 1.0], [0.0, 1.0], tangent_in=[3.0, 3.0], tangent_out=[3.0, 3.0], pre=pre, post=post
        )
        lines = _figure_lines(
            monkeypatch, lambda: plot_tracks([Track("n", "x", channel)], tmp_path / "p.png")
        )
        return sorted(float(line.get_xdata()[0]) for line in lines if line.get_marker() == "s")

    inside = handle_ends("constant", "constant")
    assert inside and all(0.0 < t < 1.0 for t in inside)
    both = handle_ends("linear", "linear")
    assert min(both) < 0.0 and max(both) > 1.0


def test_a_dense_capture_leaves_the_fitted_curves_visible(tmp_path: Path) -> None:
    """1 000 raw samples drawn as rings merged into a black band over the fit (the walk's
    fitted rotation showed no colour): dense ones are a grey band under it, and many keys get
    smaller dots."""
    times = np.linspace(0.0, 8.0, 1000)
    raw = np.stack([np.sin(times * 3), np.cos(times * 2)], axis=1) * 0.2
    raw += np.random.default_rng(4).normal(0.0, 0.004, raw.shape)  # capture noise: many keys
    fitted = player.animation.fitting.fit_vector(times, raw, 0.004)
    assert fitted.key_count > 100
    image = _read(plot_fit([("n/xy", times, raw)], [Track("n", "xy", fitted)], tmp_path / "fit.png"))
    panel = image[: int(image.shape[0] * 0.7)]  # the curves' panel, above the error's
    for color in ((0.12, 0.47, 0.71), (1.0, 0.5, 0.05)):  # tab:blue and tab:orange: x and y
        shown = np.all(np.abs(panel - np.array(color)) < 0.1, axis=-1)
        assert shown.sum() > 400, color  # rings over it: 54 and 5 pixels
    grey = np.all(np.abs(panel - 0.6 * 0.6 - 0.4) < 0.04, axis=-1)  # the band: 0.6 grey at alpha 0.6
    assert grey.sum() > 2500


def test_fit_plot_labels_the_raw_samples(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    times = np.linspace(0, 1, 20)
    fitted = Track("n", "x", Channel([0.0, 1.0], [0.0, 1.0]))
    figure = _figure(monkeypatch, lambda: plot_fit([("n/x", times, times)], [fitted], tmp_path / "f.png"))
    labels = [text.get_text() for text in figure.axes[0].get_legend().get_texts()]
    assert labels == ["fit value", "raw samples"]


def test_fitting_a_clip_file_follows_its_step_keys(tmp_path: Path, wave_clip_path: Path) -> None:
    """From its keys alone the blink (0, then 1 from 1.8 s, step keys) became a ramp with
    tangents ±10.6 that reached 5.01 at 0.95 s, and the report said 1e-15."""
    from player.animation.fitting import fit_clip

    source = player.load_clip(wave_clip_path)
    blink = Clip("blink", [source.track("head", "blink")])
    fitted, report = fit_clip(blink, 0.01, 0.5)
    times = np.linspace(0.0, 1.9, 3801)
    error = np.abs(fitted.tracks[0].channel.evaluate(times) - blink.tracks[0].channel.evaluate(times))
    assert error.max() <= 0.01 and report.channels[0].raw_samples > 3


def test_a_channel_of_many_components_draws_its_first_ones(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    """Every component was drawn: a 1 MB clip of 100 000-component keys filled 10 GB. The first
    MAX_COMPONENTS are drawn, as the same curves as in the whole channel, and the title says so."""
    from player.apps.plot import MAX_COMPONENTS

    rng = np.random.default_rng(3)
    wide = Channel([0.0, 1.0, 2.5], rng.normal(size=(3, 40)), rule_out=["smooth", "clamped", "linear"])
    figure = _figure(monkeypatch, lambda: plot_tracks([Track("face", "weights", wide)], tmp_path / "w.png"))
    axes = figure.axes[0]
    assert axes.get_title(loc="left").endswith(f"(3 keys, the first {MAX_COMPONENTS} of 40 components)")
    curves = [
        line for line in axes.get_lines() if line.get_linestyle() == "-" and len(line.get_xdata()) > 100
    ]
    assert len(curves) == MAX_COMPONENTS
    for component, curve in enumerate(curves):
        np.testing.assert_allclose(
            curve.get_ydata(), wide.evaluate(curve.get_xdata())[:, component], rtol=0, atol=1e-12
        )
    figure.clf()


def test_plot_errors_name_the_file_in_one_line(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    """An empty clip, a time range the axes cannot hold (numpy and matplotlib warnings came first)
    and an unknown --channel: one line naming the file."""
    import json

    empty = tmp_path / "empty.clip.json"
    empty.write_text(json.dumps({"format": "player.clip", "version": 1, "channels": []}))
    far = tmp_path / "far.clip.json"
    channel = {"target": "a", "path": "x", "keys": [{"time": 0, "value": 1}, {"time": 1, "value": 2}]}
    far.write_text(
        json.dumps({"format": "player.clip", "version": 1, "start": -1e308, "channels": [channel]})
    )
    for path, extra, reason in (
        (empty, [], "nothing to plot: the clip has no channels"),
        (far, [], "the time range [-1e+308, 1] is too large to plot"),
        (far, ["--channel", "b/x"], "no channel 'b/x' (channels: a/x)"),
    ):
        assert main(["plot", str(path), *extra, "--out", str(tmp_path / "p.png")]) == 2
        error = capsys.readouterr().err
        assert error.startswith(f"player: error: {path}: {reason}") and error.count("\n") == 1, error
    assert not (tmp_path / "p.png").exists()


def test_cubic_rotation_end_handles_follow_linear_extrapolation(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A cubic rotation's linear extrapolation follows the first key's in tangent and the last
    key's out tangent, as a vector channel's does: their handles are drawn into it, along the
    curve drawn there; where velocity_pre/velocity_post is given instead, none is drawn there
    (it would point away from the extrapolated curve)."""
    keys = np.array([[0, 0, 0, 1], [0, 0, 0.7071068, 0.7071068]])

    def cubic(**velocities: object) -> player.RotationChannel:
        return player.RotationChannel(
            [0.0, 1.0],
            keys,
            interpolation="cubic",
            tangent_in=[[0, 0, 2, 0], [0, 0, 0.5, 0]],
            tangent_out=[[0, 0, 0.5, 0], [0, 0, -1, 0]],
            pre="linear",
            post="linear",
            **velocities,
        )

    def handles(channel: player.RotationChannel) -> list:
        """The handles' strokes: two points, from a key to a third of a span off it."""
        lines = _figure_lines(
            monkeypatch, lambda: plot_tracks([Track("a", "rotation", channel)], tmp_path / "r.png")
        )
        return [line for line in lines if len(line.get_xdata()) == 2 and line.get_xdata()[0] in (0.0, 1.0)]

    drawn = handles(cubic())
    outside = [line for line in drawn if not 0.0 <= float(line.get_xdata()[1]) <= 1.0]
    assert len(outside) == 8  # both ends, four components each
    channel = cubic()
    for key_time, h in ((0.0, -1e-6), (1.0, 1e-6)):
        ends = [line for line in outside if line.get_xdata()[0] == key_time]
        drawn_slopes = [np.diff(line.get_ydata())[0] / np.diff(line.get_xdata())[0] for line in ends]
        curve_slopes = (channel.evaluate(key_time + h) - channel.evaluate(key_time)) / h
        np.testing.assert_allclose(sorted(drawn_slopes), sorted(curve_slopes), atol=1e-4)
        assert np.ptp(curve_slopes) > 0.1
    given = handles(cubic(velocity_pre=[0, 0, 1], velocity_post=[0, 0, 1]))
    assert given and all(0.0 <= float(line.get_xdata()[1]) <= 1.0 for line in given)
