"""The linear-key baseline: Ramer–Douglas–Peucker decimation, as ozz-animation's optimizer does it.

A span between two kept samples is accepted when linear interpolation (rotations: slerp)
between them is within the tolerance at every sample inside; otherwise the worst sample is
kept and both halves are checked again. Returns the kept sample indices (first and last
always), so benchmarks and tests can compare key counts with the cubic fit.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from player.animation.fitting.inputs import positive, sample_times, sample_values, unit_quaternions
from player.maths import quaternion as quat


def rdp_indices(count: int, errors: Callable[[int, int], np.ndarray], tolerance: float) -> np.ndarray:
    """Kept indices of ``count`` samples; ``errors(a, b)`` gives the errors of samples a+1 … b-1."""
    keep = np.zeros(count, dtype=bool)
    keep[[0, count - 1]] = True
    pending = [(0, count - 1)]
    while pending:
        a, b = pending.pop()
        if b - a < 2:
            continue
        inside = errors(a, b)
        worst = int(np.argmax(inside))
        if inside[worst] > tolerance:
            middle = a + 1 + worst
            keep[middle] = True
            pending += [(a, middle), (middle, b)]
    return np.flatnonzero(keep)


def rdp_decimate_vector(times: object, values: object, tolerance: float) -> np.ndarray:
    """Indices of the samples linear keys need to stay within ``tolerance`` (Euclidean) of all samples."""
    times = sample_times(times)
    raw, _ = sample_values(values, len(times))
    tolerance = positive(tolerance, "tolerance")

    def errors(a: int, b: int) -> np.ndarray:
        u = (times[a + 1 : b] - times[a]) / (times[b] - times[a])
        line = raw[a] + u[:, None] * (raw[b] - raw[a])
        return np.linalg.norm(line - raw[a + 1 : b], axis=1)

    return rdp_indices(len(times), errors, tolerance)


def rdp_decimate_rotation(times: object, quaternions: object, angle_tolerance: float) -> np.ndarray:
    """Indices of the samples slerp keys need to stay within ``angle_tolerance`` degrees of all samples."""
    times = sample_times(times)
    raw = quat.align_hemisphere(unit_quaternions(quaternions, len(times)))
    tolerance = positive(angle_tolerance, "angle_tolerance")

    def errors(a: int, b: int) -> np.ndarray:
        u = (times[a + 1 : b] - times[a]) / (times[b] - times[a])
        arc = quat.slerp(raw[a], raw[b], u)
        return np.degrees(quat.angle_between(arc, raw[a + 1 : b]))

    return rdp_indices(len(times), errors, tolerance)
