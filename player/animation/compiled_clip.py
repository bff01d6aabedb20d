"""A clip compiled for playback: immutable packed arrays shared by every instance.

Channels are grouped by kind (translation, scale, rotation, and free channels by dimension);
each group is one packed array set, so sampling loops over kinds, never over channels.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from player.animation.clip import ROTATION, SCALE, TRANSLATION
from player.animation.packed_curves import PackedCurves
from player.animation.packed_rotations import PackedRotations
from player.animation.pose import PoseLayout, ScalarColumns

if TYPE_CHECKING:
    from player.animation.clip import Clip


class CompiledClip:
    """Packed, read-only data of one clip; samplers keep only their own small state."""

    def __init__(self, clip: Clip) -> None:
        self.name = clip.name
        self.start = clip.start
        self.end = clip.end
        tracks = clip.tracks
        by_path = {path: [t for t in tracks if t.path == path] for path in (TRANSLATION, ROTATION, SCALE)}
        free = [t for t in tracks if t.path not in (TRANSLATION, ROTATION, SCALE)]
        self.translation = PackedCurves([t.channel.data for t in by_path[TRANSLATION]], 3)
        self.scale = PackedCurves([t.channel.data for t in by_path[SCALE]], 3)
        self.rotation = PackedRotations([t.channel.data for t in by_path[ROTATION]])
        columns, start = [], 0
        for track in free:
            stop = start + track.channel.dimension
            columns.append(ScalarColumns(track.target, track.path, start, stop, track.channel.is_scalar))
            start = stop
        self.free: dict[int, tuple[PackedCurves, np.ndarray]] = {}
        for dimension in sorted({t.channel.dimension for t in free}):
            members = [i for i, t in enumerate(free) if t.channel.dimension == dimension]
            column_index = np.concatenate([np.arange(columns[i].start, columns[i].stop) for i in members])
            column_index.setflags(write=False)
            packed = PackedCurves([free[i].channel.data for i in members], dimension)
            self.free[dimension] = (packed, column_index)
        self.layout = PoseLayout(
            tuple(t.target for t in by_path[TRANSLATION]),
            tuple(t.target for t in by_path[ROTATION]),
            tuple(t.target for t in by_path[SCALE]),
            tuple(columns),
        )

    def groups(self) -> dict[str, PackedCurves | PackedRotations]:
        """Every packed group by name (``free<D>`` for free channels of dimension D)."""
        named: dict[str, PackedCurves | PackedRotations] = {
            TRANSLATION: self.translation,
            ROTATION: self.rotation,
            SCALE: self.scale,
        }
        named.update({f"free{d}": packed for d, (packed, _) in self.free.items()})
        return named

    @property
    def nbytes(self) -> int:
        """Bytes held by the packed arrays (stored once, however many instances play the clip)."""
        return sum(
            value.nbytes
            for group in self.groups().values()
            for value in vars(group).values()
            if isinstance(value, np.ndarray)
        ) + sum(g.index.times.nbytes * 3 for g in self.groups().values())

    def __repr__(self) -> str:
        counts = {name: group.channel_count for name, group in self.groups().items()}
        return f"CompiledClip({self.name!r}, {counts})"
