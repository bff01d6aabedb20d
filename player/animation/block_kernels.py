"""Compiled inner loops of block sampling: span search, the matrix-form product and slerp.

A block's work per instance is a few dozen flops; in numpy each step is a pass over memory
and, at a thousand instances, a call costs as much as its arithmetic. These loops do each
step for all instances in one pass (numba, compiled once and cached like ``world_kernel``).
They compute what the numpy formulas in ``key_block``, ``curve_block`` and
``rotation_block`` describe, so both access modes give the same bits.
"""

from __future__ import annotations

import math

import numba
import numpy as np

_jit = numba.njit(cache=True, nogil=True, boundscheck=False)


@_jit
def _search(times, t):  # pragma: no cover - compiled by numba
    """Span of ``t``: the last key at or before it (0 before the first), by binary search.

    The same as ``max(searchsorted(times, t, side="right") - 1, 0)``.
    """
    low, high = 0, times.shape[0]
    while low < high:
        middle = (low + high) >> 1
        if times[middle] <= t:
            low = middle + 1
        else:
            high = middle
    return max(low - 1, 0)


@_jit
def locate_spans(local_time, times, bounds, inv_dt, cursors, sequential, spans, u):  # pragma: no cover
    """Fill ``spans`` and ``u`` (N,) for local times (N,) on one key track.

    Sequential access first tests each instance's cursor span (seed: "Acceso secuencial")
    and searches only when the time has left it; the cursors are updated in place. Random
    access always searches. Both land on the same span, so their results are identical.
    """
    for i in range(local_time.shape[0]):
        t = local_time[i]
        if sequential:
            span = cursors[i]
            if not (bounds[span] <= t < bounds[span + 1]):
                span = _search(times, t)
                cursors[i] = span
        else:
            span = _search(times, t)
        spans[i] = span
        u[i] = (t - times[span]) * inv_dt[span]


@_jit
def curve_values(spans, u, coefficients, out):  # pragma: no cover - compiled by numba
    """``out[i] = [u³ u² u 1] · C[span]`` for every instance, by Horner (exactly D at u = 0)."""
    width = coefficients.shape[2]
    for i in range(spans.shape[0]):
        c = coefficients[spans[i]]
        w = u[i]
        for j in range(width):
            out[i, j] = ((c[0, j] * w + c[1, j]) * w + c[2, j]) * w + c[3, j]


@_jit
def arc_slerp(spans, u, frames, half_angle, out):  # pragma: no cover - compiled by numba
    """Slerp ``q0·cos(uθ) + q⊥·sin(uθ)`` of every instance's m arcs into ``out`` (N, m, 4).

    cos(uθ) and sin(uθ) come from h = sin(uθ/2): 1 - 2h² and 2h·sqrt(1 - h²), exactly 1 and 0
    at u = 0 (see ``rotation_block.Arcs``).
    """
    members = half_angle.shape[1]
    for i in range(spans.shape[0]):
        span = spans[i]
        w = u[i]
        for j in range(members):
            half = math.sin(w * half_angle[span, j])
            squared = half * half
            along = 1.0 - (squared + squared)
            across = (half + half) * math.sqrt(1.0 - squared)
            for d in range(4):
                out[i, j, d] = along * frames[span, j, 0, d] + across * frames[span, j, 1, d]


def flat(array: np.ndarray) -> np.ndarray:
    """An (N, 1) column as the (N,) C-contiguous view the kernels take (copied only if it must)."""
    return np.ascontiguousarray(array.reshape(-1))
