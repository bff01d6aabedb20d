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

from collections.abc import Callable

import numpy as np

from player.animation.fitting.velocities import data_velocities
from player.errors import InvalidArgumentError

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
#: between them, 0.097 off where they saw 0.044).
ADJACENT_CHECKS = (ARC_CHECKS, VERIFY_CHECKS, DENSE_CHECKS)

Source = Callable[[np.ndarray], np.ndarray]


def hermite_basis(u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The Hermite basis ``h00, h01, h10, h11`` at ``u`` (weights of p0, p1, m0, m1)."""
    u2 = u * u
    u3 = u2 * u
    return 2.0 * u3 - 3.0 * u2 + 1.0, 3.0 * u2 - 2.0 * u3, u3 - 2.0 * u2 + u, u3 - u2


def check_fractions(count: int) -> np.ndarray:
    """``count`` evenly spaced fractions strictly inside an interval: (count,)."""
    return np.arange(1, count + 1) / (count + 1)


def interval_points(times: np.ndarray, count: int) -> np.ndarray:
    """``count`` evenly spaced points inside each interval of the increasing ``times``, in order:
    ((len(times) - 1) * count,)."""
    return (times[:-1, None] + np.diff(times)[:, None] * check_fractions(count)).reshape(-1)


def row_lengths(vectors: np.ndarray, keepdims: bool = False) -> np.ndarray:
    """Euclidean length of each row: ``np.linalg.norm(vectors, axis=1)`` to the bit, without
    its Python overhead (called a million times in a long capture's fit, that was 15 %)."""
    return np.sqrt(np.add.reduce(vectors * vectors, axis=1, keepdims=keepdims))


def quaternion_angles(curve: np.ndarray, samples: np.ndarray) -> np.ndarray:
    """Angle (radians) between normalized curve points (n, 4) and unit samples; π where |curve| = 0."""
    lengths = row_lengths(curve, keepdims=True)
    unit = curve / np.where(lengths == 0.0, 1.0, lengths)
    diff = row_lengths(unit - samples)
    summ = row_lengths(unit + samples)
    angles = 4.0 * np.arctan2(np.minimum(diff, summ), np.maximum(diff, summ))
    return np.where(lengths[:, 0] == 0.0, np.pi, angles)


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


def slerp_distances(
    points: np.ndarray, starts: np.ndarray, ends: np.ndarray, fractions: np.ndarray
) -> np.ndarray:
    """Angle (radians) of each rotation ``points`` (n, 4; any length, 0 counts as π) from the
    slerp from unit ``starts`` to unit ``ends`` (n, 4, sign-aligned) at ``fractions`` (n,) of
    the way: where a channel playing straight from one sample to the next is at that instant
    (q and -q are the same rotation: ``quaternion_angles``)."""
    return quaternion_angles(points, slerp_points(starts, ends, fractions))


class Between:
    """The data between consecutive samples (``values`` (S, D) at increasing ``times``) of one
    channel, with the distance that measures a curve against it: Euclidean for vectors, the
    angle (radians) for unit, hemisphere-aligned quaternions (``rotation``). ``source``
    (times → values) is the channel the samples came from; without one the samples are played
    straight (rotations) or between straight and smooth (vectors: a band, never smooth across
    ``cuts``). The data at ``ARC_CHECKS`` points in every interval is made once (``checks``;
    a band's rows are its straight then its smooth point)."""

    def __init__(
        self,
        times: np.ndarray,
        values: np.ndarray,
        rotation: bool,
        source: Source | None = None,
        cuts: np.ndarray | None = None,
    ) -> None:
        self.times = times
        self.values = values
        self.rotation = rotation
        self.source = source
        self.band = source is None and not rotation
        if self.band:
            self.velocities = data_velocities(times, values, np.zeros(0) if cuts is None else cuts)
        self.intervals = np.arange(len(times) - 1)
        width = values.shape[1] * (2 if self.band else 1)
        self.checks = self.data(self.intervals, ARC_CHECKS).reshape(len(self.intervals), ARC_CHECKS, width)

    def instants(self, intervals: np.ndarray, count: int) -> np.ndarray:
        """Times of the ``count`` points inside each of ``intervals`` (indices of their first
        samples), interval by interval: (len(intervals) * count,)."""
        start = self.times[intervals]
        durations = self.times[intervals + 1] - start
        return (start[:, None] + durations[:, None] * check_fractions(count)).reshape(-1)

    def data(self, intervals: np.ndarray, count: int) -> np.ndarray:
        """The data at the ``count`` points inside each of ``intervals``: (len(intervals) * count, D),
        or for a band (…, 2D), its straight and its smooth point side by side."""
        if self.source is not None:
            return self.source_values(self.instants(intervals, count))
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

    def source_values(self, at: np.ndarray) -> np.ndarray:
        """The source at times ``at``, checked: (len(at), D) finite numbers (rotations: not 0)."""
        dimension = self.values.shape[1]
        try:
            values = np.asarray(self.source(at), dtype=np.float64)
        except (TypeError, ValueError) as failure:
            raise InvalidArgumentError(f"source gave no numbers: {failure}", field="source") from None
        if values.shape not in ((len(at), dimension), (len(at),) * (dimension == 1)):
            raise InvalidArgumentError(
                f"source must give ({len(at)}, {dimension}) values for {len(at)} times, got {values.shape}",
                field="source",
            )
        values = values.reshape(len(at), dimension)
        if not np.isfinite(values).all():
            raise InvalidArgumentError("source gave values that are not finite", field="source")
        if self.rotation:
            lengths = row_lengths(values, keepdims=True)
            if not lengths.all():
                raise InvalidArgumentError("source gave a quaternion of zero length", field="source")
            values = values / lengths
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
        """Per interval (all, or ``intervals``): the largest distance of ``curve`` (times → values)
        from the data at its ``count`` points (``ARC_CHECKS``' are made once)."""
        chosen = self.intervals if intervals is None else np.asarray(intervals, dtype=np.int64)
        at = self.instants(chosen, count)
        data = self.checks[chosen].reshape(len(at), -1) if count == ARC_CHECKS else self.data(chosen, count)
        points = np.asarray(curve(at), dtype=np.float64).reshape(len(at), -1)
        return self.distances(points, data).reshape(len(chosen), count).max(axis=1)

    def span_samples(self, a: int, b: int) -> tuple[np.ndarray, np.ndarray]:
        """Times and values of samples ``a`` … ``b`` with the ``ARC_CHECKS`` data points of each
        interval between them, in order: samples a span's tangents can be fitted to where the
        data bends between its samples (rotations: each data point on its interval's first
        sample's side)."""
        intervals = np.arange(a, b)
        inside = self.checks[intervals]
        if self.rotation:
            sides = np.add.reduce(inside * self.values[intervals][:, None], axis=-1)
            inside = np.where(sides[..., None] < 0.0, -inside, inside)
        times = self.instants(intervals, ARC_CHECKS).reshape(len(intervals), ARC_CHECKS)
        times = np.concatenate([self.times[intervals, None], times], axis=1).reshape(-1)
        values = np.concatenate([self.values[intervals, None], inside], axis=1).reshape(len(times), -1)
        return np.append(times, self.times[b]), np.concatenate([values, self.values[b : b + 1]])
