"""What a fitted curve must follow between consecutive raw samples, and how far it strays.

Between two samples the data is the source channel where the samples came from one (an
authored curve bends between its samples, a step holds until the next key). Without one,
rotations follow the slerp joining the samples, as a capture plays. Vectors follow the band
between the samples played straight (the line) and played smoothly (the cubic through them
with the data's own velocities, ``velocities``, exact for quadratics): both are readings of
the same motion, and holding a smooth curve to the line alone made a sampled cubic take a key
at every sample. A span's fit and the final verification both measure the curve against this
at points inside each interval, so the tolerance holds between samples too, not only at them
(a 30 fps capture's hips had bulged twice the tolerance beyond both readings).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import cached_property

import numba
import numpy as np

from player.animation.fitting.velocities import data_velocities
from player.errors import InvalidArgumentError
from player.maths import quaternion as quat
from player.maths.numbers import real_array

#: Largest source value taken (as for raw samples: beyond it the fit's squares overflow).
MAX_SOURCE_MAGNITUDE = 1e100

#: Points per interval between consecutive samples where a span's fit measures its distance
#: to the data (evenly spaced inside the interval, the midpoint among them).
ARC_CHECKS = 9
#: Points per interval where a finished channel is verified against the data there.
VERIFY_CHECKS = 24
#: An interval whose detour at those points comes within this fraction of the tolerance is
#: measured again at ``DENSE_CHECKS`` points: between 24 points the true largest detour can lie
#: 0.1 % higher (0.500009° where 24 points saw 0.4992°), and 240 leave a hundredth of that.
DENSE_FROM = 0.98
DENSE_CHECKS = 240
#: The point counts at which a span of two samples, which verification cannot split, is
#: measured: a span's own and the verification's (a cubic fitted to a step's 9 points rose
#: between them, 0.097 off where they saw 0.044); ``DENSE_CHECKS`` too where those come within
#: ``DENSE_FROM`` of its target, as the verification does.
ADJACENT_CHECKS = (ARC_CHECKS, VERIFY_CHECKS)

Source = Callable[[np.ndarray], np.ndarray]


def hermite_basis(u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The Hermite basis ``h00, h01, h10, h11`` at ``u`` (weights of p0, p1, m0, m1)."""
    u2 = u * u
    u3 = u2 * u
    return 2.0 * u3 - 3.0 * u2 + 1.0, 3.0 * u2 - 2.0 * u3, u3 - 2.0 * u2 + u, u3 - u2


def check_fractions(count: int) -> np.ndarray:
    """``count`` evenly spaced fractions strictly inside an interval: (count,)."""
    return np.arange(1, count + 1) / (count + 1)


def points_inside(starts: np.ndarray, ends: np.ndarray, count: int) -> np.ndarray:
    """``count`` evenly spaced points strictly inside each interval from ``starts`` to ``ends``,
    interval by interval: (len(starts) * count,)."""
    return (starts[:, None] + (ends - starts)[:, None] * check_fractions(count)).reshape(-1)


def interval_points(times: np.ndarray, count: int) -> np.ndarray:
    """``count`` evenly spaced points inside each interval of the increasing ``times``, in order:
    ((len(times) - 1) * count,)."""
    return points_inside(times[:-1], times[1:], count)


def row_lengths(vectors: np.ndarray, keepdims: bool = False) -> np.ndarray:
    """Euclidean length of each row: ``np.linalg.norm(vectors, axis=1)`` to the bit, without
    its Python overhead (called a million times in a long capture's fit, that was 15 %)."""
    return np.sqrt(np.add.reduce(vectors * vectors, axis=1, keepdims=keepdims))


def quaternion_angles(curve: np.ndarray, samples: np.ndarray) -> np.ndarray:
    """Angle (radians) between normalized curve points (n, 4) and unit samples; π where |curve| = 0."""
    curve = np.ascontiguousarray(curve, dtype=np.float64)
    if samples.shape != curve.shape:
        samples = np.broadcast_to(samples, curve.shape)
    chords = np.empty((2, len(curve)))
    _half_chords(curve, np.ascontiguousarray(samples, dtype=np.float64), chords)
    # numpy's arctan2, not libm's in the loop: they differ in the last bit for 5 % of inputs.
    angles = np.arctan2(chords[0], chords[1])
    angles *= 4.0
    np.copyto(angles, np.pi, where=chords[0] < 0.0)
    return angles


