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
from player.animation.validation import all_finite, checked_cursors, finite_rows, one_time, per_instance
from player.errors import InvalidArgumentError, TimeRangeError

MODES = ("sequential", "random")
#: The dtypes of the per-frame arrays: a plain array's ``dtype`` is this very object.
_FLOAT64, _INT64 = np.dtype(np.float64), np.dtype(np.int64)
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


def _place(block: KeyBlock, runs: tuple[Run, ...], widths: dict[str, int]) -> tuple[str, slice | None] | None:
    """Where a block writes its values in place: its pose array and columns (``None``: all of
    them); ``None`` when its output is not one column range of one pose array."""
    if len(runs) != 1 or runs[0].source != slice(0, block.width):
        return None
    run = runs[0]
    return run.field, None if run.destination == slice(0, widths[run.field]) else run.destination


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
        self._compiled = clip.compile() if isinstance(clip, Clip) else clip
        if not isinstance(self._compiled, CompiledClip):
            raise InvalidArgumentError("Sampler needs a Clip or a CompiledClip", field="clip")
        self.count = int(count)
        self._blocks = [
            (name, block, runs, _place(block, runs, self.compiled.widths))
            for name, block, runs in self.compiled.block_plan()
        ]
        # Reused every frame: what one key track's locate fills (the blocks of a track come one
        # after another), and the values of a block whose columns go to several places.
        self._scratch = KeyBlock.new_scratch(self.count)
        spread = [block.width for _, block, _, in_place in self._blocks if in_place is None]
        self._values = np.empty((self.count, max(spread, default=0)))
        #: The pose last sampled into (``sample(out=)``), its flattened views and its arrays.
        self._kept: tuple[Pose, dict[str, np.ndarray], tuple[np.ndarray, ...], bool] | None = None
        cursors = {name: block.new_cursors(self.count) for name, block, _, _ in self._blocks}
        cursors.update({name: group.new_cursors(self.count) for name, group, _ in self.compiled.solo_groups})
        #: Each cursor array's shape, checked before the compiled loops (which do not check bounds).
        self._cursor_shapes = {name: array.shape for name, array in cursors.items()}
        #: Per cursor name, the array last sampled with and its view (``_cursor_view``).
        self._cursor_views: dict[str, tuple[np.ndarray, np.ndarray, bool]] = {}
        solo = {name for name, _, _ in self.compiled.solo_groups}
        self._view_shapes = {
            name: shape if name in solo else (self.count,) for name, shape in self._cursor_shapes.items()
        }
        self._shape = (self.count,)
        self.state = PlaybackState(
            np.zeros(self.count),
            self._per_instance(speeds, "speeds").copy(),
            self._per_instance(offsets, "offsets").copy(),
            cursors,
        )

    @property
    def compiled(self) -> CompiledClip:
        """The compiled clip played (shared, read-only): the sampler's cursors and working
        arrays are made for it, so it cannot be swapped for another."""
        return self._compiled

    @property
    def scratch_nbytes(self) -> int:
        """Bytes of the per-frame working arrays the sampler reuses (besides ``state``)."""
        return self._scratch.nbytes + self._values.nbytes

    def _per_instance(self, values: object, field: str) -> np.ndarray:
        """A scalar or an (N,) array of finite numbers as a new (N,) float64 array."""
        return per_instance(values, self.count, field)

    def _times(self, times: object) -> np.ndarray:
        """``_per_instance`` of the times to sample: a plain float64 (N,) array (the per-frame
        case) is copied and checked for finiteness only, without ``per_instance``'s steps."""
        if type(times) is np.ndarray and times.dtype is _FLOAT64 and times.shape == self._shape:
            copied = times.copy()
            if finite_rows(copied):
                return copied
        return per_instance(times, self.count, "times")  # also words the error

    def sample(self, times: object, mode: str = "sequential", out: Pose | None = None) -> Pose:
        """Pose of every instance at its clip time (``times``: a number or an (N,) array).

        ``out``, a pose of this clip for as many instances (typically one this sampler returned
        before), is written over and returned instead of a new one (as ozz's sampling job fills
        the caller's buffers): a player that keeps one pose per frame saves allocating it. If
        sampling raises, ``out`` holds no valid pose.
        """
        self._check_mode(mode)
        t = self._times(times)  # a new array: it never aliases ``out``
        return self._sampled(t, mode, self._new_fields() if out is None else self._fields_of(out), out)

    def _sampled(self, times: np.ndarray, mode: str, fields: dict[str, np.ndarray], out: Pose | None) -> Pose:
        """``sample`` of checked times (N,) and mode into checked pose arrays ``fields``."""
        plain = out is None or self._kept[3]  # ``fields`` are new arrays, or ``out``'s checked
        try:
            self._sample(times, mode == "sequential", fields, plain)
        except TimeRangeError as failure:  # name the time
            raise failure.at(times[:, None]) from None
        if out is not None:
            return out
        count = self.count
        return Pose(
            fields["translation"].reshape(count, -1, 3),
            fields["rotation"].reshape(count, -1, 4),
            fields["scale"].reshape(count, -1, 3),
            fields["scalars"],
            self.compiled.layout,
        )

    @staticmethod
    def _check_mode(mode: object) -> None:
        """Refuse a sampling mode other than ``MODES``."""
        if mode not in MODES:
            raise InvalidArgumentError(
                f"unknown sampling mode {mode!r} (expected one of: {', '.join(MODES)})", field="mode"
            )

    def _new_fields(self) -> dict[str, np.ndarray]:
        """Fresh pose arrays, flattened: (N, width) per array."""
        return {name: np.empty((self.count, width)) for name, width in self.compiled.widths.items()}

    def _fields_of(self, pose: object) -> dict[str, np.ndarray]:
        """The arrays of a pose to sample into, flattened (views); refuses any other pose.

        The pose sampled into last is remembered with its views: a player passes the same one
        every frame, and then only the arrays' writable flags are checked again.
        """
        kept = self._kept
        if kept is not None and kept[0] is pose:
            translation, rotation, scale, scalars = kept[2]
            if (
                pose.translation is translation
                and pose.rotation is rotation
                and pose.scale is scale
                and pose.scalars is scalars
                and translation.flags.writeable
                and rotation.flags.writeable
                and scale.flags.writeable
                and scalars.flags.writeable
            ):
                return kept[1]
        if not isinstance(pose, Pose) or pose.layout is not self.compiled.layout:
            raise InvalidArgumentError("out must be a Pose of this sampler's clip", field="out")
        arrays = {"translation": pose.translation, "rotation": pose.rotation, "scale": pose.scale}
        arrays["scalars"] = pose.scalars
        named = list(arrays.items())
        for at, (name, array) in enumerate(named):
            if any(np.may_share_memory(array, other) for _, other in named[at + 1 :]):
                raise InvalidArgumentError(f"out.{name} overlaps another array of the pose", field="out")
        fields = {}
        for name, width in self.compiled.widths.items():
            array = arrays[name]
            if (
                array.dtype != np.float64
                or array.size != self.count * width
                or not array.flags.c_contiguous
                or not array.flags.writeable
            ):
                raise InvalidArgumentError(
                    f"out.{name} must be writable C-ordered float64 for {self.count} instances, got "
                    f"{array.dtype} {array.shape}",
                    field="out",
                )
            fields[name] = np.asarray(array).reshape(self.count, width)  # plain, as the loops take it
        # Misaligned arrays (a buffer's at an odd offset) take numba's dispatch (``direct_calls``).
        plain = all(array.flags.aligned for array in arrays.values())
        self._kept = (pose, fields, tuple(arrays.values()), plain)
        return fields

    def _sample(
        self, times: np.ndarray, sequential: bool, fields: dict[str, np.ndarray], plain: bool
    ) -> None:
        """``sample`` of checked times (N,) into the flattened pose arrays ``fields``.

        The compiled loops are called through their entry points (``direct_calls``) with the
        times (new), the scratch and the clip's arrays (the sampler's and the clip's own), the
        cursors' kept views where they are C-ordered and aligned, and ``fields`` where they are
        ``plain`` (new, or C-ordered and aligned); through numba's dispatch otherwise.
        """
        compiled, scratch = self.compiled, self._scratch
        track, local = None, None
        for name, block, runs, in_place in self._blocks:
            if name != track:  # blocks on one key track locate the instances once
                track = name
                if sequential:
                    view, direct = self._cursor_view(name)
                    status = block.locate_rows(times, view, scratch, direct)
                else:
                    status = block.locate_rows(times, None, scratch, True)
                local = scratch.local_times[status]
            if in_place is not None:
                array, columns = in_place
                target = fields[array] if columns is None else fields[array][:, columns]
                block.evaluate_rows(local, scratch.span_row, scratch.u_row, target)
                continue
            values = self._values[:, : block.width]
            block.evaluate_rows(local, scratch.span_row, scratch.u_row, values)
            for run in runs:
                fields[run.field][:, run.destination] = values[:, run.source]
        for name, group, target in compiled.solo_groups:  # every channel keyed alone, per array
            view, direct = self._cursor_view(name)
            group.sample(times, view, sequential, scratch, fields[target], plain and direct)

    def _cursor_view(self, name: str) -> tuple[np.ndarray, bool]:
        """``state.cursors[name]`` (checked by ``_cursors``) as the view the compiled loop updates
        ((N,) for a key track of blocks, the array's shape for channels keyed alone), and whether
        that view is a plain C-ordered, aligned ndarray (``direct_calls``).

        The view is kept with the array it was made of and reused while ``state.cursors`` holds
        that array (a reshape per key track was much of sequential access's extra cost at 1
        instance).
        """
        cursors = self._cursors(name)
        kept = self._cursor_views.get(name)
        if kept is not None and kept[0] is cursors:
            return kept[1], kept[2]
        # A plain ndarray view of the same memory: a subclass's reshape may keep another shape
        # (``np.matrix`` stays 2-D), which the entry points would read as their own (N,) type.
        shape = self._view_shapes[name]
        view = np.asarray(cursors).reshape(shape)
        flags = view.flags
        direct = type(view) is np.ndarray and view.shape == shape and flags.c_contiguous and flags.aligned
        self._cursor_views[name] = (cursors, view, direct)
        return view, direct

    def _cursors(self, name: str) -> np.ndarray:
        """``state.cursors[name]``, refused unless it is still a writable int64 array of the
        shape the sampler made (the compiled loops do not check bounds)."""
        cursors = self.state.cursors.get(name)
        if (  # the per-frame case, checked without building ``checked_cursors``' error arguments
            type(cursors) is np.ndarray
            and cursors.dtype is _INT64
            and cursors.shape == self._cursor_shapes[name]
            and cursors.flags.writeable
        ):
            return cursors
        return checked_cursors(cursors, self._cursor_shapes[name], f"state.cursors[{name!r}]")

    def advance(self, dt: float) -> None:
        """Move every playhead forward by ``speed * dt`` seconds (dt may be negative); a ``dt``
        that is not one finite number, or that would take a time past float64, changes nothing
        and raises ``InvalidArgumentError`` (field ``dt``)."""
        step = one_time(dt, "dt")
        time, speed, offset = (self._state_array(name) for name in ("time", "speed", "offset"))
        with np.errstate(over="ignore", invalid="ignore"):
            moved = time + speed * step
            playheads = offset + moved
        if not all_finite(playheads):
            raise InvalidArgumentError(f"dt {step!r} takes the playheads past float64", field="dt")
        self.state.time = moved

    def _state_array(self, name: str) -> np.ndarray:
        """``state.<name>`` (time, speed or offset) as N finite numbers, else
        ``InvalidArgumentError`` naming it: the fields are public, and a wrong shape, text or a
        NaN assigned there raised numpy's errors or was blamed on ``dt``."""
        value = getattr(self.state, name)
        plain = type(value) is np.ndarray and value.shape == (self.count,) and value.dtype == np.float64
        if plain and all_finite(value):  # the per-frame case
            return value
        try:
            return per_instance(value, self.count, f"state.{name}")
        except InvalidArgumentError as failure:
            raise InvalidArgumentError(str(failure), field=name) from None

    def seek(self, time: object) -> None:
        """Set every instance's local time (a number or an (N,) array); offsets stay.

        A seek is a jump: the cursors are cleared, so the next sequential sample searches
        (as random access does) rather than seeking outwards from spans now far away.
        """
        self.state.time = self._per_instance(time, "time").copy()
        for cursors in self.state.cursors.values():
            cursors.fill(NO_SPAN)

    def update(self, dt: float, mode: str = "sequential", out: Pose | None = None) -> Pose:
        """Advance by ``dt`` and sample every instance at its new playhead (into ``out``, as
        ``sample`` does). A bad ``mode`` or ``out`` is refused before the playheads move."""
        self._check_mode(mode)
        fields = self._new_fields() if out is None else self._fields_of(out)
        self.advance(dt)
        return self._sampled(self._times(self.state.playhead), mode, fields, out)
