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
