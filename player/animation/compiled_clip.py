"""A clip compiled for playback: immutable packed arrays shared by every instance.

Channels that share their key times (and extrapolation modes, and for rotations their
interpolation) form blocks, each searched once per instance (see ``key_block``). The rest,
each keyed at its own times, are one-channel blocks, sampled together per pose array by one
compiled loop (``solo_channels``). Sampling loops over blocks, never over instances, keys or
channels keyed alone.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from player.animation.clip import ROTATION, SCALE, TRANSLATION
from player.animation.curve_block import CurveBlock
from player.animation.key_block import KeyBlock
from player.animation.pose import PoseLayout, ScalarColumns
from player.animation.rotation_block import RotationBlock
from player.animation.rules import RotationInterpolation
from player.animation.solo_channels import SoloCurves, SoloRotations, SoloTracks

if TYPE_CHECKING:
    from player.animation.clip import Clip, Track


@dataclass(frozen=True)
class Run:
    """Block columns ``source`` copied to columns ``destination`` of one flattened pose array."""

    field: str
    destination: slice
    source: slice


def _key_track(track: Track) -> tuple:
    """What channels must share to sit on one key track: key times and extrapolation modes."""
    data = track.channel.data
    return (data.times.tobytes(), data.pre, data.post)


def _merge(runs: list[Run]) -> tuple[Run, ...]:
    """Adjacent runs into one where both their sources and destinations continue each other."""
    merged: list[Run] = []
    for run in runs:
        last = merged[-1] if merged else None
        if (
            last is not None
            and last.field == run.field
            and last.destination.stop == run.destination.start
            and last.source.stop == run.source.start
        ):
            merged[-1] = Run(
                run.field,
                slice(last.destination.start, run.destination.stop),
                slice(last.source.start, run.source.stop),
            )
        else:
            merged.append(run)
    return tuple(merged)


class CompiledClip:
    """Packed, read-only data of one clip; samplers keep only their own small state."""

    def __init__(self, clip: Clip) -> None:
        self.name = clip.name
        self.start = clip.start
        self.end = clip.end
        tracks: dict[tuple, list[Track]] = {}
        for track in clip.tracks:
            tracks.setdefault(_key_track(track), []).append(track)
        position = {id(t): i for i, t in enumerate(clip.tracks)}
        alone = sorted((m[0] for m in tracks.values() if len(m) == 1), key=lambda t: position[id(t)])
        # Pose rows and scalar columns are handed out in order: channels keyed alone first
        # (by kind, in track order), then each block's members.
        self._rows: dict[str, list[str]] = {TRANSLATION: [], ROTATION: [], SCALE: []}
        self._columns: list[ScalarColumns] = []
        self._pack_alone(alone)
        # A key track of several channels: one vector block and one rotation block per
        # interpolation, all located once per instance (``block_tracks`` names the track).
        self.blocks: list[tuple[CurveBlock | RotationBlock, tuple[Run, ...]]] = []
        self.block_tracks: list[int] = []
        for number, members in enumerate(m for m in tracks.values() if len(m) > 1):
            vectors = [t for t in members if t.path != ROTATION]
            kinds: dict[int, list[Track]] = {}
            for t in members:
                if t.path == ROTATION:
                    kinds.setdefault(t.channel.data.interpolation, []).append(t)
            for group in ([vectors] if vectors else []) + list(kinds.values()):
                self.blocks.append(self._block(group))
                self.block_tracks.append(number)
        rows = self._rows
        self.layout = PoseLayout(
            tuple(rows[TRANSLATION]), tuple(rows[ROTATION]), tuple(rows[SCALE]), tuple(self._columns)
        )
        self.widths = {
            TRANSLATION: 3 * len(rows[TRANSLATION]),
            ROTATION: 4 * len(rows[ROTATION]),
            SCALE: 3 * len(rows[SCALE]),
            "scalars": self.layout.scalar_width,
        }

    def _add_columns(self, track: Track) -> ScalarColumns:
        """The next scalar columns, for one free (non-TRS) channel."""
        start = self._columns[-1].stop if self._columns else 0
        placed = ScalarColumns(
            track.target, track.path, start, start + track.channel.dimension, track.channel.is_scalar
        )
        self._columns.append(placed)
        return placed

    def _pack_alone(self, alone: list[Track]) -> None:
        """Channels keyed at their own times: one-channel blocks, by kind in track order.

        Those a compiled loop can take together (``solo_channels``: vectors, step and slerp
        rotations) are grouped per pose array; squad and cubic rotations stay single blocks.
        """
        by_path = {path: [t for t in alone if t.path == path] for path in (TRANSLATION, ROTATION, SCALE)}
        free = [t for t in alone if t.path not in (TRANSLATION, ROTATION, SCALE)]
        self.alone_blocks: list[tuple[CurveBlock | RotationBlock, tuple[Run, ...]]] = []
        self.solo: list[tuple[CurveBlock | RotationBlock, tuple[Run, ...]]] = []
        grouped: dict[str, list[tuple[CurveBlock | RotationBlock, int]]] = {}
        for path in (TRANSLATION, ROTATION, SCALE):
            width = 4 if path == ROTATION else 3
            for row, track in enumerate(by_path[path]):
                self._rows[path].append(track.target)
                run = Run(path, slice(width * row, width * (row + 1)), slice(0, width))
                data = track.channel.data
                block = RotationBlock([data]) if path == ROTATION else CurveBlock([data])
                self.alone_blocks.append((block, (run,)))
                if path == ROTATION and block.interpolation not in (
                    RotationInterpolation.STEP,
                    RotationInterpolation.SLERP,
                ):
                    self.solo.append((block, (run,)))
                else:
                    grouped.setdefault(path, []).append((block, width * row))
        for track in free:
            columns = self._add_columns(track)
            run = Run("scalars", slice(columns.start, columns.stop), slice(0, columns.stop - columns.start))
            block = CurveBlock([track.channel.data])
            self.alone_blocks.append((block, (run,)))
            grouped.setdefault("scalars", []).append((block, columns.start))
        #: (cursor name, group, pose array) of the channels keyed alone sampled together.
        self.solo_groups: list[tuple[str, SoloTracks, str]] = []
        for field, members in grouped.items():
            kind = SoloRotations if field == ROTATION else SoloCurves
            group = kind([block for block, _ in members], [column for _, column in members])
            self.solo_groups.append((f"alone_{field}", group, field))

    def _block(self, members: list[Track]) -> tuple[CurveBlock | RotationBlock, tuple[Run, ...]]:
        """A block of channels sharing key times, and where its output columns go in the pose."""
        if members[0].path == ROTATION:
            rows = self._rows[ROTATION]
            first = len(rows)
            rows += [t.target for t in members]
            run = Run(ROTATION, slice(4 * first, 4 * len(rows)), slice(0, 4 * len(members)))
            return RotationBlock([t.channel.data for t in members]), (run,)
        order = {TRANSLATION: 0, SCALE: 1}  # translations, then scales, then free channels
        members = sorted(members, key=lambda t: order.get(t.path, 2))
        runs, source = [], 0
        for track in members:
            width = track.channel.dimension
            if track.path in order:
                row = len(self._rows[track.path])
                self._rows[track.path].append(track.target)
                runs.append(Run(track.path, slice(3 * row, 3 * row + 3), slice(source, source + width)))
            else:
                placed = self._add_columns(track)
                runs.append(Run("scalars", slice(placed.start, placed.stop), slice(source, source + width)))
            source += width
        return CurveBlock([t.channel.data for t in members]), _merge(runs)

    def block_plan(self) -> list[tuple[str, KeyBlock, tuple[Run, ...]]]:
        """The blocks a sampler evaluates, each with the cursor name of its key track.

        Blocks on one key track share a cursor name (``track<i>``) and come one after another:
        the sampler locates the instances once for all of them. Squad and cubic rotations keyed
        alone follow, each its own key track (``solo<i>``); the other channels keyed alone are
        sampled by ``solo_groups``.
        """
        plan = [
            (f"track{number}", block, runs)
            for number, (block, runs) in zip(self.block_tracks, self.blocks, strict=True)
        ]
        return plan + [(f"solo{i}", block, runs) for i, (block, runs) in enumerate(self.solo)]

    @property
    def nbytes(self) -> int:
        """Bytes held by the packed arrays (stored once, however many instances play the clip).

        Channels keyed alone count twice: as one-channel blocks and laid end to end for
        ``solo_groups``.
        """
        groups = [block for block, _ in self.blocks + self.alone_blocks]
        return sum(g.nbytes for g in groups) + sum(group.nbytes for _, group, _ in self.solo_groups)

    def __repr__(self) -> str:
        shared = [block.channel_count for block, _ in self.blocks]
        return (
            f"CompiledClip({self.name!r}, blocks of {shared} channels, {len(self.alone_blocks)} keyed alone)"
        )
