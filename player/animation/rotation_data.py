"""Immutable, evaluation-ready data of one rotation channel (unit-quaternion keys)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, eq=False)
class RotationData:
    """What a packed rotation group needs from one channel of K keys.

    ``keys`` are unit quaternions (x, y, z, w), hemisphere-aligned except for ``cubic``;
    ``inner_a[k]``/``inner_b[k]`` are span k's squad control points after key k and before
    key k+1; ``cubic[k]`` are span k's component-wise Hermite coefficients [A, B, C, D];
    ``velocity_pre``/``velocity_post`` are body-frame half-angle rates (pure quaternions) that
    ``linear`` extrapolation continues; ``cycle_delta`` is q_last · q_first⁻¹.
    """

    times: np.ndarray
    keys: np.ndarray
    interpolation: int
    inner_a: np.ndarray
    inner_b: np.ndarray
    cubic: np.ndarray
    inv_dt: np.ndarray
    pre: int
    post: int
    velocity_pre: np.ndarray
    velocity_post: np.ndarray
    cycle_delta: np.ndarray
