"""Sampling a compiled clip for many instances at once, each with its own playback state.

The clip data is shared (``sampler.compiled``); per instance there is only a time, a speed,
a start offset and one cursor per key track (seed: "Acceso secuencial", twenty characters),
plus working arrays the sampler reuses from frame to frame.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from player.animation.block_kernels import NO_SPAN
from player.animation.clip import Clip
from player.animation.compiled_clip import CompiledClip, Run
from player.animation.key_block import KeyBlock
from player.animation.pose import Pose
from player.animation.validation import all_finite, as_float_array, per_instance
from player.errors import InvalidArgumentError, TimeRangeError

MODES = ("sequential", "random")
#: Most instances one sampler plays (its state and working arrays take ~75 bytes each).
MAX_INSTANCES = 100_000_000


@dataclass
class PlaybackState:
    """Per-instance playback state: the playhead is ``offset + time``; ``time`` grows by ``speed``.

    ``cursors`` holds, per key track, the span each instance used last (``NO_SPAN`` before the
    first sample and after a seek): (N, 1) per block of channels that share their key times
    (``track<i>``), (C, N) for the C channels keyed alone that fill one pose array
    (``alone_<array>``), (N, 1) for a squad or cubic rotation keyed alone (``solo<i>``).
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


def _fills_in_place(block: KeyBlock, runs: tuple[Run, ...]) -> bool:
    """True when a block's whole output is one column range of one pose array."""
    return len(runs) == 1 and runs[0].source == slice(0, block.width)


class Sampler:
    """Evaluates every channel of one clip for ``count`` instances per call, vectorized.

    ``sample(times)`` takes each instance's clip time; ``update(dt)`` advances the playheads
    by ``speed * dt`` and samples there. ``mode="sequential"`` starts from the cursors (the
    span used last, then the next two, then a search outwards from there), ``"random"``
    binary-searches; both give bit-identical poses.
    """

    def __init__(
        self, clip: Clip | CompiledClip, count: int, *, offsets: object = 0.0, speeds: object = 1.0
    ) -> None:
        if (
            isinstance(count, bool)
            or not isinstance(count, int | np.integer)
            or not 1 <= count <= MAX_INSTANCES
        ):
            raise InvalidArgumentError(
                f"instance count must be a whole number 1..{MAX_INSTANCES}, got {count!r}", field="count"
            )
        self.compiled = clip.compile() if isinstance(clip, Clip) else clip
        if not isinstance(self.compiled, CompiledClip):
            raise InvalidArgumentError("Sampler needs a Clip or a CompiledClip", field="clip")
        self.count = int(count)
        self._blocks = [
            (name, block, runs, _fills_in_place(block, runs))
            for name, block, runs in self.compiled.block_plan()
        ]
        # Reused every frame: what one key track's locate fills (the blocks of a track come one
        # after another), and the values of a block whose columns go to several places.
        self._scratch = KeyBlock.new_scratch(self.count)
        spread = [block.width for _, block, _, in_place in self._blocks if not in_place]
        self._values = np.empty((self.count, max(spread, default=0)))
        cursors = {name: block.new_cursors(self.count) for name, block, _, _ in self._blocks}
        cursors.update({name: group.new_cursors(self.count) for name, group, _ in self.compiled.solo_groups})
        self.state = PlaybackState(
            np.zeros(self.count),
            self._per_instance(speeds, "speeds").copy(),
            self._per_instance(offsets, "offsets").copy(),
            cursors,
        )

    @property
    def scratch_nbytes(self) -> int:
        """Bytes of the per-frame working arrays the sampler reuses (besides ``state``)."""
        return self._scratch.nbytes + self._values.nbytes

    def _per_instance(self, values: object, field: str) -> np.ndarray:
        """A scalar or an (N,) array of finite numbers as an (N,) float64 array."""
        return per_instance(values, self.count, field)

    def sample(self, times: object, mode: str = "sequential") -> Pose:
        """Pose of every instance at its clip time (``times``: a number or an (N,) array)."""
        if mode not in MODES:
            raise InvalidArgumentError(
                f"unknown sampling mode {mode!r} (expected one of: {', '.join(MODES)})", field="mode"
            )
        t = self._per_instance(times, "times")[:, None]
        try:
            return self._sample(t, mode == "sequential")
        except TimeRangeError as failure:  # name the time
            raise failure.at(t) from None

    def _sample(self, t: np.ndarray, sequential: bool) -> Pose:
        """``sample`` of checked times (N, 1)."""
        compiled, cursors, count = self.compiled, self.state.cursors, self.count
        fields = {name: np.empty((count, width)) for name, width in compiled.widths.items()}
        track, located = None, None
        for name, block, runs, in_place in self._blocks:
            if name != track:  # blocks on one key track locate the instances once
                track = name
                located = block.locate(t, cursors[name] if sequential else None, self._scratch)
            if in_place:
                block.evaluate_at(*located, out=fields[runs[0].field][:, runs[0].destination])
                continue
            values = block.evaluate_at(*located, out=self._values[:, : block.width])
            for run in runs:
                fields[run.field][:, run.destination] = values[:, run.source]
        for name, group, target in compiled.solo_groups:  # every channel keyed alone, per array
            group.sample(t[:, 0], cursors[name], sequential, self._scratch, fields[target])
        return Pose(
            fields["translation"].reshape(count, -1, 3),
            fields["rotation"].reshape(count, -1, 4),
            fields["scale"].reshape(count, -1, 3),
            fields["scalars"],
            compiled.layout,
        )

    def advance(self, dt: float) -> None:
        """Move every playhead forward by ``speed * dt`` seconds (dt may be negative); a ``dt``
        that is not one finite number, or that would take a time past float64, changes nothing
        and raises ``InvalidArgumentError`` (field ``dt``)."""
        step = as_float_array(dt, "dt")
        if step.ndim != 0:
            raise InvalidArgumentError(
                f"dt must be one number of seconds, got shape {step.shape}", field="dt"
            )
        with np.errstate(over="ignore", invalid="ignore"):
            moved = self.state.time + self.state.speed * float(step)
            playheads = self.state.offset + moved
        if not all_finite(playheads):
            raise InvalidArgumentError(f"dt {float(step)!r} takes the playheads past float64", field="dt")
        self.state.time = moved

    def seek(self, time: object) -> None:
        """Set every instance's local time (a number or an (N,) array); offsets stay.

        A seek is a jump: the cursors are cleared, so the next sequential sample searches
        (as random access does) rather than seeking outwards from spans now far away.
        """
        self.state.time = self._per_instance(time, "time").copy()
        for cursors in self.state.cursors.values():
            cursors.fill(NO_SPAN)

    def update(self, dt: float, mode: str = "sequential") -> Pose:
        """Advance by ``dt`` and sample every instance at its new playhead."""
        self.advance(dt)
        return self.sample(self.state.playhead, mode)
