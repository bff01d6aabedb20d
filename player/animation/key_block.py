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

from player.animation.block_kernels import flat, locate_spans
from player.animation.extrapolation import LocalTime, map_time
from player.animation.packed_curves import frozen

_NO_CURSORS = np.zeros(1, dtype=np.int64)


def share_key_track(a_times: np.ndarray, b_times: np.ndarray) -> bool:
    """True when two channels' key times are identical, bit for bit."""
    return a_times.shape == b_times.shape and bool(np.array_equal(a_times, b_times))


class KeyBlock:
    """Key times (K,) shared by ``channel_count`` channels with the same extrapolation modes."""

    channel_count: int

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

    def new_cursors(self, count: int) -> np.ndarray:
        """One cursor per instance (the span it used last), all on the first span."""
        return np.zeros((count, 1), dtype=np.int64)

    def locate(self, t: np.ndarray, cursors: np.ndarray | None) -> tuple[LocalTime, np.ndarray, np.ndarray]:
        """Local times, spans and ``u`` in [0, 1), each (N, 1), for clip times ``t`` (N, 1).

        With ``cursors`` (sequential access) each instance's last span is tried first and the
        cursors are updated; without, every span is binary-searched. Both find the same span.
        """
        local = map_time(t, self.t_first, self.t_last, self.pre, self.post)
        count = len(t)
        spans = np.empty((count, 1), dtype=np.int64)
        u = np.empty((count, 1))
        sequential = cursors is not None
        locate_spans(
            flat(local.time),
            self.times,
            self.bounds,
            self.inv_dt,
            cursors.reshape(-1) if sequential else _NO_CURSORS,
            sequential,
            spans.reshape(-1),
            u.reshape(-1),
        )
        return local, spans, u

    def evaluate_at(self, local: LocalTime, spans: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The members' values at times already located on this block's key track."""
        raise NotImplementedError

    def evaluate(self, t: np.ndarray, cursors: np.ndarray | None = None) -> np.ndarray:
        """The members' values at clip times ``t`` (N, 1): locate, then evaluate there."""
        return self.evaluate_at(*self.locate(t, cursors))

    @property
    def nbytes(self) -> int:
        """Bytes of the block's shared arrays."""
        return sum(value.nbytes for value in vars(self).values() if hasattr(value, "nbytes"))
