"""Finding each channel's span for many (instance, channel) times at once.

One binary search over all channels' key times packed together: what a channel evaluated on
its own (``Channel.evaluate``) uses. Playback of compiled clips searches per key track
instead, from each instance's cursor (``key_block``).
"""

from __future__ import annotations

import numpy as np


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

    def random(self, local_time: np.ndarray, channels: np.ndarray | None = None) -> np.ndarray:
        """Span of each time by binary search; ``local_time`` is (..., C) or matches ``channels``."""
        if channels is None:
            channels = np.broadcast_to(np.arange(self.channel_count), local_time.shape)
        queries = channels + 1j * local_time
        spans = np.searchsorted(self._search_keys, queries, side="right") - 1
        # Times before a channel's first key take its first span, not the last of the channel before.
        return np.clip(spans, self.first_key[channels], self.last_span[channels])
