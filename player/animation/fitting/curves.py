"""Raw samples → keyframe channels with as few keys as the tolerance allows (cubic Hermite keys).

Algorithm (offline, per channel):

1. Cuts: a step between two samples much faster than the steps around it (``cut_ratio`` times
   their median speed, and over 4 tolerances) is a discontinuity, such as a cut in mocap. Both
   samples become keys; a vector channel holds the value across the cut (``step`` out rule:
   the jump happens exactly at the later sample); a rotation channel (one interpolation for
   all spans, so no step) eases between the two keys with zero tangents inside that interval.
2. Between cuts, greedy farthest reach: from each key, the longest span whose fitted cubic
   stays within the tolerance at every raw sample inside it (exponential then binary search
   over the span end). Tangents come from the closed-form least squares of ``spans`` plus
   Lawson steps towards minimax; key values are the raw samples, in and out tangents are
   independent, so the curve is C0 at keys (smooth where the data is). With ``smooth`` every
   key has one tangent for both sides, the data's own velocity there (``velocities``), so the
   curve is C1: spans have nothing left to fit and only the keys' places are chosen, which
   takes more keys for the same tolerance. A rotation span of two adjacent samples that strays
   from their slerp takes the slerp's own tangents instead (a corner, counted), so the fit
   still ends.
3. Verification: the finished ``Channel``/``RotationChannel`` is evaluated at every raw sample
   time and between samples, against the data there at the same instants (``between``: the
   source channel, or the samples played straight and, for vectors, smoothly; across a cut
   only following a source, as it says what the cut's interval does); a span over the
   tolerance is split at its worst sample and both halves refitted, until none is. A span of
   two adjacent samples is not split: it is exact for samples played straight (the line; the
   slerp's own tangents keep time with the slerp), and follows a source as closely as one span
   can (a cubic fitted to the source inside, or a hold for a step, the later value's for a
   ``step_next`` jump), so this ends. Where even
   that misses the tolerance (a rotation source stepping between two samples, too small a
   step to be a cut), the error reported is the true one.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from player.animation.channel import Channel
from player.animation.fitting.between import DENSE_CHECKS, DENSE_FROM, VERIFY_CHECKS, Between, Source
from player.animation.fitting.inputs import (
    optional_knots,
    optional_ratio,
    optional_source,
    positive,
    sample_times,
    sample_values,
    unit_quaternions,
)
from player.animation.fitting.spans import (
    SpanFit,
    cut_rotation_span,
    fit_rotation_span,
    fit_vector_span,
    fixed_span,
)
from player.animation.rotation_channel import RotationChannel
from player.errors import InvalidArgumentError
from player.maths import quaternion as quat
from player.maths.numbers import flag

#: A step this many times faster than the median of the neighbouring steps is a cut.
CUT_RATIO = 8.0
#: Steps on each side whose median is the typical step.
CUT_WINDOW = 4
#: A cut must also jump by more than this many tolerances (smaller jumps need no sharp key:
#: mocap jitter of that size is fitted like any other wiggle).
CUT_MIN_TOLERANCES = 4.0
#: Spans are fitted against the tolerance shrunk by this factor, so rounding in the channel's own
#: evaluation rarely fails the verification (which uses the exact tolerance).
TARGET_MARGIN = 1.0 - 1e-7

SpanFitter = Callable[[int, int, float], SpanFit]


@dataclass(frozen=True)
class Span:
    """Keys ``a`` and ``b`` (sample indices) of one span, its tangents, and whether it is a cut."""

    a: int
    b: int
    fit: SpanFit
    cut: bool = False

    @property
    def sharp(self) -> bool:
        """A discontinuity kept sharp: a hold (a cut's or a step's), or a rotation cut's ease;
        not a cut that a curve follows (a fast authored move taken for one)."""
        return self.fit.step or self.fit.ease


@dataclass(frozen=True)
class FittedCurve:
    """A fitted channel with its error at every raw sample (counting the intervals beside it),
    the number of cuts kept sharp (holds of a step included), and of corners: inner keys (not
    at a cut) whose in and out tangents differ."""

    channel: Channel | RotationChannel
    errors: np.ndarray
    cuts: int
    corners: int = 0


def count_corners(spans: list[Span]) -> int:
    """Keys between two spans, neither a cut, where the first span's in tangent is not the
    second's out tangent (where the curve's velocity jumps)."""
    return sum(
        1
        for before, after in itertools.pairwise(spans)
        if not (before.sharp or after.sharp)
        and not np.array_equal(before.fit.tangent_in, after.fit.tangent_out)
    )


def detect_cuts(
    steps: np.ndarray, tolerance: float, ratio: float | None, durations: np.ndarray | None = None
) -> np.ndarray:
    """Indices i whose step i → i+1 is a discontinuity: over 4 × ``tolerance`` and a speed spike.

    ``steps`` (S-1,) are the distances between consecutive samples and ``durations`` their time
    intervals (default 1 each). A step's speed must exceed ``ratio`` times the median speed of
    the up to ``CUT_WINDOW`` steps on each side: a few cuts close together (or a one-sample
    spike) are all found, smooth motion however fast is not, nor a long gap between samples.
    """
    count = len(steps)
    if ratio is None or count < 2:
        return np.zeros(0, dtype=np.int64)
    # Samples 1e-307 apart have speeds near float64's limit: an overflow there is infinity,
    # which compares as it should (and was a RuntimeWarning on stderr).
    with np.errstate(over="ignore"):
        speeds = steps if durations is None else steps / durations
        padded = np.concatenate([np.full(CUT_WINDOW, np.nan), speeds, np.full(CUT_WINDOW, np.nan)])
        windows = np.lib.stride_tricks.sliding_window_view(padded, 2 * CUT_WINDOW + 1)
        typical = np.nanmedian(np.delete(windows, CUT_WINDOW, axis=1), axis=1)
        cuts = (steps > CUT_MIN_TOLERANCES * tolerance) & (speeds > ratio * typical)
    return np.flatnonzero(cuts)


def farthest_span(fit: SpanFitter, a: int, stop: int, target: float) -> Span:
    """The longest span from key ``a`` (at most to ``stop``) whose fit is within ``target``.

    Doubling the length until a fit fails, then bisecting between the last success and the
    failure (a span of two adjacent samples always fits).
    """
    good_length, good = 1, fit(a, a + 1, target)
    bad_length = None
    while good_length < stop - a:
        length = min(2 * good_length, stop - a)
        trial = fit(a, a + length, target)
        if trial.max_error > target:
            bad_length = length
            break
        good_length, good = length, trial
    if bad_length is not None:
        while bad_length - good_length > 1:
            length = (good_length + bad_length) // 2
            trial = fit(a, a + length, target)
            if trial.max_error <= target:
                good_length, good = length, trial
            else:
                bad_length = length
    return Span(a, a + good_length, good)


def plan_spans(
    fit: SpanFitter, cut_fit: Callable[[int], SpanFit], count: int, cuts: np.ndarray, target: float
) -> list[Span]:
    """Spans covering samples 0 … count-1: cut spans where given, greedy farthest reach between."""
    spans: list[Span] = []
    start = 0
    for stop in [*cuts.tolist(), count - 1]:
        a = start
        while a < stop:
            span = farthest_span(fit, a, stop, target)
            spans.append(span)
            a = span.b
        if stop < count - 1:
            spans.append(Span(stop, stop + 1, cut_fit(stop), cut=True))
        start = stop + 1
    return spans


def merged_errors(at_samples: np.ndarray, between: np.ndarray) -> np.ndarray:
    """Each sample's error (S,) with the largest of the intervals beside it (S - 1,)."""
    errors = at_samples.copy()
    errors[:-1] = np.maximum(errors[:-1], between)
    errors[1:] = np.maximum(errors[1:], between)
    return errors


