"""Extrapolation modes as a mapping of clip time to a time inside each channel's key range.

Every mode (seed: "Modos de extrapolación") becomes a local time in ``[t_first, t_last]`` plus
what the evaluator adds afterwards: the cycle number (``cycle_offset``), the overshoot past the
end key (``linear``) and whether the time runs backwards (``bounce``, for derivatives).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from player.animation.rules import Extrapolation
from player.errors import TimeRangeError
from player.maths import quaternion as quat

# The modes as plain ints: comparing against an IntEnum member costs an attribute lookup.
CONSTANT, LINEAR, CYCLE, CYCLE_OFFSET, BOUNCE = (int(mode) for mode in Extrapolation)

#: Most cycles a ``cycle``, ``cycle_offset`` or ``bounce`` time may lie outside the keys: from
#: 2**53 on float64 cannot count them (nor tell an odd bounce from an even one), so the time
#: inside the keys would be noise.
MAX_CYCLES = 2.0**53

#: Largest angle (radians) a rotation may turn through by ``cycle_offset`` or ``linear``
#: extrapolation: beyond 2**52 a float64 angle cannot tell one radian from the next, so the
#: rotation would be noise (and far beyond, its arithmetic overflows).
MAX_TURN = 2.0**52


#: Why ``too_far_outside`` refuses, per kind of channel.
TOO_FAR = {
    "time": "a time lies 2**53 or more cycles outside the keys, more than float64 counts",
    "value": "the extrapolated values overflow float64",
    "rotation": "the extrapolated rotation turns by more than 2**52 radians, which float64 cannot resolve",
}


def too_far_outside(kind: str) -> TimeRangeError:
    """The error for times so far outside the keys that their extrapolation cannot be represented
    (the sampler and the channels, which know the times, name the farthest: ``TimeRangeError.at``)."""
    return TimeRangeError(
        f"times too far outside the keys: {TOO_FAR[kind]}"
        + ("" if kind == "time" else "; cycle_offset and linear extrapolation grow without bound")
    )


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
    extras: bool = True
    """False when no time has cycles or an overshoot: the evaluators then add nothing."""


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
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):  # refused just below
        rel = t - t_first
        cycles = np.floor(rel / np.where(positive, period, 1.0))
        offset = np.clip(rel - cycles * period, 0.0, period)
        odd = np.remainder(cycles, 2.0) != 0.0  # (cycles are only used where the modes repeat)
    repeating = (mode == CYCLE) | (mode == CYCLE_OFFSET)
    if not (np.abs(cycles) < MAX_CYCLES)[(repeating | (mode == BOUNCE)) & positive].all():
        raise too_far_outside("time")
    mirrored = (mode == BOUNCE) & odd & positive
    # Within the range even where rounding puts t_last - offset a hair before t_first (or
    # t_first + offset after t_last).
    wrapped = np.clip(np.where(mirrored, t_last - offset, t_first + offset), t_first, t_last)
    local = np.where(repeating | (mode == BOUNCE), wrapped, np.clip(t, t_first, t_last))
    local = np.where(positive, local, t_first)
    linear = (mode == LINEAR) & positive
    overshoot = np.where(linear, t - np.where(before, t_first, t_last), 0.0)
    cycles = np.where((mode == CYCLE_OFFSET) & positive, cycles, 0.0)
    outside = before | after
    clamps = (mode == CONSTANT) | (mode == LINEAR)
    held = (outside & clamps) | ~positive
    return LocalTime(local, cycles, overshoot, before, mirrored, held)


def add_vector_extrapolation(
    values: np.ndarray,
    local: LocalTime,
    cycle_delta: np.ndarray,
    slope_pre: np.ndarray,
    slope_post: np.ndarray,
) -> np.ndarray:
    """Add ``cycle_offset`` shifts and ``linear`` overshoots to values (N, C, D) or (N, W) in place.

    ``local`` fields broadcast against the values' leading axes; the per-channel arrays against
    the trailing ones. Each step is skipped when no instance needs it.
    """
    if not local.extras:
        return values
    with np.errstate(over="ignore", invalid="ignore"):  # an overflow is refused just below
        if local.cycles.any():
            values += local.cycles[..., None] * cycle_delta
        if local.overshoot.any():
            values += local.overshoot[..., None] * np.where(local.before[..., None], slope_pre, slope_post)
        total = float(values.sum())  # finite unless some value is not (or the sum overflows)
    if not math.isfinite(total) and not np.isfinite(values).all():
        raise too_far_outside("value")
    return values


def _unit(q: np.ndarray) -> np.ndarray:
    """Quaternions scaled to unit length (they are never zero here)."""
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def add_rotation_extrapolation(
    out: np.ndarray,
    local: LocalTime,
    cycle_delta: np.ndarray,
    velocity_pre: np.ndarray,
    velocity_post: np.ndarray,
) -> np.ndarray:
    """Turn rotations (N, C, 4) in place by whole cycles (``cycle_offset``) and past the ends (``linear``).

    ``local`` fields are (N, C) or (N, 1); the per-channel arrays are (C, 4).
    """
    if not local.extras:
        return out
    rows = out.shape[:-1]
    shifted = np.broadcast_to(local.cycles != 0.0, rows)
    if shifted.any():
        delta = np.broadcast_to(cycle_delta, out.shape)[shifted]
        cycles = np.broadcast_to(local.cycles, rows)[shifted]
        turn = _turn(quat.log(delta), cycles)  # q**s = exp(s log q)
        out[shifted] = _unit(quat.multiply(quat.exp(turn), out[shifted]))
    linear = np.broadcast_to(local.overshoot != 0.0, rows)
    if linear.any():
        before = np.broadcast_to(local.before, rows)[..., None]
        velocity = np.where(before, velocity_pre, velocity_post)[linear]
        overshoot = np.broadcast_to(local.overshoot, rows)[linear]
        out[linear] = _unit(quat.multiply(out[linear], quat.exp(_turn(velocity, overshoot))))
    return out


def _turn(rate: np.ndarray, amount: np.ndarray) -> np.ndarray:
    """``rate * amount``: logarithms (M, 4) (half angles about axes) times (M,), at most ``MAX_TURN``."""
    with np.errstate(over="ignore", invalid="ignore"):
        turn = rate * amount[:, None]
        largest = np.sqrt(np.sum(turn[:, :3] ** 2, axis=1)).max(initial=0.0)  # half the angle
    if not largest <= MAX_TURN / 2.0:  # NaN fails too
        raise too_far_outside("rotation")
    return turn
