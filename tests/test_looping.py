"""Clip-level loop modes (``looping.wrap_playhead``): the ranges they promise."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from player.animation.looping import wrap_playhead

finite = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False)


def test_repeat_never_reaches_the_end_when_mod_rounds_up() -> None:
    """``repeat`` wraps into [start, end): a playhead just below a multiple of the period had
    come out as ``end`` itself (``np.mod(-1e-17, 2.0)`` is 2.0), the end pose instead of the
    start's for a frame."""
    times = np.array([-1e-17, 2.0 - 1e-17, 4.0 - 1e-16, -2.0 - 1e-16, 0.0, 1.0])
    wrapped = wrap_playhead(times, 0.0, 2.0, "repeat")
    assert (wrapped >= 0.0).all() and (wrapped < 2.0).all(), wrapped
    np.testing.assert_array_equal(wrapped[-2:], [0.0, 1.0])


@given(st.lists(finite, min_size=1, max_size=20), finite, st.floats(min_value=1e-3, max_value=1e3))
def test_each_mode_stays_in_its_range(times: list[float], start: float, period: float) -> None:
    """repeat in [start, end), pingpong and once in [start, end], for any finite playheads."""
    end = start + period
    playheads = np.array(times)
    repeat = wrap_playhead(playheads, start, end, "repeat")
    assert ((repeat >= start) & (repeat < end)).all(), (repeat, start, end)
    for mode in ("pingpong", "once"):
        wrapped = wrap_playhead(playheads, start, end, mode)
        assert ((wrapped >= start) & (wrapped <= end)).all(), (mode, wrapped, start, end)
    inside = (playheads >= start) & (playheads < end)
    np.testing.assert_array_equal(repeat[inside], playheads[inside])  # a playhead inside stays
    pingpong = wrap_playhead(playheads, start, end, "pingpong")
    np.testing.assert_array_equal(pingpong[inside], playheads[inside])


def test_a_playhead_inside_the_clip_is_never_rounded() -> None:
    """Wrapping computed ``start + mod(t - start, period)`` for every playhead: one just inside
    the end (-4.8e-146 in a clip from -1 to 0) rounded to the period and came back as the start."""
    times = np.array([-4.774794212831241e-146, -0.5, -1.0])
    np.testing.assert_array_equal(wrap_playhead(times, -1.0, 0.0, "repeat"), times)
    np.testing.assert_array_equal(wrap_playhead(times, -1.0, 0.0, "pingpong"), times)
