"""One cubic Hermite span fitted to raw samples: closed-form least squares for its two tangents.

Between two kept keys ``a`` and ``b`` the span's end values are the raw samples there, so the
curve ``h00 p0 + h01 p1 + h10 m0 + h11 m1`` (``u`` = normalized time, ``m = (t1 - t0) v``) is
linear in the tangents ``m0, m1``: a 2×2 normal system shared by every component. A few Lawson
reweighting steps (weights grow with the error) then move the least-squares answer towards the
minimax one, which is what a max-error bound rewards. Rotations are fitted on the 4 quaternion
components, but only the part of the residual across the unit sphere counts (normalization
removes the radial part), which makes an 8×8 system; errors are the true angles.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from player.errors import InvalidArgumentError

#: Lawson reweighting steps after the least-squares solution (each one is a weighted solve).
LAWSON_STEPS = 8
#: A least-squares max error above this multiple of the target is not worth reweighting.
LAWSON_REACH = 2.0
#: Relative Tikhonov weight pulling the tangents towards the chord, used only when the 2×2
#: system is (nearly) singular (interior samples bunched at one end).
RIDGE = 1e-10


@dataclass(frozen=True)
class SpanFit:
    """Tangents of one fitted span in value per second, and its max error at the raw samples."""

    tangent_out: np.ndarray
    tangent_in: np.ndarray
    max_error: float


def hermite_basis(u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The Hermite basis ``h00, h01, h10, h11`` at ``u`` (weights of p0, p1, m0, m1)."""
    u2 = u * u
    u3 = u2 * u
    return 2.0 * u3 - 3.0 * u2 + 1.0, 3.0 * u2 - 2.0 * u3, u3 - 2.0 * u2 + u, u3 - u2


class _Span:
    """The interior samples of span [a, b] with the parts of the curve that do not depend on m."""

    def __init__(self, times: np.ndarray, values: np.ndarray, a: int, b: int) -> None:
        self.duration = times[b] - times[a]
        self.p0, self.p1 = values[a], values[b]
        self.chord = self.p1 - self.p0
        self.samples = values[a + 1 : b]
        self.u = u = (times[a + 1 : b] - times[a]) / self.duration
        h00, h01, h10, h11 = hermite_basis(u)
        self.fixed = h00[:, None] * self.p0 + h01[:, None] * self.p1
        self.basis = np.stack([h10, h11], axis=1)

    def curve(self, m: np.ndarray) -> np.ndarray:
        """The span's values at the interior samples for u-space tangents ``m`` (2, D)."""
        return self.fixed + self.basis @ m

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


def fit_vector_span(times: np.ndarray, values: np.ndarray, a: int, b: int, target: float) -> SpanFit:
    """Tangents of span [a, b] of (S, D) ``values`` and its max Euclidean error.

    Least squares first; Lawson steps follow while the error is above ``target`` but within
    reach of it, keeping the best tangents seen.
    """
    span = _Span(times, values, a, b)
    if b - a < 2:
        return span.linear()
    if b - a == 2:
        m = span.quadratic()
        return span.result(m, row_lengths(span.curve(m) - span.samples).max())
    weights = np.full(len(span.samples), 1.0 / len(span.samples))
    best_m, best_error = None, np.inf
    for step in range(LAWSON_STEPS + 1):
        m = span.least_squares(weights)
        errors = row_lengths(span.curve(m) - span.samples)
        worst = errors.max()
        if worst < best_error:
            best_m, best_error = m, worst
        if best_error <= target or (step == 0 and worst > LAWSON_REACH * target) or worst == 0.0:
            break
        weights = lawson_weights(weights, errors)
    if best_m is None:  # every error was NaN: arithmetic gone wrong, never a fit to return
        raise InvalidArgumentError(f"samples {a}..{b} cannot be fitted: the fit's errors are not finite")
    return span.result(best_m, best_error)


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


