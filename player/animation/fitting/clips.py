"""Fitting whole clips: every track's raw samples refitted as few keys, with a per-channel report."""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np

from player.animation.baking import bake_samples, bake_times, keep_linear_slopes
from player.animation.channel import Channel
from player.animation.clip import ROTATION, Clip, Track
from player.animation.fitting.between import interval_points
from player.animation.fitting.curves import CUT_RATIO, fit_rotation_curve, fit_vector_curve
from player.animation.fitting.inputs import (
    optional_function,
    optional_ratio,
    positive,
    sample_times,
    sample_values,
    unit_quaternions,
)
from player.animation.rotation_channel import RotationChannel
from player.errors import InvalidArgumentError
from player.maths.numbers import flag

UNITS, DEGREES = "units", "deg"


@dataclass(frozen=True)
class ChannelFitReport:
    """One channel's fit: raw samples in, keys kept, max and RMS error (``unit``: units or deg)."""

    target: str
    path: str
    raw_samples: int
    keys: int
    max_error: float
    rms_error: float
    unit: str
    cuts: int = 0
    corners: int = 0

    @property
    def label(self) -> str:
        """``target.path``."""
        return f"{self.target}.{self.path}"

    @property
    def kept_fraction(self) -> float:
        """Keys kept per raw sample."""
        return self.keys / self.raw_samples

    def to_dict(self) -> dict[str, object]:
        """Plain-JSON form."""
        return {
            "target": self.target,
            "path": self.path,
            "unit": self.unit,
            "raw_samples": self.raw_samples,
            "keys": self.keys,
            "kept_fraction": self.kept_fraction,
            "max_error": self.max_error,
            "rms_error": self.rms_error,
            "cuts": self.cuts,
            "corners": self.corners,
        }


@dataclass(frozen=True)
class FitReport:
    """Per-channel fit reports and the totals over them (errors totalled per unit)."""

    channels: tuple[ChannelFitReport, ...]
    tolerance: float
    angle_tolerance: float
    #: Whether the fit was smooth (one tangent per key).
    smooth: bool = False

    @property
    def raw_samples(self) -> int:
        """Raw samples over all channels."""
        return sum(channel.raw_samples for channel in self.channels)

    @property
    def keys(self) -> int:
        """Keys kept over all channels."""
        return sum(channel.keys for channel in self.channels)

    @property
    def kept_fraction(self) -> float:
        """Keys kept per raw sample over all channels (0 for an empty clip)."""
        return self.keys / self.raw_samples if self.raw_samples else 0.0

    def channels_in(self, unit: str) -> list[ChannelFitReport]:
        """The channels whose errors are measured in ``unit`` (``units`` or ``deg``)."""
        if unit not in (UNITS, DEGREES):
            raise InvalidArgumentError(f"unit must be {UNITS!r} or {DEGREES!r}, got {unit!r}", field="unit")
        return [channel for channel in self.channels if channel.unit == unit]

    def max_error(self, unit: str) -> float:
        """Largest error of the channels measured in ``unit`` (0 when there are none)."""
        return max((channel.max_error for channel in self.channels_in(unit)), default=0.0)

    def rms_error(self, unit: str) -> float:
        """RMS error over every raw sample of the channels measured in ``unit``."""
        chosen = self.channels_in(unit)
        samples = sum(channel.raw_samples for channel in chosen)
        if samples == 0:
            return 0.0
        return math.sqrt(sum(channel.raw_samples * channel.rms_error**2 for channel in chosen) / samples)

    def over_tolerance(self) -> tuple[ChannelFitReport, ...]:
        """Channels whose error is over their tolerance: only ever between two samples, where
        one span cannot follow the source (a rotation stepping by less than a cut, a
        ``step_next`` jump, a source bending several times between two samples of a grid)."""
        limits = {UNITS: self.tolerance, DEGREES: self.angle_tolerance}
        return tuple(channel for channel in self.channels if channel.max_error > limits[channel.unit])

    def to_dict(self) -> dict[str, object]:
        """Plain-JSON form: tolerances, channels and totals."""
        totals: dict[str, object] = {
            "raw_samples": self.raw_samples,
            "keys": self.keys,
            "kept_fraction": self.kept_fraction,
            "cuts": sum(channel.cuts for channel in self.channels),
            "corners": sum(channel.corners for channel in self.channels),
            "over_tolerance": [channel.label for channel in self.over_tolerance()],
        }
        for unit in (UNITS, DEGREES):
            totals[unit] = {"max_error": self.max_error(unit), "rms_error": self.rms_error(unit)}
        return {
            "tolerance": self.tolerance,
            "angle_tolerance": self.angle_tolerance,
            "smooth": self.smooth,
            "channels": [channel.to_dict() for channel in self.channels],
            "totals": totals,
        }


