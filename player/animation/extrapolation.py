"""Extrapolation modes as a mapping of clip time to a time inside each channel's key range.

Every mode (seed: "Modos de extrapolación") becomes a local time in ``[t_first, t_last]`` plus
what the evaluator adds afterwards: the cycle number (``cycle_offset``), the overshoot past the
end key (``linear``) and whether the time runs backwards (``bounce``, for derivatives).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from player.animation.rules import Extrapolation


@dataclass(frozen=True)
class LocalTime:
    """Clip times mapped into each channel's key range, with the extras the modes need."""

    time: np.ndarray
    """Time inside ``[t_first, t_last]`` at which to evaluate the keys."""
    cycles: np.ndarray
    """Cycle number for ``cycle_offset`` (negative before the first key), else 0."""
    overshoot: np.ndarray
    """``t - t_end`` where ``linear`` extrapolation applies (negative before), else 0."""
    before: np.ndarray
    """True where the clip time lies before the first key."""
    mirrored: np.ndarray
    """True where ``bounce`` plays the keys backwards (the derivative changes sign)."""
    held: np.ndarray
    """True where the time is clamped to an end key (constant or linear mode, or one key)."""


def map_time(
    t: np.ndarray, t_first: np.ndarray, t_last: np.ndarray, pre: np.ndarray, post: np.ndarray
) -> LocalTime:
    """Map clip times ``t`` (broadcast against the per-channel arrays) into key ranges.

    The range is inclusive: ``t == t_last`` stays ``t_last`` in every mode. A channel whose
    range is empty (one key) maps every time onto its key: it is constant.
    """
    t, t_first, t_last = np.broadcast_arrays(t, t_first, t_last)
    period = t_last - t_first
    before = t < t_first
    after = t > t_last
    mode = np.where(before, pre, np.where(after, post, -1))
    positive = period > 0.0
    rel = t - t_first
    cycles = np.floor(rel / np.where(positive, period, 1.0))
    offset = np.clip(rel - cycles * period, 0.0, period)
    repeating = (mode == Extrapolation.CYCLE) | (mode == Extrapolation.CYCLE_OFFSET)
    mirrored = (mode == Extrapolation.BOUNCE) & (np.remainder(cycles, 2.0) != 0.0) & positive
    wrapped = np.where(mirrored, t_last - offset, t_first + offset)
    local = np.where(repeating | (mode == Extrapolation.BOUNCE), wrapped, np.clip(t, t_first, t_last))
    local = np.where(positive, local, t_first)
    linear = (mode == Extrapolation.LINEAR) & positive
    overshoot = np.where(linear, t - np.where(before, t_first, t_last), 0.0)
    cycles = np.where((mode == Extrapolation.CYCLE_OFFSET) & positive, cycles, 0.0)
    outside = before | after
    clamps = (mode == Extrapolation.CONSTANT) | (mode == Extrapolation.LINEAR)
    held = (outside & clamps) | ~positive
    return LocalTime(local, cycles, overshoot, before, mirrored, held)
