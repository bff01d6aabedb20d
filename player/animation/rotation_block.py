"""Rotation channels sharing one key track and one interpolation, evaluated together.

Per span the block stores the arc from key to key, so slerp at run time is a sine, a cosine
and a weighted sum, with no arccos per instance. Squad adds the same for its inner control
points; only its final blend needs a run-time angle.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from player.animation.block_kernels import arc_slerp, as_quaternions, flat
from player.animation.extrapolation import LocalTime, add_rotation_extrapolation
from player.animation.key_block import KeyBlock, check_spans, output_rows
from player.animation.packed_curves import frozen
from player.animation.rotation_data import RotationData
from player.animation.rules import RotationInterpolation
from player.errors import InvalidArgumentError
from player.maths import quaternion as quat
from player.maths.numbers import real_array

STEP, SLERP, SQUAD, CUBIC = (int(kind) for kind in RotationInterpolation)


class Arcs:
    """Per span of m channels: its start key, the unit quaternion at right angles to it
    towards the end key (the arc's second axis), and the arc's 4D angle.

    With them slerp is ``q0·cos(uθ) + q⊥·sin(uθ)``: no arccos and no division per instance,
    and exactly q0 at u = 0 (Shoemake 1985's slerp).
    """

    def __init__(self, start: np.ndarray, end: np.ndarray) -> None:
        cosine = np.sum(start * end, axis=-1)
        across = end - cosine[..., None] * start  # Gram-Schmidt: the part of end at right angles
        sine = np.linalg.norm(across, axis=-1)
        axis = np.divide(across, sine[..., None], out=np.zeros_like(across), where=sine[..., None] > 0.0)
        self.frames = frozen(np.stack([start, axis], axis=-2))  # (K, m, 2, 4)
        self.half_angle = frozen(np.arctan2(sine, cosine) / 2.0)

    def slerp(self, span: np.ndarray, u: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Slerp (N, m, 4) along each instance's span at ``u`` (N, 1), into ``out`` (N, 4m) if given.

        cos(uθ) and sin(uθ) come from one sine of the half angle h = sin(uθ/2), which is at
        most sin(π/4) on hemisphere-aligned keys: cos = 1 - 2h², sin = 2h·sqrt(1 - h²), both
        well conditioned there, and exactly 1 and 0 at u = 0.
        """
        span, u = np.asarray(span), flat(real_array(u, "u", copy=False))
        if span.ndim != 1:
            raise InvalidArgumentError(f"span must have shape (N,), got {span.shape}", field="span")
        # The compiled loop checks no bounds and writes through pointers: check it all here.
        span = flat(span)
        check_spans(span, len(self.half_angle), "span")
        if u.shape != span.shape:
            raise InvalidArgumentError(f"u must hold one value per span, got {u.shape}", field="u")
        return self.rows(span, u, output_rows(out, len(span), 4 * self.half_angle.shape[1]))

    def rows(self, span: np.ndarray, u: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """``slerp`` of spans and ``u`` (N,) the caller made fit (the per-frame path), unchecked."""
        rows = np.empty((len(span), 4 * self.half_angle.shape[1])) if out is None else out
        arc_slerp(span, u, self.frames, self.half_angle, rows)
        return as_quaternions(rows)

    @property
    def nbytes(self) -> int:
        """Bytes of the stored arrays."""
        return self.frames.nbytes + self.half_angle.nbytes


class RotationBlock(KeyBlock):
    """Rotation channels with identical key times, extrapolation modes and interpolation."""

    def __init__(self, channels: Sequence[RotationData]) -> None:
        first = channels[0]
        super().__init__(first.times, first.pre, first.post)
        self.channel_count = len(channels)
        self.interpolation = RotationInterpolation(first.interpolation)
        self._kind = int(self.interpolation)
        keys = np.stack([c.keys for c in channels], axis=1)  # (K, m, 4)
        self.keys = frozen(keys)
        following = np.concatenate([keys[1:], keys[-1:]])  # the padding span ends on its own key
        self.arcs = Arcs(keys, following)
        if self.interpolation == RotationInterpolation.SQUAD:
            last = keys[-1:]
            inner_a = np.concatenate([np.stack([c.inner_a for c in channels], axis=1), last])
            inner_b = np.concatenate([np.stack([c.inner_b for c in channels], axis=1), last])
            self.inner_arcs = Arcs(inner_a, inner_b)
        if self.interpolation == RotationInterpolation.CUBIC:
            cubic = np.zeros((self.key_count, 4, self.channel_count, 4))
            cubic[:-1] = np.stack([c.cubic for c in channels], axis=2)
            cubic[-1, 3] = keys[-1]
            self.cubic = frozen(cubic)
        self.velocity_pre = frozen(np.stack([c.velocity_pre for c in channels]))
        self.velocity_post = frozen(np.stack([c.velocity_post for c in channels]))
        self.cycle_delta = frozen(np.stack([c.cycle_delta for c in channels]))

    @property
    def width(self) -> int:
        """Number of value columns: four per member."""
        return 4 * self.channel_count

    def _shaped(self, values: np.ndarray) -> np.ndarray:
        """Rows (N, 4m) as the quaternions (N, m, 4) they hold (a view)."""
        return as_quaternions(values)

    def evaluate_rows(self, local: LocalTime, spans: np.ndarray, u: np.ndarray, out: np.ndarray) -> None:
        """Unit quaternions of every member at located times into rows ``out`` (N, 4m); exact on keys."""
        kind = self._kind
        if kind == SLERP:  # the per-frame case: no quaternion views unless extras need them
            arc_slerp(spans, u, self.arcs.frames, self.arcs.half_angle, out)
            if local.extras:
                q = as_quaternions(out)
                add_rotation_extrapolation(q, local, self.cycle_delta, self.velocity_pre, self.velocity_post)
            return
        q = as_quaternions(out)
        w = u[:, None]
        if kind == STEP:
            q[...] = self.keys[spans]
        elif kind == SQUAD:
            outer = self.arcs.rows(spans, u)
            inner = self.inner_arcs.rows(spans, u)
            blend = np.broadcast_to(2.0 * w * (1.0 - w), outer.shape[:-1])
            turned = quat.slerp(outer, inner, blend, shortest=False)
            q[...] = np.where((w == 0.0)[..., None], self.keys[spans], turned)
        else:
            c = self.cubic[spans]  # (N, 4, m, 4)
            w = w[..., None]
            cubic = c[:, 3] + w * (c[:, 2] + w * (c[:, 1] + w * c[:, 0]))
            lengths = np.linalg.norm(cubic, axis=-1, keepdims=True)
            held = lengths == 0.0  # a cubic passing through zero has no rotation: hold the key
            cubic = np.where(held, self.keys[spans], cubic) / np.where(held, 1.0, lengths)
            q[...] = np.where((w == 0.0), self.keys[spans], cubic)
        add_rotation_extrapolation(q, local, self.cycle_delta, self.velocity_pre, self.velocity_post)
