"""Channels that share one key-time track, searched once per instance for all of them.

Every channel of a glTF sampler, every joint of a BVH and most baked clips key all their
channels at the same times. A block holds those times once, maps each instance's clip time
into them once (one extrapolation mapping, one span search, one ``u``) and lets its subclass
evaluate every member channel from that one ``u``.

Span ``K - 1`` is a padding span that starts on the last key and holds it: a time on the
last key lands there with ``u = 0``, so on-key values come out exact with no extra test.
"""

from __future__ import annotations

import numpy as np

from player.animation.block_kernels import EXTRAS, NO_SPAN, SLERP_CHUNK, flat, refuse_too_far
from player.animation.block_kernels import locate as kernel_locate
from player.animation.direct_calls import Direct
from player.animation.extrapolation import LocalTime
from player.animation.packed_curves import frozen
from player.animation.validation import checked_cursors
from player.errors import InvalidArgumentError
from player.maths.numbers import real_array

_NO_CURSORS = np.zeros(1, dtype=np.int64)
_DIRECT_LOCATE = Direct(kernel_locate)


class LocateScratch:
    """Arrays ``KeyBlock.locate`` fills for ``count`` instances, with their views made once.

    ``floats`` (4, count): local time, cycles, overshoot, ``u``; ``flags`` (3, count): before,
    mirrored, held; the spans. What ``locate`` returns are (count, 1) views of them.
    """

    def __init__(self, count: int) -> None:
        self.floats = np.empty((4, count))
        self.flags = np.empty((3, count), dtype=np.bool_)
        self.spans = np.empty((count, 1), dtype=np.int64)
        self.span_row = self.spans[:, 0]
        self.u_row = self.floats[3]
        #: What the compiled loops fill, as they take it: (floats, flags, spans (count,)).
        self.kernel_arrays = (self.floats, self.flags, self.span_row)
        self.u = self.u_row[:, None]
        #: The slerp's working rows for one arc (``block_kernels.arc_slerp_into``), for the
        #: rotations keyed alone: the compiled loops allocate nothing.
        self.slerp_work = np.empty((3, SLERP_CHUNK))
        rows = (*(row[:, None] for row in self.floats[:3]), *(row[:, None] for row in self.flags))
        #: The located times as ``LocalTime`` views, without and with extras to add (made once).
        self.local_times = (LocalTime(*rows, False), LocalTime(*rows, True))

    @property
    def nbytes(self) -> int:
        """Bytes held."""
        return self.floats.nbytes + self.flags.nbytes + self.spans.nbytes + self.slerp_work.nbytes


def check_spans(spans: np.ndarray, limit: int, field: str = "spans") -> None:
    """Refuse spans that are not int64 within 0..limit - 1: the compiled loops index with them
    unchecked."""
    if spans.dtype != np.int64 or (len(spans) and not (spans.min() >= 0 and spans.max() < limit)):
        raise InvalidArgumentError(f"{field} must be int64 spans 0..{limit - 1}", field=field)


def output_rows(out: object, count: int, width: int) -> np.ndarray:
    """``out`` checked to be a writable (count, width) float64 ndarray with contiguous columns,
    which the compiled loops write through pointers, or a new array when it is ``None``."""
    if out is None:
        return np.empty((count, width))
    if (
        type(out) is not np.ndarray
        or out.shape != (count, width)
        or out.dtype != np.float64
        or out.strides[1] != 8
        or not out.flags.writeable
    ):
        raise InvalidArgumentError(
            f"out must be writable float64 of shape ({count}, {width}) with contiguous columns, "
            f"got {getattr(out, 'dtype', type(out).__name__)} {getattr(out, 'shape', '')}",
            field="out",
        )
    return out


def share_key_track(a_times: np.ndarray, b_times: np.ndarray) -> bool:
    """True when two channels' key times are identical, bit for bit."""
    return a_times.shape == b_times.shape and bool(np.array_equal(a_times, b_times))


