"""The data's own velocity at every raw sample: the shared key tangents of a smooth (C1) fit.

A smooth fit gives each key one tangent, used on both sides, so the curve's velocity does not
jump there. That tangent is the lecture's *smooth* rule applied to the raw samples rather than
to the keys (as Schneider's digitized-curve fitter estimates its end tangents from the data):
the slope at the sample of the least-squares parabola through the samples within
``VELOCITY_REACH`` on each side, one-sided at the ends of a run and never across a cut, so the
keys' tangents do not depend on which samples became keys.
"""

from __future__ import annotations

import itertools

import numpy as np

#: Samples on each side of a sample whose parabola gives its velocity. One (the three-point
#: parabola) keeps the fewest keys: on the walk BVH at 0.5 units and 0.5°, 2 336 keys against
#: 2 424 with two on each side and 2 557 with three (wider windows smooth the velocity away
#: from the data's, which the spans must then follow).
VELOCITY_REACH = 1


def data_velocities(times: np.ndarray, values: np.ndarray, cuts: np.ndarray) -> np.ndarray:
    """Velocity (S, D), value per second, at each of the increasing ``times`` of ``values`` (S, D).

    Runs between cuts (a cut at i separates samples i and i + 1) are treated apart: a window
    is shifted inwards at a run's ends instead of reaching over them. A run of two samples gets
    its chord's slope, a run of one sample zero velocity.
    """
    count, dimension = values.shape
    velocities = np.zeros((count, dimension))
    bounds = [0, *(np.asarray(cuts, dtype=np.int64) + 1).tolist(), count]
    for first, stop in itertools.pairwise(bounds):
        velocities[first:stop] = _run_velocities(times[first:stop], values[first:stop])
    return velocities


def _run_velocities(times: np.ndarray, values: np.ndarray) -> np.ndarray:
    """``data_velocities`` of one run without cuts, every sample's window solved at once."""
    count = len(times)
    if count == 1:
        return np.zeros_like(values)
    if count == 2:
        slope = (values[1] - values[0]) / (times[1] - times[0])
        return np.stack([slope, slope])
    width = min(2 * VELOCITY_REACH + 1, count)
    centers = np.arange(count)
    starts = np.clip(centers - VELOCITY_REACH, 0, count - width)
    window = starts[:, None] + np.arange(width)  # (S, W) sample indices
    # Offsets from the sample, in units of the window's own length, keep the 3×3 systems well
    # conditioned whatever the time scale.
    scale = times[window[:, -1]] - times[window[:, 0]]
    offsets = (times[window] - times[:, None]) / scale[:, None]
    design = np.stack([np.ones_like(offsets), offsets, offsets * offsets], axis=2)  # (S, W, 3)
    normal = np.einsum("swi,swj->sij", design, design)
    rhs = np.einsum("swi,swd->sid", design, values[window])
    coefficients = np.linalg.solve(normal, rhs)  # (S, 3, D): value, slope, curvature at the sample
    return coefficients[:, 1, :] / scale[:, None]