def _projected_least_squares(span: _Span, weights: np.ndarray, anchor: np.ndarray) -> np.ndarray:
    """Tangents (2, 4) minimizing the weighted residual across the sphere, Σ w |P_j h(u_j)|².

    ``P_j = I - q_j q_jᵀ`` removes the direction of sample j (which normalization ignores), so
    the unknowns m0, m1 couple: an 8×8 system ``Σ w [h10 P; h11 P]ᵀ[h10 P; h11 P]``. A tiny
    ridge towards ``anchor`` (the plain least squares) fixes the radial parts it cannot see.
    """
    h10, h11 = span.basis[:, 0], span.basis[:, 1]
    q = span.samples
    projected_fixed = span.fixed - q * np.add.reduce(q * span.fixed, axis=1, keepdims=True)
    normal = np.empty((8, 8))
    identity = np.eye(4)
    for row, left in enumerate((h10, h11)):
        for col, right in enumerate((h10, h11)):
            c = weights * left * right
            normal[4 * row : 4 * row + 4, 4 * col : 4 * col + 4] = c.sum() * identity - (q * c[:, None]).T @ q
    rhs = -np.concatenate([(weights * h10) @ projected_fixed, (weights * h11) @ projected_fixed])
    ridge = 1e-6 * np.trace(normal) / 8.0
    solution = np.linalg.solve(normal + ridge * np.eye(8), rhs + ridge * anchor.reshape(8))
    return solution.reshape(2, 4)


#: Points per interval between consecutive samples where a span's fit measures its distance to
#: the slerp joining them (evenly spaced inside the interval, the midpoint among them).
ARC_CHECKS = 9


def interval_points(times: np.ndarray, count: int) -> np.ndarray:
    """``count`` evenly spaced points inside each interval of the increasing ``times``, in order:
    ((len(times) - 1) * count,)."""
    fractions = np.arange(1, count + 1) / (count + 1)
    return (times[:-1, None] + np.diff(times)[:, None] * fractions).reshape(-1)


def slerp_distances(
    points: np.ndarray, starts: np.ndarray, ends: np.ndarray, fractions: np.ndarray
) -> np.ndarray:
    """Angle (radians) of each rotation ``points`` (n, 4; any length, 0 counts as π) from the
    slerp from unit ``starts`` to unit ``ends`` (n, 4, sign-aligned) at ``fractions`` (n,) of
    the way: where a channel playing straight from one sample to the next is at that instant.

    The slerp turns ``starts`` towards the unit quaternion at right angles to it in the keys'
    plane; q and -q are the same rotation (``quaternion_angles``). Closed form."""
    normal, arc = _arc_axes(starts, ends)
    along = fractions * arc
    return quaternion_angles(points, np.cos(along)[:, None] * starts + np.sin(along)[:, None] * normal)