def refine(
    spans: list[Span],
    at_samples: np.ndarray,
    between: np.ndarray,
    tolerance: float,
    fit: SpanFitter,
    target: float,
) -> list[Span] | None:
    """``spans`` with each one over ``tolerance`` (at a sample inside or in an interval between
    its samples) split at its worst sample; None when none that can be split is over."""
    errors = merged_errors(at_samples, between)
    refined: list[Span] = []
    changed = False
    for span in spans:
        inside = errors[span.a + 1 : span.b]
        if span.cut or len(inside) == 0 or inside.max() <= tolerance:
            refined.append(span)
            continue
        middle = span.a + 1 + int(np.argmax(inside))
        refined += [
            Span(span.a, middle, fit(span.a, middle, target)),
            Span(middle, span.b, fit(middle, span.b, target)),
        ]
        changed = True
    if not changed:
        if np.any(at_samples > tolerance):
            raise InvalidArgumentError(
                f"tolerance {tolerance!r} is below what float64 evaluation can hold at the keys",
                field="tolerance",
            )
        return None
    return refined


def key_arrays(spans: list[Span], dimension: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Key sample indices (K,), tangent_in and tangent_out (K, D) from spans in order.

    The first key's in tangent and the last key's out tangent continue their span (what
    ``linear`` extrapolation follows).
    """
    count = len(spans) + 1
    indices = np.array([spans[0].a, *(span.b for span in spans)], dtype=np.int64)
    tangent_in = np.zeros((count, dimension))
    tangent_out = np.zeros((count, dimension))
    for k, span in enumerate(spans):
        tangent_out[k] = span.fit.tangent_out
        tangent_in[k + 1] = span.fit.tangent_in
    tangent_in[0] = tangent_out[0]
    tangent_out[-1] = tangent_in[-1]
    return indices, tangent_in, tangent_out


def held_value(span: Span, values: np.ndarray) -> np.ndarray | None:
    """The one value a vector span takes strictly between its keys (``values``: the raw samples),
    or None where it moves: a hold's, or a flat span's (zero tangents, equal ends)."""
    fit = span.fit
    if fit.step:
        return values[span.b] if fit.step_next else values[span.a]
    flat = not (fit.tangent_out.any() or fit.tangent_in.any())
    return values[span.a] if flat and np.array_equal(values[span.a], values[span.b]) else None


def merged_holds(spans: list[Span], values: np.ndarray) -> list[Span]:
    """Vector ``spans`` with each run of neighbours that hold one value (``held_value``, also on
    the key between them) joined into one span with the same curve: flat, or holding from its
    first key (``step``), or from just after it (``step_next``). A jump that the cut detection
    took apart (a hold, then the cut's own span) had kept a key more than its source had."""
    joined: list[Span] = []
    for span in spans:
        hold = _joined_hold(joined[-1], span, values) if joined else None
        if hold is not None:
            joined[-1] = hold
        else:
            joined.append(span)
    return joined


def _joined_hold(before: Span, after: Span, values: np.ndarray) -> Span | None:
    """``before`` and ``after`` as one span with the same curve (``merged_holds``), or None."""
    value = held_value(before, values)
    if value is None or not np.array_equal(values[before.b], value):
        return None
    later = held_value(after, values)
    if later is None or not np.array_equal(later, value):
        return None
    first, last = (np.array_equal(values[key], value) for key in (before.a, after.b))
    if not (first or last):  # a jump just after the first key and another at the last
        return None
    zero = np.zeros_like(before.fit.tangent_out)
    error = max(before.fit.max_error, after.fit.max_error)
    fit = SpanFit(zero, zero.copy(), error, step=not (first and last), step_next=not first)
    return Span(before.a, after.b, fit, cut=before.cut or after.cut)


def fit_loop(
    count: int,
    cuts: np.ndarray,
    tolerance: float,
    target: float,
    fit: SpanFitter,
    cut_fit: Callable[[int], SpanFit],
    build: Callable[[list[Span]], Channel | RotationChannel],
    measure: Callable[[Channel | RotationChannel], tuple[np.ndarray, np.ndarray]],
    merge: Callable[[list[Span]], list[Span]] | None = None,
) -> FittedCurve:
    """Plan spans, build the channel, verify every raw sample and the intervals between them
    (``measure``: errors at the samples and per interval) and split failing spans until none
    fails; then ``merge`` the spans that join into one with the same curve (``merged_holds``),
    measured again."""
    spans = plan_spans(fit, cut_fit, count, cuts, target)
    while True:
        channel = build(spans)
        at_samples, between = measure(channel)
        refined = refine(spans, at_samples, between, tolerance, fit, target)
        if refined is None and merge is not None and len(joined := merge(spans)) < len(spans):
            spans, merge = joined, None  # the same curve: measured once more, never split again
            continue
        if refined is None:
            sharp = sum(1 for span in spans if span.sharp)
            return FittedCurve(channel, merged_errors(at_samples, between), sharp, count_corners(spans))
        spans = refined


def vector_errors(channel: Channel, times: object, values: object) -> np.ndarray:
    """Euclidean distance (S,) between ``channel`` at ``times`` and the raw ``values`` (S,) or (S, D)."""
    times = sample_times(times)
    raw, _ = sample_values(values, len(times))
    fitted = np.asarray(channel.evaluate(times), dtype=np.float64).reshape(len(times), -1)
    return np.linalg.norm(fitted - raw, axis=1)


def rotation_errors(channel: RotationChannel, times: object, quaternions: object) -> np.ndarray:
    """Angle in degrees (S,) between ``channel`` at ``times`` and the raw ``quaternions`` (S, 4)."""
    times = sample_times(times)
    raw = unit_quaternions(quaternions, len(times))
    return np.degrees(quat.angle_between(channel.evaluate(times), raw))


def fit_errors(
    channel: Channel | RotationChannel,
    between: Between,
    tolerance: float = np.inf,
    cuts: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """``channel``'s distance (units or radians: ``between``'s) from the raw samples (S,), and
    per interval (S - 1,) the largest from the data between them at the same instants
    (``VERIFY_CHECKS`` points in each, and ``DENSE_CHECKS`` more where that comes near
    ``tolerance``), so that a span straying between its samples fails verification and is split
    there. The intervals of ``cuts`` are not measured (0): a cut steps or eases across on purpose,
    unless ``between`` follows a source, which says what the data does there."""
    times = between.times
    fitted = np.asarray(channel.evaluate(times), dtype=np.float64).reshape(len(times), -1)
    at_samples = between.sample_distances(fitted, between.values)
    if len(times) < 2:
        return at_samples, np.zeros(0)
    detour = between.detours(channel.evaluate, VERIFY_CHECKS)
    if cuts is not None and len(cuts) and between.source is None:
        detour[np.asarray(cuts, dtype=np.int64)] = 0.0
    near = np.flatnonzero(detour >= DENSE_FROM * tolerance)
    if len(near):
        detour[near] = np.maximum(detour[near], between.detours(channel.evaluate, DENSE_CHECKS, near))
    return at_samples, detour


def rotation_fit_errors(
    channel: RotationChannel,
    times: np.ndarray,
    raw: np.ndarray,
    tolerance: float = np.inf,
    cuts: np.ndarray | None = None,
) -> np.ndarray:
    """Degrees (S,): each sample's angle to ``channel``, or more where the channel strays further
    from the slerp to the previous or next sample at the same instants (``fit_errors``, with
    ``tolerance`` in degrees; ``cuts``' intervals are not measured)."""
    at_samples, between = fit_errors(channel, Between(times, raw, rotation=True), np.radians(tolerance), cuts)
    return np.degrees(merged_errors(at_samples, between))


def fit_vector_curve(
    times: object,
    values: object,
    tolerance: float,
    *,
    cut_ratio: float | None = CUT_RATIO,
    pre: str = "constant",
    post: str = "constant",
    smooth: bool = False,
    source: Source | None = None,
    knots: object = None,
) -> FittedCurve:
    """``fit_vector`` with the error at every raw sample and the numbers of cuts and corners."""
    times = sample_times(times)
    raw, scalar = sample_values(values, len(times))
    tolerance = positive(tolerance, "tolerance")
    cut_ratio = optional_ratio(cut_ratio)
    smooth = flag(smooth, "smooth")
    source = optional_source(source)
    count, dimension = raw.shape
    cuts = detect_cuts(np.linalg.norm(np.diff(raw, axis=0), axis=1), tolerance, cut_ratio, np.diff(times))
    between = Between(times, raw, rotation=False, source=source, cuts=cuts, knots=optional_knots(knots))
    if smooth:

        def fit(a: int, b: int, target: float) -> SpanFit:
            return fixed_span(times, raw, between.velocities, a, b, target, between)
    else:

        def fit(a: int, b: int, target: float) -> SpanFit:
            return fit_vector_span(times, raw, a, b, target, between)

    def build(spans: list[Span]) -> Channel:
        if not spans:
            zero = np.zeros((1, dimension))
            value = raw[:, 0] if scalar else raw
            return Channel(times, value, tangent_in=zero, tangent_out=zero, pre=pre, post=post)
        indices, tangent_in, tangent_out = key_arrays(spans, dimension)
        rule_out = [span.fit.rule_out for span in spans] + ["fixed"]
        keys = raw[indices]
        return Channel(
            times[indices],
            keys[:, 0] if scalar else keys,
            rule_in="fixed",
            rule_out=rule_out,
            tangent_in=tangent_in,
            tangent_out=tangent_out,
            pre=pre,
            post=post,
        )

    def hold(i: int) -> SpanFit:
        if source is not None:  # the closest of the hold and the other two-sample fits
            return fit_vector_span(times, raw, i, i + 1, tolerance * TARGET_MARGIN, between)
        zero = np.zeros(dimension)
        return SpanFit(zero, zero.copy(), 0.0, step=True)

    return fit_loop(
        count,
        cuts,
        tolerance,
        tolerance * TARGET_MARGIN,
        fit,
        hold,
        build,
        lambda channel: fit_errors(channel, between, tolerance, cuts),
        lambda spans: merged_holds(spans, raw),
    )


def fit_rotation_curve(
    times: object,
    quaternions: object,
    angle_tolerance_degrees: float,
    *,
    cut_ratio: float | None = CUT_RATIO,
    pre: str = "constant",
    post: str = "constant",
    smooth: bool = False,
    source: Source | None = None,
    knots: object = None,
) -> FittedCurve:
    """``fit_rotation`` with the angle (degrees) at every raw sample and the numbers of cuts
    and corners."""
    times = sample_times(times)
    raw = quat.align_hemisphere(unit_quaternions(quaternions, len(times)))
    tolerance = positive(angle_tolerance_degrees, "angle_tolerance")
    cut_ratio = optional_ratio(cut_ratio)
    smooth = flag(smooth, "smooth")
    source = optional_source(source)
    count = len(times)
    steps = np.degrees(quat.angle_between(raw[:-1], raw[1:]))
    cuts = detect_cuts(steps, tolerance, cut_ratio, np.diff(times))
    between = Between(times, raw, rotation=True, source=source, cuts=cuts, knots=optional_knots(knots))
    if smooth:

        def fit(a: int, b: int, target: float) -> SpanFit:
            return fixed_span(times, raw, between.velocities, a, b, target, between)
    else:

        def fit(a: int, b: int, target: float) -> SpanFit:
            return fit_rotation_span(times, raw, a, b, target, between)

    def build(spans: list[Span]) -> RotationChannel:
        if not spans:
            zero = np.zeros((1, 4))
            return RotationChannel(
                times, raw, interpolation="cubic", tangent_in=zero, tangent_out=zero, pre=pre, post=post
            )
        indices, tangent_in, tangent_out = key_arrays(spans, 4)
        return RotationChannel(
            times[indices],
            raw[indices],
            interpolation="cubic",
            tangent_in=tangent_in,
            tangent_out=tangent_out,
            pre=pre,
            post=post,
        )

    def ease(i: int) -> SpanFit:
        if source is not None:  # the closest of the ease and the other two-sample fits
            return cut_rotation_span(times, raw, i, np.radians(tolerance) * TARGET_MARGIN, between)
        return SpanFit(np.zeros(4), np.zeros(4), 0.0, ease=True)

    return fit_loop(
        count,
        cuts,
        tolerance,
        np.radians(tolerance) * TARGET_MARGIN,
        fit,
        ease,
        build,
        lambda channel: tuple(
            np.degrees(part) for part in fit_errors(channel, between, np.radians(tolerance), cuts)
        ),
    )


def fit_vector(
    times: object,
    values: object,
    tolerance: float,
    *,
    cut_ratio: float | None = CUT_RATIO,
    pre: str = "constant",
    post: str = "constant",
    smooth: bool = False,
    source: Source | None = None,
    knots: object = None,
) -> Channel:
    """A ``Channel`` of cubic Hermite keys within ``tolerance`` (Euclidean) of every raw sample.

    ``values`` (S,) gives a scalar channel, (S, D) a vector one; keys are a subset of the
    sample times (the first and last always) with ``fixed`` in/out tangents. ``cut_ratio=None``
    turns cut detection off; ``smooth=True`` gives each key one tangent (C1 but at cuts).
    Between samples the curve follows ``source`` (times → values: the channel the samples came
    from, measured there at ``knots`` too, the times where it may bend or jump: its keys), or
    by default the band between the samples played straight and played smoothly.
    """
    return fit_vector_curve(**locals()).channel  # its parameters are fit_vector_curve's, by name


def fit_rotation(
    times: object,
    quaternions: object,
    angle_tolerance_degrees: float,
    *,
    cut_ratio: float | None = CUT_RATIO,
    pre: str = "constant",
    post: str = "constant",
    smooth: bool = False,
    source: Source | None = None,
    knots: object = None,
) -> RotationChannel:
    """A ``cubic`` ``RotationChannel`` within ``angle_tolerance_degrees`` of every raw rotation.

    ``quaternions`` (S, 4), x, y, z, w, are normalized and hemisphere-aligned first; the bound
    is the true angle between the normalized fitted and the raw rotation. ``smooth=True`` gives
    each key one tangent (C1 but at cuts and the corners ``FittedCurve.corners`` counts).
    Between samples the curve follows ``source`` (times → unit quaternions: the channel the
    samples came from, measured there at ``knots`` too, as for ``fit_vector``), or by default
    the slerp joining them.
    """
    return fit_rotation_curve(**locals()).channel  # its parameters are fit_rotation_curve's, by name
