"""The data's own velocity at every raw sample: the shared key tangents of a smooth (C1) fit.

A smooth fit gives each key one tangent, used on both sides, so the curve's velocity does not
jump there. That tangent is the slope at the sample of the parabola through it and its two
neighbours (through the first or last three at a run's ends, never across a cut), as
Schneider's digitized-curve fitter estimates its end tangents from the data, so the keys'
tangents do not depend on which samples became keys. On evenly spaced samples it is the
lecture's Catmull-Rom ``smooth`` rule; on uneven ones it stays exact for quadratics, which the
central difference is not. (Least-squares parabolas through two or three samples on each side
kept more keys: on the walk BVH at 0.5 units and 0.5°, 2 424 and 2 557 against 2 336, as they
smooth the velocity away from the data's, which the spans must then follow.)
"""

from __future__ import annotations

import itertools

import numpy as np


def data_velocities(times: np.ndarray, values: np.ndarray, cuts: np.ndarray) -> np.ndarray:
    """Velocity (S, D), value per second, at each of the increasing ``times`` of ``values`` (S, D).

    Runs between cuts (a cut at i separates samples i and i + 1) are treated apart. A run of
    two samples gets its chord's slope, a run of one sample zero velocity.
    """
    count, dimension = values.shape
    velocities = np.zeros((count, dimension))
    bounds = [0, *(np.asarray(cuts, dtype=np.int64) + 1).tolist(), count]
    for first, stop in itertools.pairwise(bounds):
        velocities[first:stop] = _run_velocities(times[first:stop], values[first:stop])
    return velocities


def _run_velocities(times: np.ndarray, values: np.ndarray) -> np.ndarray:
    """``data_velocities`` of one run without cuts, in closed form: with intervals ``h`` and chord
    slopes ``d``, the parabola's slope is ``(h1 d0 + h0 d1) / (h0 + h1)`` inside and
    ``d0 + (d0 - d1) h0 / (h0 + h1)`` at the start (mirrored at the end). No system is solved,
    so an interval 1e-9 of its neighbour's is as well handled as an even grid."""
    count = len(times)
    if count == 1:
        return np.zeros_like(values)
    steps = np.diff(times)[:, None]
    slopes = np.diff(values, axis=0) / steps
    if count == 2:
        return np.concatenate([slopes, slopes])
    before, after = steps[:-1], steps[1:]
    spans = before + after
    inner = (after * slopes[:-1] + before * slopes[1:]) / spans
    first = slopes[0] + (slopes[0] - slopes[1]) * steps[0] / spans[0]
    last = slopes[-1] + (slopes[-1] - slopes[-2]) * steps[-1] / spans[-1]
    return np.concatenate([first[None], inner, last[None]])