def _arc_axes(starts: np.ndarray, ends: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The unit quaternion at right angles to each unit ``starts`` in its plane with ``ends``
    (sign-aligned), and the angle between them (0, with a zero axis, where they are one)."""
    cos_arc = np.clip(np.add.reduce(starts * ends, axis=-1), -1.0, 1.0)
    normal = ends - cos_arc[..., None] * starts
    normal_length = row_lengths(normal.reshape(-1, 4)).reshape(cos_arc.shape)
    flat = normal_length < 1e-12  # the samples are one rotation
    normal = normal / np.where(flat, 1.0, normal_length)[..., None]
    return np.where(flat[..., None], 0.0, normal), np.where(flat, 0.0, np.arctan2(normal_length, cos_arc))


def detour_angle(span: _Span, m: np.ndarray, checks: int = ARC_CHECKS) -> float:
    """How far (radians) the normalized curve strays from the slerps joining consecutive
    samples, at the same instants (``checks`` points inside each interval). The component-wise
    cubic can pass near zero length between two samples it fits and swing round there (72° off
    between two walk samples fitted within 0.5°), or keep to the arc but lead or lag along it
    (2.26° at 0.5°); counting this in the span's error keeps the tolerance between samples too."""
    ends = np.concatenate([[0.0], span.u, [1.0]])
    points = np.concatenate([span.p0[None], span.samples, span.p1[None]])

    def curve(u: np.ndarray) -> np.ndarray:
        h00, h01, h10, h11 = hermite_basis(u)
        return h00[:, None] * span.p0 + h01[:, None] * span.p1 + h10[:, None] * m[0] + h11[:, None] * m[1]

    return float(interval_detours(curve, ends, points, checks).max())


def interval_detours(
    curve: Callable[[np.ndarray], np.ndarray],
    times: np.ndarray,
    points: np.ndarray,
    count: int,
    intervals: np.ndarray | None = None,
) -> np.ndarray:
    """Radians, per interval between samples ``points`` (at ``times``; only ``intervals``, the
    indices of their first samples, when given): how far ``curve`` (rotations at given times)
    strays from the slerp joining them at the same instants, at ``count`` points
    (``interval_points``'s)."""
    first = np.arange(len(times) - 1) if intervals is None else np.asarray(intervals, dtype=np.int64)
    fractions = np.arange(1, count + 1) / (count + 1)
    at = (times[first, None] + (times[first + 1] - times[first])[:, None] * fractions).reshape(-1)
    starts = np.repeat(points[first], count, axis=0)
    finishes = np.repeat(points[first + 1], count, axis=0)
    distances = slerp_distances(curve(at), starts, finishes, np.tile(fractions, len(first)))
    return distances.reshape(len(first), count).max(axis=1)


def slerp_span(span: _Span) -> SpanFit:
    """A span of two samples as the cubic whose end tangents are the slerp's: it keeps time
    with the slerp between them (within 0.0013° over 60°, 0.01° over 90°) where the chord's
    (the normalized straight line) led and lagged (0.27°, 0.92°)."""
    normal, arc = _arc_axes(span.p0, span.p1)
    start = arc * normal
    end = arc * (np.cos(arc) * normal - np.sin(arc) * span.p0)
    return span.result(np.stack([start, end]), 0.0)


def fit_rotation_span(times: np.ndarray, quaternions: np.ndarray, a: int, b: int, target: float) -> SpanFit:
    """Cubic (component-wise Hermite, normalized) tangents of span [a, b] and its max angle (radians).

    ``quaternions`` are unit and hemisphere-aligned. Plain least squares on the 4 components
    seeds a projected least squares (weights 1/|h|², so the error is the normalized one),
    then Lawson steps as for vectors; the best tangents seen are kept. A span's error is the
    largest of its angles at the samples and its detour between them (``detour_angle``).
    """
    span = _Span(times, quaternions, a, b)
    if b - a < 2:
        return slerp_span(span)
    if b - a == 2:
        m = span.quadratic()
        error = max(quaternion_angles(span.curve(m), span.samples).max(), detour_angle(span, m))
        return span.result(m, error)
    count = len(span.samples)
    m = span.least_squares(np.full(count, 1.0 / count))
    curve = span.curve(m)
    errors = quaternion_angles(curve, span.samples)
    best_m, best_error = m, max(errors.max(), detour_angle(span, m))
    if best_error <= target:
        return span.result(best_m, best_error)
    anchor = m
    lawson = np.full(count, 1.0 / count)
    for step in range(LAWSON_STEPS + 1):
        lengths_squared = np.maximum(np.add.reduce(curve * curve, axis=1), 1e-12)
        m = _projected_least_squares(span, lawson / lengths_squared, anchor)
        curve = span.curve(m)
        errors = quaternion_angles(curve, span.samples)
        worst = max(errors.max(), detour_angle(span, m))
        if worst < best_error:
            best_m, best_error = m, worst
        if best_error <= target or worst == 0.0 or (step == 0 and worst > LAWSON_REACH * target):
            break
        lawson = lawson_weights(lawson, errors)
    return span.result(best_m, best_error)


def fixed_vector_span(
    times: np.ndarray, values: np.ndarray, velocities: np.ndarray, a: int, b: int
) -> SpanFit:
    """Span [a, b] with the given tangents (``velocities`` at its keys, value per second) and
    its max Euclidean error at the samples inside: a smooth fit's span, where nothing is free."""
    span = _Span(times, values, a, b)
    fit = SpanFit(velocities[a], velocities[b], 0.0)
    if b - a < 2:
        return fit
    m = np.stack([velocities[a], velocities[b]]) * span.duration
    return replace(fit, max_error=float(row_lengths(span.curve(m) - span.samples).max()))


def fixed_rotation_span(
    times: np.ndarray,
    quaternions: np.ndarray,
    velocities: np.ndarray,
    a: int,
    b: int,
    target: float,
    adjacent_checks: tuple[int, ...],
) -> SpanFit:
    """Span [a, b] of a smooth rotation fit with the given component tangents, and its max angle.

    The error counts the detour between samples, as ``fit_rotation_span``'s does. A span of two
    adjacent samples whose detour is over ``target`` (its largest at each of the
    ``adjacent_checks`` point counts, those of the final verification) gives up the shared
    tangents for the slerp's (``slerp_span``), which keep time with it: the one place a smooth
    fit keeps a corner, so that every fit ends.
    """
    span = _Span(times, quaternions, a, b)
    m = np.stack([velocities[a], velocities[b]]) * span.duration
    if b - a < 2:
        error = max(detour_angle(span, m, checks) for checks in adjacent_checks)
        if error > target:
            return slerp_span(span)
    else:
        error = max(quaternion_angles(span.curve(m), span.samples).max(), detour_angle(span, m))
    return SpanFit(velocities[a], velocities[b], error)  # as given: m / duration would round
