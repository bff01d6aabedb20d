"""Channels keyed at their own times, sampled together: one compiled call per pose array.

Each channel keyed alone is its own key track, a one-channel ``CurveBlock`` or
``RotationBlock``. Calling each of them from Python would cost a call per channel per frame;
here their arrays are laid end to end, and one compiled loop over the channels locates every
instance on each channel's keys and evaluates it straight into that channel's pose columns,
with the very loops the blocks run (``block_kernels.locate``, ``curve_values``,
``arc_slerp``). Channels whose keys start and end at the same times, with the same
extrapolation modes, map the clip times into that range once for all of them; only their span
searches and values are their own. Squad and cubic rotations keyed alone stay blocks of their
own.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from player.animation.block_kernels import (
    EXTRAS,
    NO_EXTRAS,
    NO_SPAN,
    refuse_too_far,
    solo_curves,
    solo_rotations,
)
from player.animation.curve_block import CurveBlock
from player.animation.direct_calls import Direct
from player.animation.extrapolation import LocalTime, add_rotation_extrapolation
from player.animation.key_block import LocateScratch
from player.animation.rotation_block import STEP, RotationBlock

_DIRECT_CURVES, _DIRECT_ROTATIONS = Direct(solo_curves), Direct(solo_rotations)


def _starts(sizes: Sequence[int]) -> np.ndarray:
    """Offsets of consecutive pieces of ``sizes`` (one more than pieces: the end), read-only."""
    starts = np.concatenate([[0], np.cumsum(np.asarray(sizes, dtype=np.int64))]).astype(np.int64)
    starts.setflags(write=False)
    return starts


def _flat(arrays: Sequence[np.ndarray], dtype: type = np.float64) -> np.ndarray:
    """Arrays raveled and laid end to end, read-only."""
    flat = np.concatenate([np.ravel(a) for a in arrays]) if arrays else np.zeros(0)
    flat = np.ascontiguousarray(flat, dtype=dtype)
    flat.setflags(write=False)
    return flat


def _range_of(block: CurveBlock | RotationBlock) -> tuple[str, str, int, int]:
    """What the mapping of clip times into a block's keys depends on: its first and last key
    times (as their exact bits: -0.0 is not 0.0 here) and its extrapolation modes."""
    return block.t_first.hex(), block.t_last.hex(), block.pre, block.post


class SoloTracks:
    """What channels keyed alone share: their key tracks end to end, one cursor row each."""

    def __init__(self, blocks: Sequence[CurveBlock | RotationBlock], columns: Sequence[int]) -> None:
        # Channels of one key range and extrapolation modes come one after another, so that the
        # compiled loop maps the instances' times once for all of them (a glTF animation's
        # channels mostly start and end together): ``same_range``.
        ranges = [_range_of(block) for block in blocks]
        order = sorted(range(len(blocks)), key=ranges.__getitem__)
        self.blocks = tuple(blocks[c] for c in order)
        self.channel_count = len(self.blocks)
        self.columns = _flat([np.asarray([columns[c] for c in order], dtype=np.int64)], np.int64)
        sorted_ranges = [ranges[c] for c in order]
        same = [c > 0 and sorted_ranges[c] == sorted_ranges[c - 1] for c in range(len(order))]
        self.same_range = _flat([np.array(same, dtype=np.bool_)], np.bool_)
        self.t_first = _flat([b.t_first for b in self.blocks])
        self.t_last = _flat([b.t_last for b in self.blocks])
        self.pre = _flat([b.pre for b in self.blocks], np.int64)
        self.post = _flat([b.post for b in self.blocks], np.int64)
        self.key_start = _starts([b.key_count for b in self.blocks])
        self.times = _flat([b.times for b in self.blocks])
        self.bounds = _flat([b.bounds for b in self.blocks])
        self.inv_dt = _flat([b.inv_dt for b in self.blocks])
        #: The laid-out key tracks as the kernels take them (``block_kernels._locate_channel``).
        self.tracks = (
            self.t_first,
            self.t_last,
            self.pre,
            self.post,
            self.key_start,
            self.times,
            self.bounds,
            self.inv_dt,
            self.same_range,
        )

    def new_cursors(self, count: int) -> np.ndarray:
        """Cursors (C, count): no span used yet on any channel (``NO_SPAN``)."""
        return np.full((self.channel_count, count), NO_SPAN, dtype=np.int64)

    @property
    def nbytes(self) -> int:
        """Bytes of the packed arrays."""
        return sum(value.nbytes for value in vars(self).values() if isinstance(value, np.ndarray))


class SoloCurves(SoloTracks):
    """Vector channels keyed alone, each filling ``width`` columns of one pose array."""

    def __init__(self, blocks: Sequence[CurveBlock], columns: Sequence[int]) -> None:
        super().__init__(blocks, columns)
        self.widths = _flat([np.array([b.width for b in self.blocks], dtype=np.int64)], np.int64)
        self.coefficient_start = _starts([b.coefficients.size for b in self.blocks])
        self.coefficients = _flat([b.coefficients for b in self.blocks])
        fixed = [b for b in self.blocks if b.key_values is not None]
        value_sizes = [b.key_values.size if b.key_values is not None else 0 for b in self.blocks]
        self.value_start = _flat(
            [np.where([b.key_values is not None for b in self.blocks], _starts(value_sizes)[:-1], -1)],
            np.int64,
        )
        self.key_values = _flat([b.key_values for b in fixed])
        self.cycle_delta = _flat([b.cycle_delta for b in self.blocks])
        self.slope_pre = _flat([b.slope_pre for b in self.blocks])
        self.slope_post = _flat([b.slope_post for b in self.blocks])
        self._curves = (
            self.coefficient_start,
            self.coefficients,
            self.widths,
            self.columns,
            self.value_start,
            self.key_values,
            self.cycle_delta,
            self.slope_pre,
            self.slope_post,
        )

    def sample(
        self,
        t: np.ndarray,
        cursors: np.ndarray,
        sequential: bool,
        scratch: LocateScratch,
        out: np.ndarray,
        direct: bool = False,
    ) -> None:
        """Every channel at clip times ``t`` (N,), into its columns of ``out`` (N, ·); with
        ``direct`` (every array plain: ``direct_calls``) without numba's dispatch."""
        status = (_DIRECT_CURVES if direct else solo_curves)(
            t, self.tracks, cursors, sequential, scratch.kernel_arrays, self._curves, out
        )
        if status != NO_EXTRAS:
            refuse_too_far(status)


