"""Clip-level loop modes: how a playhead past the clip's end maps back into it.

``clip`` leaves times alone so each channel's own extrapolation decides (e.g. ``cycle_offset``
root motion keeps walking); ``repeat`` wraps into [start, end), ``pingpong`` bounces and
``once`` holds the end poses.
"""

from __future__ import annotations

import numpy as np

from player.errors import InvalidArgumentError

LOOP_MODES = ("clip", "repeat", "pingpong", "once")
#: The modes that wrap every playhead into one run of the clip.
REPEATING_LOOPS = ("repeat", "pingpong")


def check_loop_mode(mode: object) -> str:
    """``mode`` if it is one of ``LOOP_MODES``, else ``InvalidArgumentError`` (field ``loop``)."""
    if mode not in LOOP_MODES:
        raise InvalidArgumentError(
            f"unknown loop mode {mode!r} (expected one of: {', '.join(LOOP_MODES)})", field="loop"
        )
    return mode


def wrap_playhead(times: np.ndarray, start: float, end: float, mode: str) -> np.ndarray:
    """Clip times for playheads ``times`` under loop ``mode`` (vectorized)."""
    check_loop_mode(mode)
    times = np.asarray(times, dtype=np.float64)
    period = end - start
    if mode == "clip" or period <= 0.0:
        return times if mode == "clip" else np.full_like(times, start)
    if mode == "once":
        return np.clip(times, start, end)
    offset = times - start
    if mode == "repeat":  # np.mod rounds up to the period just below a multiple of it: start
        wrapped = start + np.mod(offset, period)
        wrapped = np.where(wrapped < end, wrapped, start)
        inside = (times >= start) & (times < end)
    else:
        phase = np.mod(offset, 2.0 * period)
        wrapped = start + np.where(phase <= period, phase, 2.0 * period - phase)
        inside = (times >= start) & (times <= end)
    return np.where(inside, times, wrapped)  # a playhead inside the clip plays as it is, unrounded
