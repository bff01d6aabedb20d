"""Tangent rules and per-span cubic coefficients of a keyframe channel (offline, vectorized).

The seed's last slide: each span's Hermite geometry is ``[p0, p1, (t1-t0) v0, (t1-t0) v1]``
and its coefficients ``[A, B, C, D] = B_hrm · G_hrm``, so evaluation is a Horner step in ``u``.
"""

from __future__ import annotations

import numpy as np

from player.animation.rules import TangentRule
from player.maths.hermite import hermite_coefficients


def key_slopes(times: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Slopes towards the previous and next key, ``(s_left, s_right)``, each (K, D).

    At the first key (no left neighbour) ``s_left`` is ``s_right`` and at the last key
    ``s_right`` is ``s_left``, the endpoint substitution the rules use.
    """
    if len(times) < 2:
        zero = np.zeros_like(values)
        return zero, zero
    spans = np.diff(values, axis=0) / np.diff(times)[:, None]
    s_left = np.concatenate([spans[:1], spans], axis=0)
    s_right = np.concatenate([spans, spans[-1:]], axis=0)
    return s_left, s_right


def smooth_tangents(times: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Catmull-Rom tangents ``(v[i+1]-v[i-1]) / (t[i+1]-t[i-1])``; one-sided slopes at the ends."""
    s_left, s_right = key_slopes(times, values)
    smooth = s_right.copy()
    if len(times) >= 2:
        smooth[-1] = s_left[-1]
    if len(times) >= 3:
        smooth[1:-1] = (values[2:] - values[:-2]) / (times[2:] - times[:-2])[:, None]
    return smooth


def clamped_tangents(times: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Smooth tangents made flat at extrema and limited to 3·min(|s_left|, |s_right|).

    The limit keeps every span monotone between its keys (Fritsch–Carlson), so no overshoot.
    """
    s_left, s_right = key_slopes(times, values)
    smooth = smooth_tangents(times, values)
    limit = 3.0 * np.minimum(np.abs(s_left), np.abs(s_right))
    clamped = np.sign(smooth) * np.minimum(np.abs(smooth), limit)
    if len(times) >= 3:
        interior = clamped[1:-1]
        extremum = (values[1:-1] - values[:-2]) * (values[2:] - values[1:-1]) <= 0.0
        interior[extremum] = 0.0
    return clamped


def resolve_tangents(
    times: np.ndarray,
    values: np.ndarray,
    rule_in: np.ndarray,
    rule_out: np.ndarray,
    given_in: np.ndarray,
    given_out: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """The in and out tangents (K, D) the rules define; ``given_*`` serve the ``fixed`` rule.

    ``step`` and ``step_next`` give a zero out tangent (they hold a value, so the slope is 0).
    A channel with one key has zero tangents: it is constant.
    """
    if len(times) < 2:
        zero = np.zeros_like(values)
        return zero, zero.copy()
    s_left, s_right = key_slopes(times, values)

    def used(rule: TangentRule) -> bool:
        """Whether any key has ``rule`` on either side (the others' tangents are not computed)."""
        return bool(np.any(rule_in == rule) or np.any(rule_out == rule))

    # Smooth and clamped tangents only where some key uses them: a long all-linear channel (a
    # BVH capture's translations, 70 000 keys) spent 15 of its 44 ms on the two.
    smooth = smooth_tangents(times, values) if used(TangentRule.SMOOTH) else None
    clamped = clamped_tangents(times, values) if used(TangentRule.CLAMPED) else None
    by_rule_in = {
        TangentRule.LINEAR: s_left,
        TangentRule.SMOOTH: smooth,
        TangentRule.FIXED: given_in,
        TangentRule.CLAMPED: clamped,
    }
    by_rule_out = {
        TangentRule.LINEAR: s_right,
        TangentRule.SMOOTH: smooth,
        TangentRule.FIXED: given_out,
        TangentRule.CLAMPED: clamped,
    }
    return _select(rule_in, by_rule_in, values), _select(rule_out, by_rule_out, values)


def _select(
    rules: np.ndarray, candidates: dict[TangentRule, np.ndarray | None], values: np.ndarray
) -> np.ndarray:
    """Per key, the candidate tangent of that key's rule (zero for constant and step rules);
    a candidate left None is a rule no key has."""
    tangents = np.zeros_like(values)
    for rule, tangent in candidates.items():
        if tangent is None:
            continue
        chosen = rules == rule
        tangents[chosen] = tangent[chosen]
    return tangents


def span_coefficients(
    times: np.ndarray,
    values: np.ndarray,
    tangent_in: np.ndarray,
    tangent_out: np.ndarray,
    rule_out: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Per span k (key k to k+1): cubic coefficients (K-1, 4, D) as [A, B, C, D], and 1/(t1-t0).

    Tangents are scaled by the span's duration, as the seed's last slide does. A span after a
    ``step`` key holds v[k] and one after ``step_next`` holds v[k+1] (A = B = C = 0).
    """
    durations = np.diff(times)
    scale = durations[:, None]
    coefficients = hermite_coefficients(
        values[:-1], values[1:], tangent_out[:-1] * scale, tangent_in[1:] * scale
    )
    coefficients = np.ascontiguousarray(np.moveaxis(coefficients, 0, 1))
    step_rules = rule_out[:-1]
    for rule, held in ((TangentRule.STEP, values[:-1]), (TangentRule.STEP_NEXT, values[1:])):
        spans = step_rules == rule
        coefficients[spans, :3] = 0.0
        coefficients[spans, 3] = held[spans]
    return coefficients, 1.0 / durations