def format_report(report: FitReport) -> str:
    """A readable table: one row per channel, then the totals per unit and overall."""
    rows = [
        (
            c.label,
            c.unit,
            str(c.raw_samples),
            str(c.keys),
            f"{100 * c.kept_fraction:.1f}%",
            f"{c.max_error:.4g}",
            f"{c.rms_error:.4g}",
            str(c.cuts),
            str(c.corners),
        )
        for c in report.channels
    ]
    for unit, tolerance in ((UNITS, report.tolerance), (DEGREES, report.angle_tolerance)):
        chosen = report.channels_in(unit)
        if chosen:
            raw, keys = sum(c.raw_samples for c in chosen), sum(c.keys for c in chosen)
            rows.append(
                (
                    f"total {unit} (tol {tolerance:g})",
                    unit,
                    str(raw),
                    str(keys),
                    f"{100 * keys / raw:.1f}%",
                    f"{report.max_error(unit):.4g}",
                    f"{report.rms_error(unit):.4g}",
                    str(sum(c.cuts for c in chosen)),
                    str(sum(c.corners for c in chosen)),
                )
            )
    rows.append(
        (
            "total",
            "",
            str(report.raw_samples),
            str(report.keys),
            f"{100 * report.kept_fraction:.1f}%",
            "",
            "",
            str(sum(c.cuts for c in report.channels)),
            str(sum(c.corners for c in report.channels)),
        )
    )
    header = ("channel", "unit", "raw", "keys", "kept", "max err", "rms err", "cuts", "corners")
    widths = [max(len(row[i]) for row in [header, *rows]) for i in range(len(header))]
    lines = []
    for index, row in enumerate([header, *rows]):
        cells = [cell.ljust(widths[i]) if i < 2 else cell.rjust(widths[i]) for i, cell in enumerate(row)]
        lines.append("  ".join(cells).rstrip())
        if index == 0 or index == len(report.channels):
            lines.append("  ".join("-" * width for width in widths))
    over = report.over_tolerance()
    if over:
        named = ", ".join(f"{channel.label} {channel.max_error:.4g} {channel.unit}" for channel in over)
        lines.append(
            f"over the tolerance between two samples, where one span cannot follow the data: {named}"
        )
    return "\n".join(lines)


#: Samples per span, besides its keys, of a channel whose keys alone do not say its curve.
SPAN_SAMPLES = 8
#: The longest step (s) between straight keys that makes them captured samples (24 fps).
CAPTURE_STEP = 1.0 / 24.0


def raw_samples(
    channel: Channel | RotationChannel, rate: float | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Samples a fit must reproduce: on a ``rate`` grid over the channel's range; else at its
    key times where they are a capture's samples (``keys_are_samples``: BVH, baked clips), and
    otherwise at its keys and ``SPAN_SAMPLES`` points inside each span, so that step keys,
    overshooting tangents, sparse straight keys and the like are data the fit must follow (from
    the keys alone a step became a ramp and a fit overshot 5x with "0 error")."""
    if rate is not None:
        times = bake_times(channel.start, channel.end, rate)
    elif keys_are_samples(channel):
        times = np.array(channel.times)
    else:
        keys = np.asarray(channel.times)
        times = np.unique(np.concatenate([keys, interval_points(keys, SPAN_SAMPLES)]))
    return times, bake_samples(channel, times)


def keys_are_samples(channel: Channel | RotationChannel) -> bool:
    """True for a channel whose keys are all of its data: straight lines (vectors) or arcs
    (rotations) from key to key at a capture's rate, no step longer than ``CAPTURE_STEP`` (BVH,
    baked clips). Sparse straight keys are an authored curve (glTF LINEAR): fitted from the keys
    alone, a cubic left the line between them (50 times the tolerance, 22° off a 0.05° one,
    on a Fox 5 units) while the report said 0."""
    if isinstance(channel, RotationChannel):
        straight = channel.interpolation == "slerp"
    else:
        straight = all(rule == "linear" for rule in (*channel.rule_in[1:], *channel.rule_out[:-1]))
    steps = np.diff(np.asarray(channel.times))
    return straight and (len(steps) == 0 or float(steps.max()) <= CAPTURE_STEP)


@contextmanager
def _naming(track: Track) -> Iterator[None]:
    """An ``InvalidArgumentError`` raised in the block says which of the clip's channels it is about."""
    try:
        yield
    except InvalidArgumentError as failure:
        raise InvalidArgumentError(
            f"{track.label}: {failure}", field=failure.field, key=failure.key
        ) from None


