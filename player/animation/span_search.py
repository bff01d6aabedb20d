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

    def sequential(self, local_time: np.ndarray, cursors: np.ndarray) -> np.ndarray:
        """Span of each time walking from ``cursors`` (N, C), which are updated in place."""
        spans = cursors
        times = self.times
        for _ in range(WALK_STEPS):
            ahead = (local_time >= times[spans + 1]) & (spans < self.last_span)
            behind = local_time < times[spans]
            spans = spans + ahead - behind
        found = (times[spans] <= local_time) & ((local_time < times[spans + 1]) | (spans == self.last_span))
        if not found.all():
            lost = ~found
            channels = np.broadcast_to(np.arange(self.channel_count), spans.shape)[lost]
            spans[lost] = self.random(local_time[lost], channels)
        cursors[...] = spans
        return spans