class KeyBlock:
    """Key times (K,) shared by ``channel_count`` channels with the same extrapolation modes."""

    channel_count: int
    width: int

    def __init__(self, times: np.ndarray, pre: int, post: int) -> None:
        times = np.asarray(times, dtype=np.float64)
        self.key_count = len(times)
        self.times = frozen(times)
        # Span k runs from times[k] to bounds[k + 1]; the padding span K-1 runs to +inf.
        self.bounds = frozen(np.append(times, np.inf))
        widths = np.diff(times)
        self.inv_dt = frozen(np.append(1.0 / widths, 0.0))
        self.t_first = float(times[0])
        self.t_last = float(times[-1])
        self.pre = int(pre)
        self.post = int(post)
        #: The track as ``block_kernels.locate`` takes it, after the clip times.
        self._track = (self.t_first, self.t_last, self.pre, self.post, self.times, self.bounds, self.inv_dt)

    def new_cursors(self, count: int) -> np.ndarray:
        """One cursor per instance (the span it used last), none used yet (``NO_SPAN``)."""
        return np.full((count, 1), NO_SPAN, dtype=np.int64)

    @staticmethod
    def new_scratch(count: int) -> LocateScratch:
        """What ``locate`` fills, made once and reused frame after frame for ``count`` instances."""
        return LocateScratch(count)

    def locate(
        self, t: np.ndarray, cursors: np.ndarray | None, scratch: LocateScratch | None = None
    ) -> tuple[LocalTime, np.ndarray, np.ndarray]:
        """Local times, spans and ``u`` in [0, 1), each (N, 1), for clip times ``t`` (N, 1).

        One compiled pass maps the times (``extrapolation.map_time``) and finds the spans:
        with ``cursors`` (sequential access) from each instance's last span, updating them;
        without, by binary search. Both find the same span. The results live in ``scratch``
        when given, so they last until its next use.
        """
        t = real_array(t, "t", copy=False)
        count = len(t)
        if np.shape(t) != (count, 1):  # the compiled loop writes one row per time into ``scratch``
            raise InvalidArgumentError(f"t must have shape (N, 1), got {np.shape(t)}", field="t")
        scratch = LocateScratch(count) if scratch is None else scratch
        sequential = cursors is not None
        # The compiled loop does not check bounds: every array must hold ``count`` instances.
        if scratch.spans.shape != (count, 1):
            raise InvalidArgumentError(
                f"scratch must be for {count} instances, got {scratch.spans.shape[0]}", field="scratch"
            )
        if sequential:
            checked_cursors(cursors, (count, 1), "cursors")
        status = self.locate_rows(flat(t), cursors.reshape(-1) if sequential else None, scratch)
        return scratch.local_times[status], scratch.spans, scratch.u

    def locate_rows(
        self, t: np.ndarray, cursors: np.ndarray | None, scratch: LocateScratch, direct: bool = False
    ) -> int:
        """``locate`` of clip times (N,) into ``scratch``, with cursors (N,) or none, unchecked.

        The sampler's per-frame path, whose arrays are made for its instance count (the
        compiled loop does not check bounds); with ``direct``, all of them plain C-ordered,
        aligned arrays (``direct_calls``), it skips numba's dispatch. Returns the index of the
        located times in ``scratch.local_times``: 1 when some instance has cycles or an
        overshoot to add.
        """
        sequential = cursors is not None
        status = (_DIRECT_LOCATE if direct else kernel_locate)(
            t, *self._track, cursors if sequential else _NO_CURSORS, sequential, *scratch.kernel_arrays
        )
        if status > EXTRAS:
            refuse_too_far(status)
        return status

    def evaluate_at(
        self, local: LocalTime, spans: np.ndarray, u: np.ndarray, out: np.ndarray | None = None
    ) -> np.ndarray:
        """The members' values at times already located on this block's key track (into ``out``).

        ``spans`` and ``u`` are (N, 1), as ``locate`` gives them; ``out`` (N, W), for instance
        columns of a pose array, receives the values in place.
        """
        spans, u = np.asarray(spans), real_array(u, "u", copy=False)
        count = len(u)
        if np.shape(spans) != (count, 1) or np.shape(u) != (count, 1):
            raise InvalidArgumentError(
                f"spans and u must have shape (N, 1), got {np.shape(spans)} and {np.shape(u)}", field="spans"
            )
        span_row = flat(spans)
        check_spans(span_row, self.key_count)
        values = self._output(count, out)
        self.evaluate_rows(local, span_row, flat(u), values)
        return self._shaped(values)

    def evaluate_rows(self, local: LocalTime, spans: np.ndarray, u: np.ndarray, out: np.ndarray) -> None:
        """``evaluate_at`` of spans and ``u`` (N,) into ``out`` (N, W) with contiguous columns, unchecked."""
        raise NotImplementedError

    def _shaped(self, values: np.ndarray) -> np.ndarray:
        """The values (N, W) as ``evaluate_at`` returns them."""
        return values

    def _output(self, count: int, out: np.ndarray | None) -> np.ndarray:
        """``out`` checked to be writable (count, width) float64 with contiguous columns, or a new array."""
        return output_rows(out, count, self.width)

    def evaluate(self, t: np.ndarray, cursors: np.ndarray | None = None) -> np.ndarray:
        """The members' values at clip times ``t`` (N, 1): locate, then evaluate there."""
        return self.evaluate_at(*self.locate(t, cursors))

    @property
    def nbytes(self) -> int:
        """Bytes of the block's shared arrays."""
        return sum(value.nbytes for value in vars(self).values() if hasattr(value, "nbytes"))
