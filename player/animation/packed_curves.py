"""Many vector channels packed into flat arrays and evaluated together (Horner per span)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from player.animation.curve_data import CurveData, padded_keys
from player.animation.extrapolation import LocalTime, add_vector_extrapolation, map_time
from player.animation.span_search import SpanIndex


def frozen(array: np.ndarray) -> np.ndarray:
    """``array`` made read-only: compiled data is shared by every instance and never edited."""
    array = np.ascontiguousarray(array, dtype=np.float64)
    array.setflags(write=False)
    return array


class PackedGroup:
    """Base of packed channel groups: per-channel key ranges and modes, and the span index."""

    index: SpanIndex
    t_first: np.ndarray
    t_last: np.ndarray
    pre: np.ndarray
    post: np.ndarray

    @property
    def nbytes(self) -> int:
        """Bytes of the packed arrays and of the span index."""
        arrays = [*vars(self).values(), *vars(self.index).values()]
        return sum(value.nbytes for value in arrays if isinstance(value, np.ndarray))

    def locate(self, t: np.ndarray) -> tuple[LocalTime, np.ndarray]:
        """Map times (N, 1) or (N, C) into key ranges and find the spans (binary search)."""
        local = map_time(t, self.t_first, self.t_last, self.pre, self.post)
        return local, self.index.random(local.time)


class PackedCurves(PackedGroup):
    """C vector channels of one dimension D, their keys and coefficients end to end.

    Immutable once built; what ``Channel`` evaluates a channel with on its own.
    """

    def __init__(self, curves: Sequence[CurveData], dimension: int) -> None:
        self.dimension = dimension
        self.channel_count = len(curves)
        padded = [padded_keys(c.times, c.values, c.coefficients, c.inv_dt) for c in curves]
        counts = np.array([len(p[0]) for p in padded], dtype=np.int64)
        empty = np.zeros((0, dimension))
        self.key_values = frozen(np.concatenate([p[1] for p in padded]) if padded else empty)
        self.coefficients = frozen(
            np.concatenate([p[2] for p in padded]) if padded else np.zeros((0, 4, dimension))
        )
        self.inv_dt = frozen(np.concatenate([p[3] for p in padded]) if padded else np.zeros(0))
        times = frozen(np.concatenate([p[0] for p in padded]) if padded else np.zeros(0))
        self.index = SpanIndex(times, counts)
        self.t_first = frozen(np.array([c.times[0] for c in curves]))
        self.t_last = frozen(np.array([c.times[-1] for c in curves]))
        self.pre = np.array([c.pre for c in curves], dtype=np.int8)
        self.post = np.array([c.post for c in curves], dtype=np.int8)
        self.slope_pre = frozen(np.array([c.slope_pre for c in curves]).reshape(-1, dimension))
        self.slope_post = frozen(np.array([c.slope_post for c in curves]).reshape(-1, dimension))
        self.cycle_delta = frozen(np.array([c.cycle_delta for c in curves]).reshape(-1, dimension))
        for array in (self.pre, self.post):
            array.setflags(write=False)

    def evaluate(self, t: np.ndarray) -> np.ndarray:
        """Values (N, C, D) at clip times ``t`` (N, 1) or (N, C).

        On a key the key's value is returned exactly; between keys ``D + u(C + u(B + uA))``.
        """
        local, spans = self.locate(t)
        times = self.index.times
        start, end = times[spans], times[spans + 1]
        u = ((local.time - start) * self.inv_dt[spans])[..., None]
        coefficients = self.coefficients[spans]
        values = coefficients[..., 3, :] + u * (
            coefficients[..., 2, :] + u * (coefficients[..., 1, :] + u * coefficients[..., 0, :])
        )
        values = np.where((local.time == start)[..., None], self.key_values[spans], values)
        values = np.where((local.time == end)[..., None], self.key_values[spans + 1], values)
        return add_vector_extrapolation(values, local, self.cycle_delta, self.slope_pre, self.slope_post)

    def evaluate_derivative(self, t: np.ndarray) -> np.ndarray:
        """Rate of change (N, C, D) per unit of clip time at ``t``.

        On a key the span starting there is used (the out side), except at the last key.
        Constant extrapolation gives 0 outside the keys, linear its slope. Where a cycle runs
        mirrored (``bounce``), clip time runs backwards through the keys: the out side of a key
        there is the end of the span before it.
        """
        local, spans = self.locate(t)
        key = self.index.times[spans]
        backwards = local.mirrored & (local.time == key) & (local.time > self.t_first)
        spans = np.where(backwards, spans - 1, spans)  # the same channel's span: not its first key
        u = np.where(backwards, 1.0, (local.time - self.index.times[spans]) * self.inv_dt[spans])[..., None]
        coefficients = self.coefficients[spans]
        per_u = coefficients[..., 2, :] + u * (
            2.0 * coefficients[..., 1, :] + u * 3.0 * coefficients[..., 0, :]
        )
        rate = per_u * self.inv_dt[spans][..., None]
        rate = np.where(local.mirrored[..., None], -rate, rate)
        slope = np.where(local.before[..., None], self.slope_pre, self.slope_post)
        linear = (local.overshoot != 0.0)[..., None]
        return np.where(local.held[..., None], np.where(linear, slope, 0.0), rate)