class SoloRotations(SoloTracks):
    """Step and slerp rotation channels keyed alone, each filling 4 columns of the rotations."""

    def __init__(self, blocks: Sequence[RotationBlock], columns: Sequence[int]) -> None:
        super().__init__(blocks, columns)
        self.step = np.array([b.interpolation == STEP for b in self.blocks], dtype=np.bool_)
        self.keys = _flat([b.keys for b in self.blocks]).reshape(-1, 4)
        self.frames = _flat([b.arcs.frames for b in self.blocks]).reshape(-1, 1, 2, 4)
        self.half_angle = _flat([b.arcs.half_angle for b in self.blocks]).reshape(-1, 1)
        self._rotations = (self.step, self.keys, self.frames, self.half_angle, self.columns)
        self._extras = np.zeros(self.channel_count, dtype=np.int64)  # each channel's locate status

    def sample(
        self,
        t: np.ndarray,
        cursors: np.ndarray,
        sequential: bool,
        scratch: LocateScratch,
        out: np.ndarray,
        direct: bool = False,
    ) -> None:
        """Every channel at clip times ``t`` (N,), into its 4 columns of ``out`` (N, ·); with
        ``direct`` (every array plain: ``direct_calls``) without numba's dispatch.

        The few channels whose instances need cycles or an overshoot applied get it afterwards,
        as their block would (located again, with no cursors: the same spans).
        """
        extras = self._extras
        highest = (_DIRECT_ROTATIONS if direct else solo_rotations)(
            t,
            self.tracks,
            cursors,
            sequential,
            scratch.kernel_arrays,
            self._rotations,
            extras,
            scratch.slerp_work,
            out,
        )
        if highest != NO_EXTRAS:
            refuse_too_far(highest)
        if highest != EXTRAS:  # the per-frame case: no cycles or overshoots (two numpy calls saved)
            return
        for c in np.flatnonzero(extras == EXTRAS):
            block, column = self.blocks[c], int(self.columns[c])
            local: LocalTime = block.locate(t[:, None], None)[0]
            q = out[:, column : column + 4].reshape(len(t), 1, 4)
            add_rotation_extrapolation(q, local, block.cycle_delta, block.velocity_pre, block.velocity_post)
