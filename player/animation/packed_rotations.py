"""Many rotation channels packed into flat arrays and evaluated together (step/slerp/squad/cubic)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from player.animation.curve_data import padded_keys
from player.animation.extrapolation import add_rotation_extrapolation
from player.animation.packed_curves import PackedGroup, frozen
from player.animation.rotation_data import RotationData
from player.animation.rules import RotationInterpolation
from player.animation.span_search import SpanIndex
from player.maths import quaternion as quat


def _pad_rows(rows: np.ndarray, count: int, fill: np.ndarray) -> np.ndarray:
    """Per-span rows padded to one row per key (``count`` keys) by repeating the last row.

    A one-key channel has no span rows; it gets ``fill`` (a valid quaternion or zeros).
    """
    if len(rows) == 0:
        rows = fill[None]
    return np.concatenate([rows, np.repeat(rows[-1:], count - len(rows), axis=0)])


class PackedRotations(PackedGroup):
    """C rotation channels end to end; per channel its interpolation, per span its geometry."""

    def __init__(self, channels: Sequence[RotationData]) -> None:
        self.channel_count = len(channels)
        keys, spans_a, spans_b, cubics, inv_dts, times, counts = [], [], [], [], [], [], []
        for channel in channels:
            padded_times, padded_values, _, padded_inv_dt = padded_keys(
                channel.times, channel.keys, channel.cubic, channel.inv_dt
            )
            count = len(padded_times)
            times.append(padded_times)
            keys.append(padded_values)
            inv_dts.append(padded_inv_dt)
            cubics.append(_pad_rows(channel.cubic, count, np.zeros((4, 4))))
            spans_a.append(_pad_rows(channel.inner_a, count, channel.keys[0]))
            spans_b.append(_pad_rows(channel.inner_b, count, channel.keys[0]))
            counts.append(count)

        def concat(arrays, shape):
            return frozen(np.concatenate(arrays)) if arrays else np.zeros(shape)

        self.keys = concat(keys, (0, 4))
        # Squad control points and cubic coefficients only when some channel uses them.
        kinds = {c.interpolation for c in channels}
        squad = RotationInterpolation.SQUAD in kinds
        self.inner_a = concat(spans_a if squad else [], (0, 4))
        self.inner_b = concat(spans_b if squad else [], (0, 4))
        self.cubic = concat(cubics if RotationInterpolation.CUBIC in kinds else [], (0, 4, 4))
        self.inv_dt = concat(inv_dts, (0,))
        self.index = SpanIndex(concat(times, (0,)), np.array(counts, dtype=np.int64))

        def per_channel(name: str) -> np.ndarray:
            return np.array([getattr(c, name) for c in channels])

        self.interpolation = per_channel("interpolation").astype(np.int8)
        self.t_first = frozen(np.array([c.times[0] for c in channels]))
        self.t_last = frozen(np.array([c.times[-1] for c in channels]))
        self.pre = per_channel("pre").astype(np.int8)
        self.post = per_channel("post").astype(np.int8)
        self.velocity_pre = frozen(per_channel("velocity_pre").reshape(-1, 4))
        self.velocity_post = frozen(per_channel("velocity_post").reshape(-1, 4))
        self.cycle_delta = frozen(per_channel("cycle_delta").reshape(-1, 4))
        for array in (self.interpolation, self.pre, self.post):
            array.setflags(write=False)

    def evaluate(self, t: np.ndarray) -> np.ndarray:
        """Unit quaternions (N, C, 4) at clip times ``t`` (N, 1) or (N, C); exact on keys."""
        local, spans = self.locate(t)
        start, end = self.index.times[spans], self.index.times[spans + 1]
        u = (local.time - start) * self.inv_dt[spans]
        kind = np.broadcast_to(self.interpolation, spans.shape)
        out = self.keys[spans]
        turning = (kind == RotationInterpolation.SLERP) | (kind == RotationInterpolation.SQUAD)
        if turning.any():
            s, w = spans[turning], u[turning]
            out[turning] = quat.slerp(self.keys[s], self.keys[s + 1], w, shortest=False)
        squad = kind == RotationInterpolation.SQUAD
        if squad.any():
            s, w = spans[squad], u[squad]
            inner = quat.slerp(self.inner_a[s], self.inner_b[s], w, shortest=False)
            out[squad] = quat.slerp(out[squad], inner, 2.0 * w * (1.0 - w), shortest=False)
        cubic = kind == RotationInterpolation.CUBIC
        if cubic.any():
            c, w = self.cubic[spans[cubic]], u[cubic][:, None]
            out[cubic] = c[:, 3] + w * (c[:, 2] + w * (c[:, 1] + w * c[:, 0]))
        lengths = np.linalg.norm(out, axis=-1, keepdims=True)
        degenerate = lengths[..., 0] == 0.0  # a cubic passing through zero has no rotation: hold
        if degenerate.any():
            out[degenerate], lengths[degenerate] = self.keys[spans[degenerate]], 1.0
        out /= lengths
        # On a key, the stored unit key itself (bit for bit), not a renormalized copy.
        out = np.where((local.time == start)[..., None], self.keys[spans], out)
        out = np.where((local.time == end)[..., None], self.keys[spans + 1], out)
        add_rotation_extrapolation(out, local, self.cycle_delta, self.velocity_pre, self.velocity_post)
        return out
