"""Immutable, evaluation-ready data of one channel: keys, span coefficients, end behaviour."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, eq=False)
class CurveData:
    """What a packed group needs from one vector channel (K keys of dimension D).

    ``coefficients[k]`` are span k's [A, B, C, D] and ``inv_dt[k]`` its 1/(t1-t0); the slopes
    serve ``linear`` extrapolation and ``cycle_delta`` (v_last - v_first) serves ``cycle_offset``.
    """

    times: np.ndarray
    values: np.ndarray
    coefficients: np.ndarray
    inv_dt: np.ndarray
    pre: int
    post: int
    slope_pre: np.ndarray
    slope_post: np.ndarray

    @property
    def dimension(self) -> int:
        """Number of components of each value."""
        return self.values.shape[1]

    @property
    def cycle_delta(self) -> np.ndarray:
        """Per-cycle shift of ``cycle_offset``: last value minus first value."""
        return self.values[-1] - self.values[0]


def padded_keys(
    times: np.ndarray, values: np.ndarray, coefficients: np.ndarray, inv_dt: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Keys with at least two entries and one coefficient row per key (the last one unused).

    A one-key channel gets a padding key one second later with the same value and a constant
    span, so every channel has a span and the span search needs no special case.
    """
    if len(times) == 1:
        times = np.array([times[0], times[0] + 1.0])
        values = np.repeat(values, 2, axis=0)
        coefficients = np.zeros((1, 4, values.shape[1]))
        coefficients[0, 3] = values[0]
        inv_dt = np.zeros(1)
    coefficients = np.concatenate([coefficients, np.zeros((1, *coefficients.shape[1:]))])
    inv_dt = np.concatenate([inv_dt, [0.0]])
    return times, values, coefficients, inv_dt
