"""Vector channels sharing one key track, evaluated together in the seed's matrix form.

All members' span coefficients sit side by side, ``C[k]`` of shape (4, W) for W components
in all, so an instance's values are one product ``[u³ u² u 1] · C[span]`` (seed: "forma
matricial"), done for every instance in one compiled pass, whatever the channel count.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from player.animation.block_kernels import curve_values
from player.animation.curve_data import CurveData
from player.animation.extrapolation import LocalTime, add_vector_extrapolation
from player.animation.key_block import KeyBlock
from player.animation.packed_curves import frozen


class CurveBlock(KeyBlock):
    """Vector channels (any dimensions) with identical key times and extrapolation modes."""

    def __init__(self, curves: Sequence[CurveData]) -> None:
        first = curves[0]
        super().__init__(first.times, first.pre, first.post)
        self.channel_count = len(curves)
        self.dimensions = tuple(c.dimension for c in curves)
        width = sum(self.dimensions)
        coefficients = np.zeros((self.key_count, 4, width))
        columns = np.cumsum((0, *self.dimensions))
        for curve, start, stop in zip(curves, columns[:-1], columns[1:], strict=True):
            coefficients[:-1, :, start:stop] = curve.coefficients
            coefficients[-1, 3, start:stop] = curve.values[-1]  # the padding span holds the last key
        self.coefficients = frozen(coefficients)
        # On a span's first key u = 0 and the product is exactly D, which is the key itself
        # unless a rule such as step_next starts the span elsewhere: only then fix keys up.
        keys = np.concatenate([c.values for c in curves], axis=1)
        self.key_values = None if np.array_equal(coefficients[:, 3], keys) else frozen(keys)
        self.slope_pre = frozen(np.concatenate([c.slope_pre.reshape(-1) for c in curves]))
        self.slope_post = frozen(np.concatenate([c.slope_post.reshape(-1) for c in curves]))
        self.cycle_delta = frozen(np.concatenate([c.cycle_delta for c in curves]))

    @property
    def width(self) -> int:
        """Number of value columns W (the members' dimensions added up)."""
        return self.coefficients.shape[2]

    def evaluate_rows(self, local: LocalTime, spans: np.ndarray, u: np.ndarray, out: np.ndarray) -> None:
        """Values (N, W) of every member at located times, into ``out``; exact on keys."""
        curve_values(spans, u, self.coefficients, out)
        if self.key_values is not None:
            on_key = u == 0.0
            out[on_key] = self.key_values[spans[on_key]]
        if local.extras:  # as (N, 1, W): one block row per instance, like a packed group's (N, C, D)
            add_vector_extrapolation(out[:, None], local, self.cycle_delta, self.slope_pre, self.slope_post)
