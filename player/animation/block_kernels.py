"""Compiled inner loops of block sampling: span search, the matrix-form product and slerp.

A block's work per instance is a few dozen flops; in numpy each step is a pass over memory
and, at a thousand instances, a call costs as much as its arithmetic. These loops do each
step for all instances in one pass (numba, compiled once and cached like ``world_kernel``).
They compute what the numpy formulas in ``key_block``, ``curve_block`` and
``rotation_block`` describe, so both access modes give the same bits.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from player.animation.extrapolation import BOUNCE, CONSTANT, CYCLE_OFFSET, LINEAR, MAX_CYCLES, too_far_outside
from player.animation.lanes4 import blend4, horner4, inner_c_order, step_if_at_or_before


def refcount_free_options() -> dict[str, bool]:
    """``{"_nrt": False}`` where this numba has that option, else ``{}``: it is internal to
    numba, and a release without it should compile these loops counting (slower), not fail."""
    try:
        from numba.core.cpu import CPUTargetOptions
    except ImportError:
        return {}
    return {"_nrt": False} if hasattr(CPUTargetOptions, "_nrt") else {}


#: Compiled without numba's reference counting (``_nrt=False``): none of these loops allocates.
#: With it, every array taken from Python got a meminfo made and freed per call, and every view
#: made inside the loops an atomic increment and decrement (a quarter of a frame at 1 instance
#: of 20 channels keyed alone: the 12 translations' ``solo_curves`` took 7.0 µs a call instead
#: of 2.0). A loop that allocates cannot compile in this mode (``arc_slerp`` keeps it).
NO_REFCOUNTS = refcount_free_options()
_jit = numba.njit(cache=True, nogil=True, boundscheck=False, **NO_REFCOUNTS)

#: A cursor that holds no span yet: the next sequential locate searches instead of seeking.
NO_SPAN = -1

#: What ``locate`` and the loops over channels keyed alone report: nothing to add afterwards;
#: cycles or overshoots to add (``extrapolation.add_*``); a time so far outside the keys that
#: float64 cannot count its cycles (``MAX_CYCLES``); an extrapolated value that overflowed.
NO_EXTRAS, EXTRAS, TIME_TOO_FAR, VALUE_TOO_FAR = 0, 1, 2, 3


def refuse_too_far(status: int) -> None:
    """Raise the ``TimeRangeError`` a status of ``TIME_TOO_FAR`` or ``VALUE_TOO_FAR`` stands for."""
    if status == TIME_TOO_FAR:
        raise too_far_outside("time")
    if status == VALUE_TOO_FAR:
        raise too_far_outside("value")


@_jit
def _search(times, t):  # pragma: no cover - compiled by numba
    """Span of ``t``: the last key at or before it (0 before the first), by binary search.

    The same as ``max(searchsorted(times, t, side="right") - 1, 0)``, written so that no
    halving is a branch the processor must guess (``lanes4.step_if_at_or_before``).
    """
    return _search_in(times, t, 0, times.shape[0])


@_jit
def _search_in(times, t, low, size):  # pragma: no cover - compiled by numba
    """``_search`` within keys ``low .. low + size - 1`` (``low`` when ``t`` is before them all)."""
    while size > 1:
        half = size >> 1
        low += step_if_at_or_before(times[low + half], t, half)
        size -= half
    return low


@_jit
def _seek(times, span, t):  # pragma: no cover - compiled by numba
    """``_search(times, t)`` for a ``t`` outside span ``span``, from that span outwards.

    Steps of 1, 2, 4, ... keys away from the span (forward when ``t`` is past it, backward
    when before) bracket ``t``; a binary search inside the bracket finishes. The cost grows
    with the log of how far the playhead moved, not of the key count: keys denser than the
    frames (120 Hz motion capture played at 60 fps) move several spans a frame.
    """
    if t != t:  # NaN: no bracket holds it; land where the binary search does
        return _search(times, t)
    last = times.shape[0] - 1
    step = 1
    if t >= times[span]:  # forward: times[low] <= t, and t < times[high] unless high is past the end
        low = span
        high = span + 1
        while high <= last and times[high] <= t:
            low = high
            high = span + 2 * step
            step *= 2
        high = min(high, last + 1)
    else:  # backward: t < times[high]; times[low] <= t unless low is the first key
        high = span
        low = span - 1
        while low > 0 and times[low] > t:
            high = low
            low = span - 2 * step
            step *= 2
        low = max(low, 0)
    return _search_in(times, t, low, high - low)


@_jit
def _map_times(t, t_first, t_last, pre, post, floats, flags):  # pragma: no cover - compiled by numba
    """``extrapolation.map_time`` of clip times (N,) into one range, without a branch per time.

    Every time gets the cycle arithmetic and the results are picked by its case (inside, held
    by ``constant``/``linear``, cycled), so the loop runs on vectors and a crowd whose times
    straddle the range's end costs no mispredicted branches. Each case's values come from the
    same operations as ``map_time``'s, so they are the same bits. Fills the local times,
    cycles and overshoots (``floats[0:3]``) and the flags; returns ``locate``'s status.
    """
    period = t_last - t_first
    if period <= 0.0:  # one key: every time is held on it
        for i in range(t.shape[0]):
            floats[0, i], floats[1, i], floats[2, i] = t_first, 0.0, 0.0
            flags[0, i], flags[1, i], flags[2, i] = t[i] < t_first, False, True
        return NO_EXTRAS
    extras = False
    too_far = False
    for i in range(t.shape[0]):
        time = t[i]
        early = time < t_first
        outside = early | (time > t_last)
        mode = pre if early else post
        end = t_first if early else t_last
        hold = (mode == CONSTANT) | (mode == LINEAR)
        rel = time - t_first
        count = np.floor(rel / period)
        far = not abs(count) < MAX_CYCLES  # also inf and NaN: t - t_first overflowed
        count = 0.0 if far else count
        offset = min(max(rel - count * period, 0.0), period)
        mirror = (mode == BOUNCE) & (count - 2.0 * np.floor(count * 0.5) != 0.0)  # an odd cycle
        mapped = (t_last - offset) if mirror else (t_first + offset)
        mapped = min(max(mapped, t_first), t_last)  # rounding stays inside the range
        cycling = outside & (not hold)
        cycles = count if cycling & (mode == CYCLE_OFFSET) else 0.0
        overshoot = (time - end) if outside & (mode == LINEAR) else 0.0
        floats[0, i] = (end if hold else mapped) if outside else time
        floats[1, i], floats[2, i] = cycles, overshoot
        flags[0, i], flags[1, i], flags[2, i] = early, cycling & mirror, outside & hold
        too_far |= cycling & far
        extras |= (cycles != 0.0) | (overshoot != 0.0)
    return TIME_TOO_FAR if too_far else (EXTRAS if extras else NO_EXTRAS)


@_jit
def locate(
    t, t_first, t_last, pre, post, times, bounds, inv_dt, cursors, sequential, floats, flags, spans
):  # pragma: no cover - compiled by numba
    """Map clip times (N,) into one key track and find each instance's span and ``u``.

    Fills ``floats`` (4, N): local time, cycles, overshoot, ``u``; ``flags`` (3, N): before,
    mirrored, held; and ``spans``. The mapping is ``extrapolation.map_time`` for one range
    (``_map_times``). Sequential access then tries each instance's cursor span and the next
    two (seed: "Acceso secuencial": most likely the same key or the next), else seeks
    outwards from the cursor (``_seek``); a cursor of ``NO_SPAN`` (none used yet), or any
    other that is not a span of the track, searches. It updates the cursors. Random access
    always searches. Both land on the same span, so their results are identical. Returns
    ``EXTRAS`` when some instance has cycles or an overshoot to add afterwards,
    ``TIME_TOO_FAR`` when some time lies ``MAX_CYCLES`` or more cycles out (its local time
    would be noise), else ``NO_EXTRAS``.
    """
    status = _map_times(t, t_first, t_last, pre, post, floats, flags)
    find_spans(times, bounds, inv_dt, cursors, sequential, floats, spans)
    return status


@_jit
def find_spans(times, bounds, inv_dt, cursors, sequential, floats, spans):  # pragma: no cover - compiled
    """``locate``'s second pass: the span and ``u`` (``floats[3]``) of each mapped local time
    ``floats[0]``, from the cursors (updated) or by binary search; see ``locate``."""
    for i in range(floats.shape[1]):
        time = floats[0, i]
        if sequential:
            span = cursors[i]
            if not 0 <= span < times.shape[0]:  # none used yet (a new playback, a seek): search
                span = _search(times, time)
            else:
                # On to the next span and the one after, without a branch: a frame moves a
                # playhead by two spans of 120 Hz motion capture at 60 fps.
                span += time >= bounds[span + 1]
                span += time >= bounds[span + 1]
                if not (bounds[span] <= time < bounds[span + 1]):
                    span = _seek(times, span, time)
            cursors[i] = span
        else:
            span = _search(times, time)
        spans[i] = span
        floats[3, i] = (time - times[span]) * inv_dt[span]


@_jit
def curve_values(spans, u, coefficients, out):  # pragma: no cover - compiled by numba
    """``out[i] = [u³ u² u 1] · C[span]`` for every instance, by Horner (exactly D at u = 0).

    Four columns at a time as one vector (``lanes4.horner4``), the last ``W % 4`` one by one,
    with the same roundings either way.
    """
    if not (inner_c_order(coefficients) and inner_c_order(out)):
        raise ValueError("curve_values needs coefficients and out in C order past their first axis")
    width = coefficients.shape[2]
    whole = width - width % 4
    for i in range(spans.shape[0]):
        c = coefficients[spans[i]]
        w = u[i]
        row = out[i]
        for j in range(0, whole, 4):
            horner4(row, j, c, j, width, w)
        for j in range(whole, width):
            row[j] = ((c[0, j] * w + c[1, j]) * w + c[2, j]) * w + c[3, j]


#: Taylor coefficients of sin x = x·Σ c_k x^(2k), k = 0..10: on |x| ≤ π/2 the first term left
#: out is below 1e-18, so the sum is as accurate as its rounding (within 2 ulp of ``np.sin``).
SINE_TERMS = tuple((-1.0) ** k / math.factorial(2 * k + 1) for k in range(11))


@numba.njit(cache=True, inline="always")
def quarter_sine(x):  # pragma: no cover - compiled by numba
    """sin x for |x| ≤ π/2 as a polynomial: unlike a libm call, a loop of these vectorizes."""
    c = SINE_TERMS
    y = x * x
    p = c[10]
    for k in range(9, 0, -1):
        p = p * y + c[k]
    return x + (x * y) * p  # x exactly, plus the smaller correction: within an ulp or two


#: Instances per pass of ``arc_slerp`` (fewer for blocks of over 16 arcs: at most
#: ``SLERP_VALUES`` arcs a pass), so that its three working arrays stay in the L1 cache.
SLERP_CHUNK = 128
SLERP_VALUES = 2048


@numba.njit(cache=True, nogil=True, boundscheck=False)
def slerp_chunk(members, count):  # pragma: no cover - compiled by numba
    """Instances per pass of ``arc_slerp`` for ``members`` arcs (its working rows hold
    ``slerp_chunk * members`` values each)."""
    return max(1, min(SLERP_CHUNK, SLERP_VALUES // max(members, 1), count))


@numba.njit(cache=True, nogil=True, boundscheck=False)
def arc_slerp(spans, u, frames, half_angle, out):  # pragma: no cover - compiled by numba
    """``arc_slerp_into`` with working rows of its own (allocated per call)."""
    work = np.empty((3, slerp_chunk(half_angle.shape[1], spans.shape[0]) * half_angle.shape[1]))
    arc_slerp_into(spans, u, frames, half_angle, out, work)


@numba.njit(cache=True, nogil=True, boundscheck=False, fastmath={"contract"}, **NO_REFCOUNTS)
def arc_slerp_into(spans, u, frames, half_angle, out, work):  # pragma: no cover - compiled by numba
    """Slerp ``q0·cos(uθ) + q⊥·sin(uθ)`` of every instance's m arcs into ``out`` (N, 4m).

    cos(uθ) and sin(uθ) come from h = sin(uθ/2) (uθ/2 ≤ π/2): 1 - 2h² and 2h·sqrt(1 - h²),
    exactly 1 and 0 at u = 0 (see ``rotation_block.Arcs``). Per chunk of instances the
    angles, then the weights, then the sums are found in three loops: the weights' loop runs
    over chunk × m values in a row, so it vectorizes even when m is 1 or 8 (a loop over one
    instance's m arcs is too short for the vector path). The sums write each arc's quaternion
    as one vector (``lanes4.blend4``, contracted as the scalar statements were). Multiply-adds
    may fuse where the target has fused multiply-add (one rounding fewer); both access modes
    run this same code, so they still give the same bits. ``work`` (3, ≥ chunk × m) holds the
    angles and the two weights (``slerp_chunk``): the caller's, so that nothing is allocated.
    """
    members = half_angle.shape[1]
    count = spans.shape[0]
    chunk = slerp_chunk(members, count)
    if not (inner_c_order(frames) and inner_c_order(out)):
        raise ValueError("arc_slerp needs frames and out in C order past their first axis")
    if work.shape[0] < 3 or work.shape[1] < chunk * members:
        raise ValueError("arc_slerp needs working rows (3, chunk * arcs)")
    angle = work[0]
    along = work[1]
    across = work[2]
    for start in range(0, count, chunk):
        size = min(chunk, count - start)
        for i in range(size):
            span, w = spans[start + i], u[start + i]
            for j in range(members):
                angle[i * members + j] = w * half_angle[span, j]
        for k in range(size * members):
            half = quarter_sine(angle[k])
            squared = half * half
            along[k] = 1.0 - (squared + squared)
            across[k] = (half + half) * math.sqrt(1.0 - squared)
        for i in range(size):
            frame = frames[spans[start + i]]  # (m, 2, 4): arc j's q0 at element 8j, q⊥ at 8j + 4
            row = out[start + i]
            for j in range(members):
                blend4(row, 4 * j, along[i * members + j], frame, 8 * j, across[i * members + j], 8 * j + 4)


def flat(array: np.ndarray) -> np.ndarray:
    """An (N, 1) column as the (N,) C-contiguous view the kernels take (copied only if it must)."""
    return np.ascontiguousarray(array.reshape(-1))


def as_quaternions(rows: np.ndarray) -> np.ndarray:
    """Rows (N, 4m) with contiguous columns as (N, m, 4): splitting that axis is always a view."""
    return rows.reshape(len(rows), -1, 4)


@_jit
def _locate_channel(c, t, tracks, status, cursors, sequential, scratch):  # pragma: no cover - compiled
    """``locate`` of channel ``c`` of laid-out key tracks into the shared ``scratch``.

    ``tracks`` = (t_first, t_last, pre, post, key_start, times, bounds, inv_dt, same_range):
    per channel its range and modes; its keys ``times[key_start[c]:key_start[c + 1]]``, its
    bounds one more (the padding span's end); whether its range and modes are those of channel
    ``c - 1``. Such a channel's times map as that one's did: the mapping in ``scratch`` and its
    ``status`` are kept, and only the spans are found. Returns the channel's first key index and
    ``locate``'s status.
    """
    t_first, t_last, pre, post, key_start, times, bounds, inv_dt, same_range = tracks
    floats, flags, spans = scratch
    first, last = key_start[c], key_start[c + 1]
    if c == 0 or not same_range[c]:
        status = _map_times(t, t_first[c], t_last[c], pre[c], post[c], floats, flags)
    keys, key_bounds = times[first:last], bounds[first + c : last + c + 1]
    find_spans(keys, key_bounds, inv_dt[first:last], cursors[c], sequential, floats, spans)
    return first, status


@_jit
def solo_curves(t, tracks, cursors, sequential, scratch, curves, out):  # pragma: no cover - compiled
    """Every vector channel keyed alone, one after another, into its columns of ``out``.

    ``curves`` = (coefficient_start, coefficients, widths, columns, value_start, key_values,
    cycle_delta, slope_pre, slope_post): per channel c its coefficients (K, 4, W) flattened from
    ``coefficient_start[c]``, its first column; its key values (for on-key fixes, when
    ``value_start[c] >= 0``) and its extrapolation rows (W each) flat the same way. Each channel
    is located (``_locate_channel``), evaluated (``curve_values``) and extrapolated as
    ``CurveBlock.evaluate_at`` does. Returns ``NO_EXTRAS``, or ``TIME_TOO_FAR`` / ``VALUE_TOO_FAR``
    when a time is too far out to map or an extrapolated value overflowed.
    """
    (
        coefficient_start,
        coefficients,
        widths,
        columns,
        value_start,
        key_values,
        cycle_delta,
        slope_pre,
        slope_post,
    ) = curves
    floats, flags, spans = scratch
    key_start = tracks[4]
    extra = 0
    finite = True
    status = NO_EXTRAS
    for c in range(widths.shape[0]):
        _, status = _locate_channel(c, t, tracks, status, cursors, sequential, scratch)
        if status == TIME_TOO_FAR:
            return TIME_TOO_FAR
        keys, width, column = key_start[c + 1] - key_start[c], widths[c], columns[c]
        start = coefficient_start[c]
        block = coefficients[start : start + keys * 4 * width].reshape((keys, 4, width))
        target = out[:, column : column + width]
        curve_values(spans, floats[3], block, target)
        if value_start[c] >= 0:
            values = key_values[value_start[c] : value_start[c] + keys * width].reshape((keys, width))
            for i in range(t.shape[0]):
                if floats[3, i] == 0.0:
                    for j in range(width):
                        target[i, j] = values[spans[i], j]
        if status == EXTRAS:
            for i in range(t.shape[0]):
                for j in range(width):
                    target[i, j] += floats[1, i] * cycle_delta[extra + j]
            for i in range(t.shape[0]):
                slope = slope_pre if flags[0, i] else slope_post
                for j in range(width):
                    target[i, j] += floats[2, i] * slope[extra + j]
                    finite &= math.isfinite(target[i, j])
        extra += width
    return NO_EXTRAS if finite else VALUE_TOO_FAR


@_jit
def solo_rotations(t, tracks, cursors, sequential, scratch, rotations, extras, work, out):  # pragma: no cover
    """Every step or slerp rotation channel keyed alone, one after another, into ``out``.

    ``rotations`` = (step, keys, frames, half_angle, columns), laid out as in ``solo_curves``;
    ``step[c]`` picks the held key over the arc. Sets ``extras[c]`` to channel c's ``locate``
    status: ``EXTRAS`` where it still needs its cycles or overshoot applied (in numpy,
    ``extrapolation.add_rotation_extrapolation``), ``TIME_TOO_FAR`` where a time cannot be mapped;
    ``work`` is the slerp's working rows (``arc_slerp_into``, one arc). Returns the highest
    status (they rise with their severity).
    """
    step, keys, frames, half_angle, columns = rotations
    floats, _, spans = scratch
    key_start = tracks[4]
    status = NO_EXTRAS
    highest = NO_EXTRAS
    for c in range(step.shape[0]):
        first, status = _locate_channel(c, t, tracks, status, cursors, sequential, scratch)
        extras[c] = status
        highest = max(highest, status)
        last = key_start[c + 1]
        target = out[:, columns[c] : columns[c] + 4]
        if step[c]:
            for i in range(t.shape[0]):
                for d in range(4):
                    target[i, d] = keys[first + spans[i], d]
        else:
            arc_slerp_into(spans, floats[3], frames[first:last], half_angle[first:last], target, work)
    return highest