@numba.njit(cache=True, nogil=True)
def _half_chords(curve: np.ndarray, samples: np.ndarray, out: np.ndarray) -> None:
    """Per row the shorter and the longer of |ĉ - s| and |ĉ + s| (ĉ the curve point normalized;
    -1 where it has no length), as numpy's operations give them, bit for bit: the fit measured
    them 300 000 times on a long capture in numpy, a quarter of its time in call overhead."""
    for i in range(curve.shape[0]):
        squared = curve[i, 0] * curve[i, 0]
        for k in range(1, 4):
            squared += curve[i, k] * curve[i, k]
        length = math.sqrt(squared)
        if length == 0.0:
            out[0, i] = out[1, i] = -1.0
            continue
        unit = curve[i, 0] / length
        diff = (unit - samples[i, 0]) * (unit - samples[i, 0])
        summ = (unit + samples[i, 0]) * (unit + samples[i, 0])
        for k in range(1, 4):
            unit = curve[i, k] / length
            diff += (unit - samples[i, k]) * (unit - samples[i, k])
            summ += (unit + samples[i, k]) * (unit + samples[i, k])
        diff, summ = math.sqrt(diff), math.sqrt(summ)
        out[0, i], out[1, i] = min(diff, summ), max(diff, summ)


def arc_axes(starts: np.ndarray, ends: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The unit quaternion at right angles to each unit ``starts`` in its plane with ``ends``
    (sign-aligned), and the angle between them (0, with a zero axis, where they are one)."""
    cos_arc = np.clip(np.add.reduce(starts * ends, axis=-1), -1.0, 1.0)
    normal = ends - cos_arc[..., None] * starts
    normal_length = row_lengths(normal.reshape(-1, 4)).reshape(cos_arc.shape)
    flat = normal_length < 1e-12  # the samples are one rotation
    normal = normal / np.where(flat, 1.0, normal_length)[..., None]
    return np.where(flat[..., None], 0.0, normal), np.where(flat, 0.0, np.arctan2(normal_length, cos_arc))


def segment_distances(points: np.ndarray, starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
    """Distance (n,) from each of ``points`` (n, D) to the segment from ``starts`` to ``ends``."""
    along = ends - starts
    squared = np.add.reduce(along * along, axis=1)
    reach = np.add.reduce((points - starts) * along, axis=1) / np.where(squared == 0.0, 1.0, squared)
    return row_lengths(points - starts - np.clip(reach, 0.0, 1.0)[:, None] * along)


def slerp_points(starts: np.ndarray, ends: np.ndarray, fractions: np.ndarray) -> np.ndarray:
    """The slerp from unit ``starts`` to unit ``ends`` (n, 4, sign-aligned) at ``fractions`` (n,)
    of the way, in closed form: ``starts`` turned towards the unit quaternion at right angles
    to it in the keys' plane."""
    normal, arc = arc_axes(starts, ends)
    along = fractions * arc
    return np.cos(along)[:, None] * starts + np.sin(along)[:, None] * normal


def within(intervals: np.ndarray, chosen: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Of points in the non-decreasing ``intervals`` (the interval of each), those in the
    increasing ``chosen``: their indices, and the row in ``chosen`` of each one's interval."""
    if not len(intervals) or not len(chosen):
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    low = np.searchsorted(intervals, chosen[0], side="left")
    high = np.searchsorted(intervals, chosen[-1], side="right")
    picked = np.arange(low, high)
    rows = np.minimum(np.searchsorted(chosen, intervals[picked]), len(chosen) - 1)
    found = chosen[rows] == intervals[picked]
    return picked[found], rows[found]


class Between:
    """The data between consecutive samples (``values`` (S, D) at increasing ``times``) of one
    channel, with the distance that measures a curve against it: Euclidean for vectors, the
    angle (radians) for unit, hemisphere-aligned quaternions (``rotation``). ``source``
    (times → values) is the channel the samples came from; without one the samples are played
    straight (rotations) or between straight and smooth (vectors: a band, never smooth across
    ``cuts``). The data at ``ARC_CHECKS`` points in every interval is made once (``checks``;
    a band's rows are its straight then its smooth point). ``knots`` are times where the source
    may bend or jump (an authored channel's key times): an interval with knots inside is
    measured at them and at the same number of points inside each piece between them, as
    evenly spaced points alone step over a corner (a linear source's corner between two samples
    of a ``rate`` grid was 13 % further off than they saw, a slerp's piece 6 %)."""

    def __init__(
        self,
        times: np.ndarray,
        values: np.ndarray,
        rotation: bool,
        source: Source | None = None,
        cuts: np.ndarray | None = None,
        knots: np.ndarray | None = None,
    ) -> None:
        self.times = times
        self.values = values
        self.rotation = rotation
        self.source = source
        self.band = source is None and not rotation
        self.cuts = np.zeros(0, dtype=np.int64) if cuts is None else cuts
        self._remembered: dict[int, dict[int, np.ndarray]] = {}
        self.intervals = np.arange(len(times) - 1)
        width = values.shape[1] * (2 if self.band else 1)
        checks = (
            self.data(self.intervals, ARC_CHECKS)
            if source is None
            else self.source_values(self.instants(self.intervals, ARC_CHECKS))  # not remembered twice
        )
        self.checks = checks.reshape(len(self.intervals), ARC_CHECKS, width)
        self.knot_times = np.zeros(0)
        self.knot_intervals = np.zeros(0, dtype=np.int64)
        if source is not None and knots is not None and len(times) > 1:
            knots = np.unique(np.asarray(knots, dtype=np.float64))
            first = np.searchsorted(times, knots, side="right") - 1
            inside = (first >= 0) & (first < len(times) - 1)
            inside[inside] &= knots[inside] > times[first[inside]]
            self.knot_times, self.knot_intervals = knots[inside], first[inside]
        # The knots and the ARC_CHECKS points of each piece between them, made once, by interval.
        times, self.piece_intervals = self.piece_points(self.intervals, ARC_CHECKS)
        order = np.argsort(self.piece_intervals, kind="stable")
        self.piece_times, self.piece_intervals = times[order], self.piece_intervals[order]
        self.piece_data = self.source_values(self.piece_times) if len(times) else None

    @cached_property
    def velocities(self) -> np.ndarray:
        """The data's own velocity at each sample (``velocities.data_velocities``, never across
        ``cuts``): the band's smooth reading, and a smooth fit's key tangents."""
        return data_velocities(self.times, self.values, self.cuts)

    def instants(self, intervals: np.ndarray, count: int) -> np.ndarray:
        """Times of the ``count`` points inside each of ``intervals`` (indices of their first
        samples), interval by interval: (len(intervals) * count,)."""
        return points_inside(self.times[intervals], self.times[intervals + 1], count)

    def data(self, intervals: np.ndarray, count: int) -> np.ndarray:
        """The data at the ``count`` points inside each of ``intervals``: (len(intervals) * count, D),
        or for a band (…, 2D), its straight and its smooth point side by side."""
        if self.source is not None:
            return self.remembered_source(np.asarray(intervals, dtype=np.int64), count)
        fractions = np.tile(check_fractions(count), len(intervals))
        starts = np.repeat(self.values[intervals], count, axis=0)
        ends = np.repeat(self.values[intervals + 1], count, axis=0)
        if self.rotation:
            return slerp_points(starts, ends, fractions)
        durations = np.repeat(self.times[intervals + 1] - self.times[intervals], count)[:, None]
        h00, h01, h10, h11 = (basis[:, None] for basis in hermite_basis(fractions))
        smooth = (
            h00 * starts
            + h01 * ends
            + durations
            * (
                h10 * np.repeat(self.velocities[intervals], count, axis=0)
                + h11 * np.repeat(self.velocities[intervals + 1], count, axis=0)
            )
        )
        return np.concatenate([starts + fractions[:, None] * (ends - starts), smooth], axis=1)

    def remembered_source(self, intervals: np.ndarray, count: int) -> np.ndarray:
        """``data`` of a source, each interval's points evaluated once per ``count``: a span of
        two samples is measured at the verification's counts each time the search tries it,
        and evaluating the source anew each time was three quarters of a glTF clip's fit."""
        known = self._remembered.setdefault(count, {})
        missing = [interval for interval in dict.fromkeys(intervals.tolist()) if interval not in known]
        if missing:
            values = self.source_values(self.instants(np.array(missing, dtype=np.int64), count))
            known.update(zip(missing, values.reshape(len(missing), count, -1), strict=True))
        if not len(intervals):
            return np.zeros((0, self.values.shape[1]))
        return np.concatenate([known[interval] for interval in intervals.tolist()])

    def source_values(self, at: np.ndarray) -> np.ndarray:
        """The source at times ``at``, checked: (len(at), D) finite numbers (rotations: not 0)."""
        dimension = self.values.shape[1]
        try:
            values = real_array(self.source(at), "source", copy=False)
        except (TypeError, ValueError, InvalidArgumentError) as failure:
            raise InvalidArgumentError(f"source gave no numbers: {failure}", field="source") from None
        shapes = [(len(at), dimension)] + [(len(at),)] * (dimension == 1)  # (S,) only for scalars
        if values.shape not in shapes:
            raise InvalidArgumentError(
                f"source must give ({len(at)}, {dimension}) values for {len(at)} times, got {values.shape}",
                field="source",
            )
        values = values.reshape(len(at), dimension)
        if not np.isfinite(values).all():
            raise InvalidArgumentError("source gave values that are not finite", field="source")
        if values.size and np.abs(values).max() > MAX_SOURCE_MAGNITUDE:
            raise InvalidArgumentError(
                f"source gave values beyond ±{MAX_SOURCE_MAGNITUDE:g}: the fit's squares would overflow",
                field="source",
            )
        if self.rotation:
            if not values.any(axis=1).all():
                raise InvalidArgumentError("source gave a quaternion of zero length", field="source")
            values = quat.normalize(values)  # scaled where a plain norm's squares underflow
        return values

    def sample_distances(self, points: np.ndarray, samples: np.ndarray) -> np.ndarray:
        """How far each of ``points`` (n, D) is from raw ``samples`` (n, D): length or angle (radians)."""
        return quaternion_angles(points, samples) if self.rotation else row_lengths(points - samples)

    def distances(self, points: np.ndarray, data: np.ndarray) -> np.ndarray:
        """How far each of ``points`` (n, D) is from the data between samples (n, D; a band's
        (n, 2D)): length (to the band's segment) or angle (radians)."""
        if self.rotation:
            return quaternion_angles(points, data)
        if self.band:
            dimension = points.shape[1]
            return segment_distances(points, data[:, :dimension], data[:, dimension:])
        return row_lengths(points - data)

    def detours(
        self, curve: Source, count: int = ARC_CHECKS, intervals: np.ndarray | None = None
    ) -> np.ndarray:
        """Per interval (all, or the increasing ``intervals``): the largest distance of ``curve``
        (times → values) from the data at its ``count`` points (``ARC_CHECKS``' are made once)
        and at the ``knots`` inside it."""
        chosen = self.intervals if intervals is None else np.asarray(intervals, dtype=np.int64)
        at = self.instants(chosen, count)
        data = self.checks[chosen].reshape(len(at), -1) if count == ARC_CHECKS else self.data(chosen, count)
        points = np.asarray(curve(at), dtype=np.float64).reshape(len(at), -1)
        detours = self.distances(points, data).reshape(len(chosen), count).max(axis=1)
        if not len(self.knot_times):
            return detours
        if count == ARC_CHECKS:
            picked, rows = within(self.piece_intervals, chosen)
            at, data = self.piece_times[picked], self.piece_data[picked]
        else:
            at, rows = self.piece_points(chosen, count)
            data = self.source_values(at)
        if len(at):
            points = np.asarray(curve(at), dtype=np.float64).reshape(len(at), -1)
            np.maximum.at(detours, rows, self.distances(points, data))
        return detours

    def piece_points(self, chosen: np.ndarray, count: int) -> tuple[np.ndarray, np.ndarray]:
        """Times of the knots inside the increasing intervals ``chosen`` and of ``count`` evenly
        spaced points inside each piece between them (and the interval's ends), with the row in
        ``chosen`` of each one's interval."""
        knots, rows = within(self.knot_intervals, chosen)
        if not len(knots):
            return np.zeros(0), np.zeros(0, dtype=np.int64)
        at, where = self.knot_times[knots], self.knot_intervals[knots]
        first = np.concatenate([[True], where[1:] != where[:-1]])
        last = np.concatenate([where[1:] != where[:-1], [True]])
        starts = np.concatenate([np.where(first, self.times[where], np.roll(at, 1)), at[last]])
        ends = np.concatenate([at, self.times[where[last] + 1]])
        inside = points_inside(starts, ends, count)
        piece_rows = np.repeat(np.concatenate([rows, rows[last]]), count)
        return np.concatenate([at, inside]), np.concatenate([rows, piece_rows])

    def span_samples(self, a: int, b: int) -> tuple[np.ndarray, np.ndarray]:
        """Times and values of samples ``a`` … ``b`` with the ``ARC_CHECKS`` data points of each
        interval between them and its ``knots``, in order: samples a span's tangents can be
        fitted to where the data bends between its samples (rotations: each data point on its
        interval's first sample's side). Points that round onto a sample's time or another
        point's (an interval a few float64 steps long) are left out: a span's times must
        increase."""
        intervals = np.arange(a, b)
        times = self.instants(intervals, ARC_CHECKS)
        inside = self.checks[intervals].reshape(len(times), -1)
        firsts = np.repeat(intervals, ARC_CHECKS)
        if len(self.knot_times):
            picked, _ = within(self.piece_intervals, intervals)
            times = np.concatenate([times, self.piece_times[picked]])
            inside = np.concatenate([inside, self.piece_data[picked]])
            firsts = np.concatenate([firsts, self.piece_intervals[picked]])
        if self.rotation:
            sides = np.add.reduce(inside * self.values[firsts], axis=-1)
            inside = np.where(sides[:, None] < 0.0, -inside, inside)
        times = np.concatenate([self.times[a : b + 1], times])
        values = np.concatenate([self.values[a : b + 1], inside])
        order = np.argsort(times, kind="stable")  # the samples first where times tie
        times, values = times[order], values[order]
        keep = np.concatenate([[True], np.diff(times) > 0.0])
        return times[keep], values[keep]
