"""One cubic Hermite span fitted to raw samples: closed-form least squares for its two tangents.

Between two kept keys ``a`` and ``b`` the span's end values are the raw samples there, so the
curve ``h00 p0 + h01 p1 + h10 m0 + h11 m1`` (``u`` = normalized time, ``m = (t1 - t0) v``) is
linear in the tangents ``m0, m1``: a 2×2 normal system shared by every component. A few Lawson
reweighting steps (weights grow with the error) then move the least-squares answer towards the
minimax one, which is what a max-error bound rewards. Rotations are fitted on the 4 quaternion
components, but only the part of the residual across the unit sphere counts (normalization
removes the radial part), which makes an 8×8 system; errors are the true angles. A span's
error also counts how far it strays from the data between its samples (``between``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np

from player.animation.fitting.between import (
    ADJACENT_CHECKS,
    ARC_CHECKS,
    DENSE_CHECKS,
    DENSE_FROM,
    Between,
    arc_axes,
    hermite_basis,
    quaternion_angles,
    row_lengths,
)
from player.errors import InvalidArgumentError

#: Lawson reweighting steps after the least-squares solution (each one is a weighted solve).
LAWSON_STEPS = 8
#: A least-squares max error above this multiple of the target is not worth reweighting.
LAWSON_REACH = 2.0
#: Tangents and error of span [a, b] of ``times``/``values`` within a target: (times, values, a, b, target).
SpanFitter = Callable[[np.ndarray, np.ndarray, int, int, float], "SpanFit"]
#: Relative Tikhonov weight pulling the tangents towards the chord, used only when the 2×2
#: system is (nearly) singular (interior samples bunched at one end).
RIDGE = 1e-10


@dataclass(frozen=True)
class SpanFit:
    """Tangents of one fitted span in value per second, its max error at the raw samples and
    between them, and whether it holds one value: its first until its last sample (``step``:
    where the data between two samples is a step's hold), or, with ``step_next`` too, its last
    from just after its first sample (a ``step_next`` key's jump)."""

    tangent_out: np.ndarray
    tangent_in: np.ndarray
    max_error: float
    step: bool = False
    step_next: bool = False
    #: The zero-tangent ease across a rotation cut (a rotation channel cannot hold).
    ease: bool = False

    @property
    def rule_out(self) -> str:
        """The out tangent rule of the span's first key: ``fixed``, or its hold's."""
        return ("step_next" if self.step_next else "step") if self.step else "fixed"


class _Span:
    """The interior samples of span [a, b] with the parts of the curve that do not depend on m."""

    def __init__(self, times: np.ndarray, values: np.ndarray, a: int, b: int) -> None:
        self.a, self.b, self.start = a, b, times[a]
        self.duration = times[b] - times[a]
        self.p0, self.p1 = values[a], values[b]
        self.chord = self.p1 - self.p0
        self.samples = values[a + 1 : b]
        self.u = u = (times[a + 1 : b] - times[a]) / self.duration
        h00, h01, h10, h11 = hermite_basis(u)
        self.fixed = h00[:, None] * self.p0 + h01[:, None] * self.p1
        self.basis = np.stack([h10, h11], axis=1)
        #: ``check_curve``'s parts that do not depend on m, made on first use.
        self._checks: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None

    @cached_property
    def projected_fixed(self) -> np.ndarray:
        """The fixed part of the curve at the interior samples with each sample's own direction
        taken out (``_projected_least_squares``; the same at every Lawson step)."""
        q = self.samples
        return self.fixed - q * np.add.reduce(q * self.fixed, axis=1, keepdims=True)

    def check_curve(self, between: Between) -> tuple[Callable[[np.ndarray], np.ndarray], np.ndarray]:
        """The span's curve at the ``ARC_CHECKS`` points inside each of its intervals (u-space
        tangents → (n, D) points, as ``at_times(m)`` gives them there, bit for bit) and the data
        at those points (``between.checks``): the times and the basis there are found once for
        the span, not at each of a fit's trials of tangents."""
        if self._checks is None:
            intervals = np.arange(self.a, self.b)
            at = between.instants(intervals, ARC_CHECKS)
            h00, h01, h10, h11 = hermite_basis((at - self.start) / self.duration)
            fixed = h00[:, None] * self.p0 + h01[:, None] * self.p1
            self._checks = (fixed, h10[:, None], h11[:, None], between.checks[intervals].reshape(len(at), -1))
        fixed, h10, h11, data = self._checks
        return (lambda m: fixed + h10 * m[0] + h11 * m[1]), data

    def curve(self, m: np.ndarray) -> np.ndarray:
        """The span's values at the interior samples for u-space tangents ``m`` (2, D)."""
        return self.fixed + self.basis @ m

    def at_times(self, m: np.ndarray) -> Callable[[np.ndarray], np.ndarray]:
        """The span's curve for u-space tangents ``m`` (2, D) as a function of time."""

        def curve(at: np.ndarray) -> np.ndarray:
            h00, h01, h10, h11 = hermite_basis((at - self.start) / self.duration)
            return h00[:, None] * self.p0 + h01[:, None] * self.p1 + h10[:, None] * m[0] + h11[:, None] * m[1]

        return curve

    def least_squares(self, weights: np.ndarray) -> np.ndarray:
        """Tangents (2, D) minimizing the weighted squared distance to the samples."""
        weighted = self.basis * weights[:, None]
        normal = weighted.T @ self.basis
        rhs = weighted.T @ (self.samples - self.fixed)
        trace = np.trace(normal)
        if np.linalg.det(normal) > RIDGE * trace * trace:
            return np.linalg.solve(normal, rhs)
        ridge = RIDGE * trace
        return np.linalg.solve(normal + ridge * np.eye(2), rhs + ridge * self.chord)

    def u_tangents(self, fit: SpanFit) -> np.ndarray:
        """``fit``'s tangents in u space (2, D), as ``curve`` takes them."""
        return np.stack([fit.tangent_out, fit.tangent_in]) * self.duration

    def result(self, m: np.ndarray, error: float) -> SpanFit:
        """``SpanFit`` of u-space tangents ``m``: scaled to value per second."""
        return SpanFit(m[0] / self.duration, m[1] / self.duration, float(error))

    def linear(self) -> SpanFit:
        """The straight span (both tangents the chord), exact when there is no interior sample."""
        slope = self.chord / self.duration
        return SpanFit(slope, slope.copy(), 0.0)

    def quadratic(self) -> np.ndarray:
        """U-space tangents (2, D) of the parabola through the ends and the one interior sample.

        Two unknowns, one sample: the least squares has no unique answer, and the parabola is
        the smoothest exact one (a Hermite span reproduces any quadratic).
        """
        u1 = self.u[0]
        curvature = (self.samples[0] - self.p0 - self.chord * u1) / (u1 * u1 - u1)
        slope = self.chord - curvature
        return np.stack([slope, slope + 2.0 * curvature])


def lawson_weights(weights: np.ndarray, errors: np.ndarray) -> np.ndarray:
    """One Lawson step: weights scaled by the errors (floored so no sample drops out), summing to 1.

    Errors all zero (a rotation span exact at its samples, off only between them) leave the
    weights as they are: there is nothing to reweight by."""
    floor = 1e-3 * errors.max()
    updated = weights * np.maximum(errors, floor)
    total = updated.sum()
    return updated / total if total > 0.0 else weights


def lawson_worst(
    span: _Span,
    m: np.ndarray,
    between: Between,
    at_samples: float,
    best_error: float,
    step: int,
    target: float,
) -> float:
    """A Lawson step's error for u-space tangents ``m``: the largest of ``at_samples`` and the
    span's detour (``span_detour``), which is measured only where it can matter. A step whose
    samples alone are no better than the best seen is never kept, and at the first step past
    reach (``LAWSON_REACH``) it stops the search either way, so its detour, most of a step's
    work, would change nothing."""
    if at_samples >= best_error and (step > 0 or at_samples > LAWSON_REACH * target):
        return float(at_samples)
    return max(float(at_samples), span_detour(span, m, between))


def fit_vector_span(
    times: np.ndarray, values: np.ndarray, a: int, b: int, target: float, between: Between | None = None
) -> SpanFit:
    """Tangents of span [a, b] of (S, D) ``values`` and its max Euclidean error, at the samples
    inside and between all of its samples (``span_detour``; ``between`` default: the band
    between the samples played straight and played smoothly).

    Least squares first; Lawson steps follow while the error is above ``target`` but within
    reach of it, keeping the best tangents seen (three samples: ``short_span``; two:
    ``adjacent_vector_span``; samples that all hold one value: that value, flat, where it meets
    ``target``). Following a source, a hold (``SpanFit.step``: of the first value
    until the last sample, or of the last from just after the first) is taken where no curve
    meets ``target`` and it is closer: a stepped source holds, a ``step_next`` one jumps first.
    """
    between = Between(times, values, rotation=False) if between is None else between
    span = _Span(times, values, a, b)
    if b - a > 2 and (span.samples == span.p0).all() and (span.p1 == span.p0).all():
        flat = replace(held_span(span, between, target), step=False)
        if flat.max_error <= target:  # samples that hold: flat, exactly (least squares rounds)
            return flat
    if b - a < 2:
        fit = adjacent_vector_span(span, between, target)
    elif b - a == 2:
        fit = short_span(span, fit_vector_span, between, target)
    else:
        fit = least_squares_vector_span(span, between, target)
    if between.source is None or fit.max_error <= target:
        return fit
    return min((fit, *(held_span(span, between, target, last) for last in (False, True))), key=_error)


def _error(fit: SpanFit) -> float:
    """A fit's max error, what candidates are compared by (the first of equals wins)."""
    return fit.max_error


def least_squares_vector_span(span: _Span, between: Between, target: float) -> SpanFit:
    """``fit_vector_span``'s least squares and Lawson steps for a span with two or more samples inside."""
    weights = np.full(len(span.samples), 1.0 / len(span.samples))
    best_m, best_error = None, np.inf
    for step in range(LAWSON_STEPS + 1):
        m = span.least_squares(weights)
        errors = row_lengths(span.curve(m) - span.samples)
        worst = lawson_worst(span, m, between, errors.max(), best_error, step, target)
        if worst < best_error:
            best_m, best_error = m, worst
        if best_error <= target or (step == 0 and worst > LAWSON_REACH * target) or worst == 0.0:
            break
        weights = lawson_weights(weights, errors)
    if best_m is None:  # every error was NaN: arithmetic gone wrong, never a fit to return
        raise InvalidArgumentError(
            f"samples {span.a}..{span.b} cannot be fitted: the fit's errors are not finite"
        )
    return span.result(best_m, best_error)


def held_span(span: _Span, between: Between, target: float, last: bool = False) -> SpanFit:
    """The span holding its first value until its last sample (a ``step`` out rule), or with
    ``last`` its last value from just after its first sample (``step_next``: a source keyed so
    had been fitted by neither, 1.0 off its jump), with its error measured as a curve's is
    (``curve_error``: it had been measured at fewer points than the curve it competes with, and
    could win where it was further off)."""
    value = span.p1 if last else span.p0

    def hold(at: np.ndarray) -> np.ndarray:  # points strictly inside the span's intervals
        return np.broadcast_to(value, (len(at), len(value)))

    inside = float(row_lengths(span.samples - value).max()) if len(span.samples) else 0.0
    zero = np.zeros_like(span.chord)
    error = curve_error(span, hold, inside, between, target)
    return SpanFit(zero, zero.copy(), error, step=True, step_next=last)


def adjacent_vector_span(span: _Span, between: Between, target: float) -> SpanFit:
    """The two-sample ``span`` closest to the data between its samples: the straight line
    (exact for samples played straight), or, following a source, the closer of the line and a
    cubic fitted to the data inside (an authored curve bends between its samples)."""
    line = span.linear()
    if between.source is None:
        return line
    return closest(span, (line, dense_fit(fit_vector_span, between, span.a, span.b, target)), between, target)


def span_error(span: _Span, m: np.ndarray, between: Between, target: float) -> float:
    """The span's largest error for u-space tangents ``m`` (``curve_error``)."""
    inside = between.sample_distances(span.curve(m), span.samples).max() if len(span.samples) else 0.0
    return curve_error(span, span.at_times(m), float(inside), between, target)


def curve_error(
    span: _Span, curve: Callable[[np.ndarray], np.ndarray], inside: float, between: Between, target: float
) -> float:
    """The largest error of ``curve`` (times → values) over ``span``: ``inside``, its error at
    the samples inside, and its distance from the data between all of its samples (a span of
    two samples, which the verification cannot split, at each of ``ADJACENT_CHECKS``' point
    counts, and at ``DENSE_CHECKS`` where those come within ``DENSE_FROM`` of ``target``)."""
    intervals = np.arange(span.a, span.b)
    if len(span.samples):
        return max(inside, float(between.detours(curve, ARC_CHECKS, intervals).max()))
    error = max(float(between.detours(curve, count, intervals).max()) for count in ADJACENT_CHECKS)
    if error >= DENSE_FROM * target:
        error = max(error, float(between.detours(curve, DENSE_CHECKS, intervals).max()))
    return error


def closest(
    span: _Span, fits: tuple[SpanFit, ...], between: Between, target: float, *others: SpanFit
) -> SpanFit:
    """Of ``fits`` (tangents for ``span``, each measured here: ``span_error``) and ``others``
    (measured already), the one with the smallest error."""
    measured = [
        replace(fit, max_error=span_error(span, span.u_tangents(fit), between, target)) for fit in fits
    ]
    return min([*measured, *others], key=lambda fit: fit.max_error)


def dense_fit(fitter: SpanFitter, between: Between, a: int, b: int, target: float) -> SpanFit:
    """``fitter``'s tangents for span [a, b] fitted to its samples and the data between them
    (``Between.span_samples``): where a short span's few samples do not say how a source bends."""
    times, values = between.span_samples(a, b)
    return fitter(times, values, 0, len(times) - 1, target)


def short_span(span: _Span, fitter: SpanFitter, between: Between, target: float) -> SpanFit:
    """A span of three samples: the parabola through them (``_Span.quadratic``), or, following a
    source, the closer of it and ``dense_fit``'s (a cubic source is a cubic between any two of
    its samples, which the parabola is not: the fit stopped at two-sample spans)."""
    m = span.quadratic()
    parabola = span.result(m, span_error(span, m, between, target))
    if between.source is None:
        return parabola
    return closest(span, (dense_fit(fitter, between, span.a, span.b, target),), between, target, parabola)


def _projected_least_squares(span: _Span, weights: np.ndarray, anchor: np.ndarray) -> np.ndarray:
    """Tangents (2, 4) minimizing the weighted residual across the sphere, Σ w |P_j h(u_j)|².

    ``P_j = I - q_j q_jᵀ`` removes the direction of sample j (which normalization ignores), so
    the unknowns m0, m1 couple: an 8×8 system ``Σ w [h10 P; h11 P]ᵀ[h10 P; h11 P]``. A tiny
    ridge towards ``anchor`` (the plain least squares) fixes the radial parts it cannot see.
    """
    h10, h11 = span.basis[:, 0], span.basis[:, 1]
    q = span.samples
    projected_fixed = span.projected_fixed
    normal = np.empty((8, 8))
    rhs = np.empty(8)
    for row, left in enumerate((h10, h11)):
        weighted = weights * left
        for col, right in enumerate((h10, h11)):
            c = weighted * right
            block = c.sum() * _IDENTITY4 - (q * c[:, None]).T @ q
            normal[4 * row : 4 * row + 4, 4 * col : 4 * col + 4] = block
        rhs[4 * row : 4 * row + 4] = -(weighted @ projected_fixed)
    ridge = 1e-6 * np.trace(normal) / 8.0
    solution = np.linalg.solve(normal + ridge * _IDENTITY8, rhs + ridge * anchor.reshape(8))
    return solution.reshape(2, 4)


_IDENTITY4 = np.eye(4)
_IDENTITY8 = np.eye(8)
for _identity in (_IDENTITY4, _IDENTITY8):
    _identity.setflags(write=False)


def span_detour(span: _Span, m: np.ndarray, between: Between, count: int = ARC_CHECKS) -> float:
    """How far the span's curve (u-space tangents ``m``) strays from the data between its
    samples (``between``, at ``count`` points inside each interval, at the same instants). A
    vector cubic can bulge between samples it fits (three times the tolerance on a 30 fps
    capture's hips); the component-wise rotation cubic can pass near zero length between two
    samples and swing round there (72° off between two walk samples fitted within 0.5°), or keep
    to the arc but lead or lag along it (2.26° at 0.5°): counting this in the span's error keeps
    the tolerance between samples too."""
    if count == ARC_CHECKS and not len(between.knot_times):  # the points made once per span
        curve, data = span.check_curve(between)
        return float(between.distances(curve(m), data).max())
    return float(between.detours(span.at_times(m), count, np.arange(span.a, span.b)).max())


def slerp_span(span: _Span) -> SpanFit:
    """A span of two samples as the cubic whose end tangents are the slerp's: it keeps time
    with the slerp between them (within 0.0013° over 60°, 0.01° over 90°) where the chord's
    (the normalized straight line) led and lagged (0.27°, 0.92°)."""
    normal, arc = arc_axes(span.p0, span.p1)
    start = arc * normal
    end = arc * (np.cos(arc) * normal - np.sin(arc) * span.p0)
    return span.result(np.stack([start, end]), 0.0)


def adjacent_rotation_span(span: _Span, between: Between, target: float) -> SpanFit:
    """The two-sample ``span`` closest to the data between its samples: the slerp's own
    tangents (``slerp_span``: the samples played straight), or, following a source, the closer
    of those and a cubic fitted to the source inside the interval."""
    slerp = slerp_span(span)
    if between.source is None:
        return slerp
    return closest(
        span, (slerp, dense_fit(fit_rotation_span, between, span.a, span.b, target)), between, target
    )


def fit_rotation_span(
    times: np.ndarray, quaternions: np.ndarray, a: int, b: int, target: float, between: Between | None = None
) -> SpanFit:
    """Cubic (component-wise Hermite, normalized) tangents of span [a, b] and its max angle (radians).

    ``quaternions`` are unit and hemisphere-aligned. Plain least squares on the 4 components
    seeds a projected least squares (weights 1/|h|², so the error is the normalized one),
    then Lawson steps as for vectors; the best tangents seen are kept. A span's error is the
    largest of its angles at the samples and its detour from the data between them
    (``span_detour``; ``between`` default: the slerps joining the samples).
    """
    between = Between(times, quaternions, rotation=True) if between is None else between
    span = _Span(times, quaternions, a, b)
    if b - a < 2:
        return adjacent_rotation_span(span, between, target)
    if b - a == 2:
        return short_span(span, fit_rotation_span, between, target)
    count = len(span.samples)
    m = span.least_squares(np.full(count, 1.0 / count))
    curve = span.curve(m)
    errors = quaternion_angles(curve, span.samples)
    best_m, best_error = m, max(errors.max(), span_detour(span, m, between))
    if best_error <= target:
        return span.result(best_m, best_error)
    anchor = m
    lawson = np.full(count, 1.0 / count)
    for step in range(LAWSON_STEPS + 1):
        lengths_squared = np.maximum(np.add.reduce(curve * curve, axis=1), 1e-12)
        m = _projected_least_squares(span, lawson / lengths_squared, anchor)
        curve = span.curve(m)
        errors = quaternion_angles(curve, span.samples)
        worst = lawson_worst(span, m, between, errors.max(), best_error, step, target)
        if worst < best_error:
            best_m, best_error = m, worst
        if best_error <= target or worst == 0.0 or (step == 0 and worst > LAWSON_REACH * target):
            break
        lawson = lawson_weights(lawson, errors)
    return span.result(best_m, best_error)


def cut_rotation_span(
    times: np.ndarray, quaternions: np.ndarray, a: int, target: float, between: Between
) -> SpanFit:
    """A cut's span [a, a + 1] following a source: the closer to it of the cut's ease (zero
    tangents) and ``fit_rotation_span``'s (the slerp's tangents, a cubic fitted to the source):
    fast authored motion taken for a cut is followed, a step eases."""
    span = _Span(times, quaternions, a, a + 1)
    ease = SpanFit(np.zeros(4), np.zeros(4), 0.0, ease=True)
    return closest(
        span, (ease,), between, target, fit_rotation_span(times, quaternions, a, a + 1, target, between)
    )


def fixed_span(
    times: np.ndarray,
    values: np.ndarray,
    velocities: np.ndarray,
    a: int,
    b: int,
    target: float,
    between: Between,
) -> SpanFit:
    """Span [a, b] of a smooth fit with the given tangents (``velocities`` at its keys, value per
    second; rotations: per component) and its max error, at the samples inside and between all
    of its samples (distances and data: ``between``'s): nothing is free.

    A span of two adjacent samples whose detour is over ``target`` (``span_error``) gives up
    the shared tangents for the default fit's two-sample span (``fit_vector_span``,
    ``fit_rotation_span``), which follows the data there: the one place a smooth fit keeps a
    corner, so that every fit ends.
    """
    span = _Span(times, values, a, b)
    m = np.stack([velocities[a], velocities[b]]) * span.duration
    error = span_error(span, m, between, target)
    if b - a < 2 and error > target:
        fitter = fit_rotation_span if between.rotation else fit_vector_span
        return fitter(times, values, a, b, target, between)
    return SpanFit(velocities[a], velocities[b], float(error))  # as given: m / duration would round