def fit_clip(
    clip: Clip,
    tolerance: float,
    angle_tolerance: float,
    rate: float | None = None,
    *,
    cut_ratio: float | None = CUT_RATIO,
    smooth: bool = False,
    progress: Callable[[int, int], None] | None = None,
) -> tuple[Clip, FitReport]:
    """Every track of ``clip`` refitted as cubic keys within the tolerances; also the report.

    Raw samples are each channel's ``raw_samples``: its key times where they are a capture's
    samples (straight lines or arcs between keys at least 24 a second: BVH or baked clips, one
    key per sample), else its keys and
    ``SPAN_SAMPLES`` points inside each span, or with ``rate`` a grid ``start + i / rate`` over
    its range. Translation,
    scale and free channels use ``tolerance`` (scale too, as a plain distance between scale
    vectors); rotations ``angle_tolerance`` in degrees. Targets, paths and pre/post modes stay.
    ``smooth=True`` gives every key one tangent for both sides (C1 curves, more keys).
    ``progress(done, total)`` is called before the first channel and after each, in raw samples
    (a long capture takes a while: a minute of 120 fps BVH, about 40 s).
    """
    if not isinstance(clip, Clip):
        raise InvalidArgumentError("fit_clip needs a Clip", field="clip")
    tolerance = positive(tolerance, "tolerance")
    angle_tolerance = positive(angle_tolerance, "angle_tolerance")
    rate = None if rate is None else positive(rate, "rate")
    cut_ratio = optional_ratio(cut_ratio)
    smooth = flag(smooth, "smooth")
    progress = optional_function(progress, "progress", "a function")
    samples = [raw_samples(track.channel, rate) for track in clip.tracks]
    for track, (times, values) in zip(clip.tracks, samples, strict=True):
        # Every channel's samples are checked before any is fitted: a bad last channel of a
        # long capture had been refused only after the others were fitted (40 s), its one
        # line after a progress bar.
        with _naming(track):
            sample_times(times)
            if track.path == ROTATION:
                unit_quaternions(values, len(times))
            else:
                sample_values(values, len(times))
    total, done = sum(len(times) for times, _ in samples), 0
    if progress is not None:
        progress(done, total)
    tracks, reports = [], []
    for track, (times, values) in zip(clip.tracks, samples, strict=True):
        # Between samples the fit follows the source, unless the samples are all of it; its keys
        # are where it may bend or jump (on a ``rate`` grid, between samples).
        follow = rate is not None or not keys_are_samples(track.channel)
        modes = {
            "pre": track.channel.pre,
            "post": track.channel.post,
            "cut_ratio": cut_ratio,
            "smooth": smooth,
            "source": track.channel.evaluate if follow else None,
            "knots": np.asarray(track.channel.times) if follow else None,
        }
        with _naming(track):
            if track.path == ROTATION:
                fitted = fit_rotation_curve(times, values, angle_tolerance, **modes)
                unit = DEGREES
            else:
                fitted = fit_vector_curve(times, values, tolerance, **modes)
                unit = UNITS
        tracks.append(Track(track.target, track.path, keep_linear_slopes(track.channel, fitted.channel)))
        reports.append(
            ChannelFitReport(
                track.target,
                track.path,
                len(times),
                fitted.channel.key_count,
                float(fitted.errors.max()),
                float(np.sqrt(np.mean(fitted.errors**2))),
                unit,
                fitted.cuts,
                fitted.corners,
            )
        )
        done += len(times)
        if progress is not None:
            progress(done, total)
    report = FitReport(tuple(reports), tolerance, angle_tolerance, smooth)
    return Clip(clip.name, tracks, start=clip.given_start), report
