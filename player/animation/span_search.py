"""Finding each channel's span for many (instance, channel) times at once.

Random access is one binary search over all channels' key times packed together; sequential
access starts from each instance's cursor per channel (seed: "Acceso secuencial") and walks a
few spans before falling back to the binary search. Both pick the same span, so results are
bit-identical.
"""

from __future__ import annotations

import numpy as np

#: Spans a cursor walks (forward or back) before sequential access falls back to binary search.
WALK_STEPS = 2


class SpanIndex:
    """Key times of C channels packed end to end; span k of a channel runs from key k to k+1.

    Channel c owns keys ``first_key[c] .. last_span[c] + 1`` (at least two; a one-key channel
    is stored with a padding key). Span indices are global key indices.
    """

    def __init__(self, times: np.ndarray, key_counts: np.ndarray) -> None:
        self.times = times
        self.channel_count = len(key_counts)
        self.first_key = (np.cumsum(key_counts) - key_counts).astype(np.int64)
        self.last_span = self.first_key + key_counts.astype(np.int64) - 2
        channel_of_key = np.repeat(np.arange(self.channel_count), key_counts)
        # Complex numbers sort lexicographically (real, then imaginary): the real part keeps
        # channels apart and the imaginary part holds the exact key time, so one
        # searchsorted finds the span of every channel without rescaling any time.
        self._search_keys = channel_of_key + 1j * times
        for array in (self.times, self.first_key, self.last_span, self._search_keys):
            array.setflags(write=False)

    def new_cursors(self, count: int) -> np.ndarray:
        """Cursors for ``count`` instances, each at the first span of every channel."""
        return np.array(np.broadcast_to(self.first_key, (count, self.channel_count)))

    def random(self, local_time: np.ndarray, channels: np.ndarray | None = None) -> np.ndarray:
        """Span of each time by binary search; ``local_time`` is (..., C) or matches ``channels``."""
        if channels is None:
            channels = np.broadcast_to(np.arange(self.channel_count), local_time.shape)
        queries = channels + 1j * local_time
        spans = np.searchsorted(self._search_keys, queries, side="right") - 1
        return np.minimum(spans, self.last_span[channels])

    def _holds(self, local_time: np.ndarray, spans: np.ndarray, last: np.ndarray) -> np.ndarray:
        """True where ``spans`` holds ``local_time`` (a channel's last span also holds its end)."""
        times = self.times
        return (times[spans] <= local_time) & ((local_time < times[spans + 1]) | (spans == last))

    def sequential(self, local_time: np.ndarray, cursors: np.ndarray) -> np.ndarray:
        """Span of each time walking from ``cursors`` (N, C), which are updated in place.

        Most (instance, channel) pairs are still in the span they used last: only the others
        walk, a few spans at most, and any still lost after that are searched for.
        """
        last_span = np.broadcast_to(self.last_span, cursors.shape)
        moved = ~self._holds(local_time, cursors, last_span)
        if moved.any():
            times = self.times
            spans, t, last = cursors[moved], local_time[moved], last_span[moved]
            for _ in range(WALK_STEPS):
                ahead = (t >= times[spans + 1]) & (spans < last)
                behind = t < times[spans]
                spans = spans + ahead - behind
            lost = ~self._holds(t, spans, last)
            if lost.any():
                channels = np.broadcast_to(np.arange(self.channel_count), cursors.shape)[moved][lost]
                spans[lost] = self.random(t[lost], channels)
            cursors[moved] = spans
        return cursors
