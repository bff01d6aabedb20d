"""Sampling a compiled clip for many instances at once, each with its own playback state.

The clip data is shared (``sampler.compiled``); per instance there is only a time, a speed,
a start offset and one cursor per channel (seed: "Acceso secuencial", twenty characters).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from player.animation.clip import Clip
from player.animation.compiled_clip import CompiledClip
from player.animation.pose import Pose
from player.animation.validation import as_float_array
from player.errors import InvalidArgumentError

MODES = ("sequential", "random")
#: From this many instances, channels keyed alone are sampled as one-channel blocks (one
#: search and one ``u`` each, batched over the instances); below it, packed by kind.
SOLO_FROM = 160


@dataclass
class PlaybackState:
    """Per-instance playback state: the playhead is ``offset + time``; ``time`` grows by ``speed``.

    ``cursors`` holds, per packed group, the span each instance used last: one per channel
    keyed alone, one per block of channels that share their key times.
    """

    time: np.ndarray
    speed: np.ndarray
    offset: np.ndarray
    cursors: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def playhead(self) -> np.ndarray:
        """Clip time of each instance now."""
        return self.offset + self.time

    @property
    def nbytes(self) -> int:
        """Bytes of state held for all instances."""
        arrays = [self.time, self.speed, self.offset, *self.cursors.values()]
        return sum(array.nbytes for array in arrays)


class Sampler:
    """Evaluates every channel of one clip for ``count`` instances per call, vectorized.

    ``sample(times)`` takes each instance's clip time; ``update(dt)`` advances the playheads
    by ``speed * dt`` and samples there. ``mode="sequential"`` walks from the cursors,
    ``"random"`` binary-searches; both give bit-identical poses.
    """

    def __init__(
        self, clip: Clip | CompiledClip, count: int, *, offsets: object = 0.0, speeds: object = 1.0
    ) -> None:
        if isinstance(count, bool) or not isinstance(count, int | np.integer) or count < 1:
            raise InvalidArgumentError(
                f"instance count must be a positive integer, got {count!r}", field="count"
            )
        self.compiled = clip.compile() if isinstance(clip, Clip) else clip
        if not isinstance(self.compiled, CompiledClip):
            raise InvalidArgumentError("Sampler needs a Clip or a CompiledClip", field="clip")
        self.count = int(count)
        # Many instances: channels keyed alone run as one-channel blocks (see CompiledClip.solo).
        self.solo = self.count >= SOLO_FROM
        self._blocks, self._whole = self.compiled.block_plan(self.solo)
        groups = [(name, block) for name, block, _ in self._blocks]
        if not self.solo:
            groups += list(self.compiled.packed_groups().items())
        cursors = {name: group.new_cursors(self.count) for name, group in groups}
        self.state = PlaybackState(
            np.zeros(self.count),
            self._per_instance(speeds, "speeds").copy(),
            self._per_instance(offsets, "offsets").copy(),
            cursors,
        )

    def _per_instance(self, values: object, field: str) -> np.ndarray:
        """A scalar or an (N,) array of finite numbers as an (N,) float64 array."""
        array = as_float_array(values, field)
        if array.ndim == 0:
            return np.full(self.count, float(array))
        if array.shape != (self.count,):
            raise InvalidArgumentError(
                f"{field} must be a number or have shape ({self.count},), got {array.shape}", field=field
            )
        return array

    def sample(self, times: object, mode: str = "sequential") -> Pose:
        """Pose of every instance at its clip time (``times``: a number or an (N,) array)."""
        if mode not in MODES:
            raise InvalidArgumentError(
                f"unknown sampling mode {mode!r} (expected one of: {', '.join(MODES)})"
            )
        t = self._per_instance(times, "times")[:, None]
        compiled, cursors, count = self.compiled, self.state.cursors, self.count
        sequential = mode == "sequential"
        layout = compiled.layout
        located: dict[str, tuple] = {}  # blocks on one key track locate the instances once
        block_values = []
        for name, block, _ in self._blocks:
            if name not in located:
                located[name] = block.locate(t, cursors[name] if sequential else None)
            block_values.append(block.evaluate_at(*located[name]).reshape(count, -1))
        whole = self._whole
        fields = {}
        for name, width in (
            ("translation", 3 * len(layout.translation)),
            ("rotation", 4 * len(layout.rotation)),
            ("scale", 3 * len(layout.scale)),
            ("scalars", layout.scalar_width),
        ):
            # One block filling the whole array: use its values as they are, no copy.
            fields[name] = (
                block_values[whole[name][0]][:, whole[name][1]] if name in whole else np.empty((count, width))
            )
        if not self.solo:
            for name, group in (
                ("translation", compiled.translation),
                ("rotation", compiled.rotation),
                ("scale", compiled.scale),
            ):
                if group.channel_count:  # channels keyed alone come first in each array
                    values = group.evaluate(t, cursors[name] if sequential else None)
                    fields[name][:, : values[0].size] = values.reshape(count, -1)
            for dimension, (packed, columns) in compiled.free.items():
                values = packed.evaluate(t, cursors[f"free{dimension}"] if sequential else None)
                fields["scalars"][:, columns] = values.reshape(count, -1)
        for values, (_, _, runs) in zip(block_values, self._blocks, strict=True):
            for run in runs:
                if run.field not in whole:
                    fields[run.field][:, run.destination] = values[:, run.source]
        return Pose(
            fields["translation"].reshape(count, -1, 3),
            fields["rotation"].reshape(count, -1, 4),
            fields["scale"].reshape(count, -1, 3),
            fields["scalars"],
            layout,
        )

    def advance(self, dt: float) -> None:
        """Move every playhead forward by ``speed * dt`` seconds (dt may be negative)."""
        self.state.time += self.state.speed * float(as_float_array(dt, "dt"))

    def seek(self, time: object) -> None:
        """Set every instance's local time (a number or an (N,) array); offsets stay."""
        self.state.time = self._per_instance(time, "time").copy()

    def update(self, dt: float, mode: str = "sequential") -> Pose:
        """Advance by ``dt`` and sample every instance at its new playhead."""
        self.advance(dt)
        return self.sample(self.state.playhead, mode)
