"""Packing channels into lanes: the storage-buffer layout of a clip's keys for ``animate.comp``.

The shader evaluates 4-wide lanes, so each channel becomes one lane (rotations) or ceil(D / 4)
lanes (vectors): a header row (``CHANNEL_DTYPE``), its key times, its key data (values, then
per span the coefficients, the arcs of ``rotation_block.Arcs`` or cubic terms) and a
span-search bucket grid, all built from the immutable ``CurveData``/``RotationData`` the CPU
sampler packs. ``pack_lanes`` lays the
lanes end to end and ``node_table`` writes the skeleton's nodes with the lanes driving them.
Pure numpy: nothing here touches OpenGL.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from player.animation.clip import ROTATION, SCALE, TRANSLATION, Track
from player.animation.curve_data import CurveData
from player.animation.extrapolation import MAX_CYCLES, MAX_TURN
from player.animation.rotation_block import Arcs
from player.animation.rotation_data import RotationData
from player.animation.rules import Extrapolation, RotationInterpolation
from player.animation.skeleton import Skeleton
from player.animation.validation import FLOAT32_MAX
from player.maths import quaternion as quat
from player.maths.transforms import to_gl

#: vec4 slots per key in the key data buffer (must match animate_common.glsl).
KEY_STRIDE = 5
VECTOR_KIND = 0
#: Span-search buckets per span of a channel (an even grid over its key range).
BUCKETS_PER_SPAN = 2
#: Buckets either side of its own whose spans a bucket's search range also covers (the shader's
#: float32 bucket index of a time can differ from the exact one by this much).
BUCKET_MARGIN = 2

CHANNEL_DTYPE = np.dtype(
    [
        ("info", "<i4", 4),
        ("modes", "<i4", 4),
        ("range", "<f4", 4),
        ("ends", "<f8", 2),  # t_first, t_last in float64 (clip times are mapped in double)
        ("slope_pre", "<f4", 4),
        ("slope_post", "<f4", 4),
        ("delta", "<f4", 4),
        ("track", "<i4", 4),  # x: shares the previous lane's key track; y: keys need a fix-up; z: halvings
        # Rotation lanes: delta and the velocities in float64 (angles turned in double precision).
        ("delta64", "<f8", 4),
        ("slope_pre64", "<f8", 4),
        ("slope_post64", "<f8", 4),
    ]
)
#: A packed key time (the shader's ``KeyTime``, std430: 16 bytes): the time itself in float64
#: (the span search and u) and 1/dt of the span it starts.
KEY_TIME_DTYPE = np.dtype([("time", "<f8"), ("inv_dt", "<f4"), ("padding", "<f4")])
NODE_DTYPE = np.dtype(
    [
        ("links", "<i4", 4),
        ("flags", "<i4", 4),
        ("translation", "<f4", 4),
        ("rotation", "<f4", 4),
        ("scale", "<f4", 4),
        ("local_rest", "<f4", 16),
    ]
)


def _padded(vectors: np.ndarray, width: int) -> np.ndarray:
    """Rows (..., D) padded with zeros (or cut) to ``width`` components."""
    out = np.zeros((*vectors.shape[:-1], width))
    take = min(width, vectors.shape[-1])
    out[..., :take] = vectors[..., :take]
    return out


@dataclass(frozen=True)
class _Lane:
    """One packed channel lane: header row, key times (K, 3), key data (K, KEY_STRIDE, 4), buckets."""

    header: np.ndarray
    key_times: np.ndarray
    key_data: np.ndarray
    buckets: np.ndarray


def span_buckets(times: np.ndarray) -> tuple[np.ndarray, float, int]:
    """Per bucket of an even grid over the keys the first and last span a time in it can lie
    in, (B, 2); buckets per second; and the halvings that find a span within any bucket.

    The shader takes a time's bucket (from the float32 time since the first key) and
    binary-searches that bucket's spans by float64 comparisons, the same number of halvings for
    every instance (``find_span``), so a search is bounded however unevenly the keys lie and
    instances of one channel never diverge. The bounds are the spans, in float64, of the times
    ``BUCKET_MARGIN`` buckets either side of the bucket (the float32 index may be off by one or
    two), widened by one span each way (the shader compares absolute times, the grid times
    since the first key: they may round apart on a key).
    """
    relative = times - times[0]
    last = len(times) - 1  # the last key's padding span
    count = max(BUCKETS_PER_SPAN * last, 1)
    rate = count / (times[-1] - times[0]) if last else 0.0
    if last < 2:
        table = np.array([[0, last]], dtype=np.int64)
    else:
        edges = np.arange(count + 1) / rate  # bucket b's times start at edges[b]
        before = np.clip(np.arange(count) - BUCKET_MARGIN, 0, count)
        after = np.clip(np.arange(count) + 1 + BUCKET_MARGIN, 0, count)
        low = np.searchsorted(relative, edges[before], side="right") - 2
        high = np.searchsorted(relative, edges[after], side="right")
        high[after == count] = last  # past the grid: up to the last key (the shader clamps the bucket)
        table = np.stack([np.clip(low, 0, last), np.clip(high, 0, last)], axis=1)
    halvings = int(np.max(table[:, 1] - table[:, 0])).bit_length()  # ceil(log2(spans in a bucket))
    return table, rate, halvings


def _key_times(times: np.ndarray, inv_dt: np.ndarray) -> np.ndarray:
    """(time since the channel's first key, 1/dt of the span starting there, the time itself)
    per key; 1/dt 0 for the last key. The shader searches and forms ``u`` with the time itself
    in float64, as the CPU does (``pack_lanes`` packs those two columns); the relative time is
    what the bucket grid and the float32 checks (``float32_overflow``) use."""
    return np.stack([times - times[0], np.append(inv_dt, 0.0)[: len(times)], times], axis=1)


def _header(
    kind: int, data: CurveData | RotationData, buckets: np.ndarray, rate: float, halvings: int
) -> np.ndarray:
    """A channel header row (CHANNEL_DTYPE) without key or bucket offsets, nor end extras."""
    header = np.zeros((), dtype=CHANNEL_DTYPE)
    header["info"] = (kind, 0, len(data.times), 0)
    header["modes"] = (data.pre, data.post, 0, len(buckets))
    header["track"][2] = halvings
    first, last = float(data.times[0]), float(data.times[-1])
    header["range"] = (0.0, last - first, last - first, rate)  # relative to the first key, as the key times
    header["ends"] = (first, last)
    return header


def vector_lanes(data: CurveData) -> list[_Lane]:
    """A vector channel as ceil(D / 4) lanes of 4 components: keys, then per span A, B, C, D."""
    lanes = []
    spans = len(data.times) - 1
    buckets, rate, halvings = span_buckets(data.times)
    for start in range(0, data.dimension, 4):
        part = slice(start, start + 4)
        header = _header(VECTOR_KIND, data, buckets, rate, halvings)
        header["slope_pre"] = _padded(np.asarray(data.slope_pre)[part], 4)
        header["slope_post"] = _padded(np.asarray(data.slope_post)[part], 4)
        header["delta"] = _padded(data.cycle_delta[part], 4)
        block = np.zeros((len(data.times), KEY_STRIDE, 4))
        block[:, 0] = _padded(data.values[:, part], 4)
        if spans:
            block[:spans, 1:5] = _padded(data.coefficients[:spans, :, part], 4)
        block[spans, 4] = block[spans, 0]  # the last key's padding span: constant, so exact there
        # On a key u = 0 gives D, the key itself, unless a rule (step_next) starts the span elsewhere.
        header["track"][1] = int(not np.array_equal(block[:, 4], block[:, 0]))
        lanes.append(_Lane(header, _key_times(data.times, data.inv_dt), block, buckets))
    return lanes


def rotation_lane(data: RotationData) -> _Lane:
    """A rotation channel as one lane: keys, then per span its arcs (slerp, squad) or cubic.

    The last key starts a padding span that holds it (zero arcs, a constant cubic), as a
    vector lane's does, so a time on the last key evaluates to it exactly without a test.

    A slerp span holds the perpendicular of the key towards the next one scaled by the half
    angle, and for squad the inner arc's start and scaled perpendicular: the arcs of
    ``rotation_block.Arcs``, the form the CPU sampler evaluates, one vec4 fewer to load each.
    """
    kind = int(data.interpolation)
    buckets, rate, halvings = span_buckets(data.times)
    header = _header(kind + 1, data, buckets, rate, halvings)
    header["slope_pre"] = header["slope_pre64"] = data.velocity_pre
    header["slope_post"] = header["slope_post64"] = data.velocity_post
    header["delta"] = header["delta64"] = _padded(quat.log(data.cycle_delta)[:3], 4)
    keys = np.asarray(data.keys, dtype=np.float64)
    spans = len(keys) - 1
    block = np.zeros((len(keys), KEY_STRIDE, 4))
    block[:, 0] = keys
    if spans and kind in (RotationInterpolation.SLERP, RotationInterpolation.SQUAD):
        block[:spans, 1] = _scaled_arcs(Arcs(keys[:-1], keys[1:]))
    if spans and kind == RotationInterpolation.SQUAD:
        inner = Arcs(np.asarray(data.inner_a), np.asarray(data.inner_b))
        block[:spans, 2] = inner.frames[:, 0]
        block[:spans, 3] = _scaled_arcs(inner)
    if kind == RotationInterpolation.SQUAD:
        block[spans, 2] = keys[-1]  # the padding span's inner arc: the last key, zero angle
    if spans and kind == RotationInterpolation.CUBIC:
        block[:spans, 1:5] = data.cubic
    if kind == RotationInterpolation.CUBIC:
        block[spans, 4] = keys[-1]  # the padding span's cubic: constant
    return _Lane(header, _key_times(data.times, data.inv_dt), block, buckets)


def _scaled_arcs(arcs: Arcs) -> np.ndarray:
    """Each arc's unit perpendicular times its half angle (K, 4): the shader's ``arc_slerp`` input."""
    return arcs.frames[:, 1] * arcs.half_angle[:, None]


def unused_zeroed(lane: _Lane) -> _Lane:
    """``lane`` with the float32 end extras its modes never read set to 0: a slope without
    ``linear`` on its side, the per-cycle change without ``cycle_offset``. (They can overflow
    float32 where the values do not, and the generated pass writes every header as constants.)"""
    header = lane.header.copy()
    pre, post = (int(m) for m in header["modes"][:2])
    if pre != Extrapolation.LINEAR:
        header["slope_pre"] = 0.0
    if post != Extrapolation.LINEAR:
        header["slope_post"] = 0.0
    if Extrapolation.CYCLE_OFFSET not in (pre, post):
        header["delta"] = 0.0
    return replace(lane, header=header)


def float32_overflow(lane: _Lane) -> str | None:
    """What of ``lane`` the shader reads in float32 overflows there, in words, or None: its key
    times, its key spacing (1/dt of a span, the bucket rate), or its key values and the end
    extras its modes use (see ``unused_zeroed``)."""

    def finite(*parts: np.ndarray) -> bool:
        with np.errstate(over="ignore"):
            return all(bool(np.isfinite(np.asarray(part, dtype=np.float32)).all()) for part in parts)

    if not finite(lane.key_times[:, 0], lane.header["range"][:3]):
        return "keys spread over more time than float32 holds (±3.4e38 s)"
    if not finite(lane.key_times[:, 1], lane.header["range"][3]):
        return "keys closer together than float32 resolves (1/dt of a span beyond ±3.4e38)"
    if not finite(lane.key_data, *(lane.header[name] for name in ("slope_pre", "slope_post", "delta"))):
        return "keys or extrapolation beyond float32's range (±3.4e38)"
    return None


def track_lanes(track: Track) -> list[_Lane]:
    """The lanes of one track (one for rotations and 3-vectors)."""
    data = track.channel.data
    with np.errstate(over="ignore"):  # float32 header fields: ``float32_overflow`` says if they overflowed
        lanes = [rotation_lane(data)] if track.path == ROTATION else vector_lanes(data)
    return [unused_zeroed(lane) for lane in lanes]


def pack_lanes(lanes: Sequence[_Lane]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Headers (C,), key times (K + 1,) of ``KEY_TIME_DTYPE``, key data ((K + 1) * KEY_STRIDE, 4)
    and buckets (B, 2), end to end.

    One padding key at the end keeps every lookup of "the key after this one" in range.
    """
    headers = np.zeros(len(lanes), dtype=CHANNEL_DTYPE)
    key_times, key_data, buckets = [], [], [np.zeros((0, 2), dtype=np.int64)]
    first = first_bucket = 0
    for index, lane in enumerate(lanes):
        headers[index] = lane.header
        # Lanes keyed at the previous lane's times with its modes reuse its mapped time and
        # span in the shader (every channel of a glTF sampler or a BVH: one search for all).
        previous = lanes[index - 1] if index else None
        headers["track"][index, 0] = int(
            previous is not None
            and np.array_equal(previous.key_times, lane.key_times)
            and tuple(previous.header["ends"]) == tuple(lane.header["ends"])  # the same absolute times
            and tuple(previous.header["modes"][:2]) == tuple(lane.header["modes"][:2])
        )
        headers["info"][index, 1] = first
        headers["info"][index, 3] = first * KEY_STRIDE
        headers["modes"][index, 2] = first_bucket
        key_times.append(lane.key_times)
        key_data.append(lane.key_data)
        buckets.append(lane.buckets)
        first += len(lane.key_times)
        first_bucket += len(lane.buckets)
    key_times.append(np.zeros((1, 3)))
    key_data.append(np.zeros((1, KEY_STRIDE, 4)))
    stacked = np.concatenate(key_times)
    times = np.zeros(len(stacked), dtype=KEY_TIME_DTYPE)
    times["time"], times["inv_dt"] = stacked[:, 2], stacked[:, 1]
    data = np.concatenate(key_data).reshape(-1, 4).astype(np.float32)
    table = np.concatenate([*buckets, [[0, 0]]]).astype(np.int32)
    return headers, times, data, table


def lane_features(headers: np.ndarray) -> frozenset[str]:
    """The lane kinds, extrapolation modes and key fix-ups packed headers use (``compute.FEATURES``).

    The ANIMATE pass is compiled with only these code paths.
    """
    kinds = {int(k) for k in headers["info"][:, 0]}
    names = {VECTOR_KIND: "VECTOR"}
    names.update({int(kind) + 1: kind.name for kind in RotationInterpolation})
    modes = {int(m) for m in headers["modes"][:, :2].reshape(-1)}
    features = {names[k] for k in kinds}
    if np.any(headers["track"][:, 1]):
        features.add("KEY_FIX")
    features.update(
        mode.name for mode in (Extrapolation.CYCLE_OFFSET, Extrapolation.LINEAR) if int(mode) in modes
    )
    return frozenset(features)


def node_table(skeleton: Skeleton, lanes: dict[str, dict[int, int]]) -> np.ndarray:
    """Skeleton nodes in topological order (NODE_DTYPE) with their animated lanes (-1: rest)."""
    order = np.concatenate(skeleton.levels)
    table = np.zeros(len(order), dtype=NODE_DTYPE)
    for row, node in enumerate(order):
        node = int(node)
        table[row]["links"] = (
            int(skeleton.parents[node]),
            lanes[TRANSLATION].get(node, -1),
            lanes[ROTATION].get(node, -1),
            lanes[SCALE].get(node, -1),
        )
        table[row]["flags"] = (node, int(skeleton.matrix_nodes[node]), 0, 0)
    table["translation"][:, :3] = skeleton.translation[order]
    table["rotation"] = skeleton.rotation[order]
    table["scale"][:, :3] = skeleton.scale[order]
    table["local_rest"] = to_gl(skeleton.local_rest[order]).reshape(-1, 16)
    return table


#: Cycles (counted from a lane's first key, as ``extrapolation.map_time`` counts them) the GPU
#: path draws out to: two fewer than the CPU's ``MAX_CYCLES``, so that rounding the time's
#: division by the period never admits a time the CPU path refuses.
GPU_CYCLES = MAX_CYCLES - 2.0


#: Relative margin kept inside a ``linear`` lane's reach (``_limit``).
LIMIT_MARGIN = 1e-9


def _limit(kind: int, mode: int, first: float, last: float, side: int, rate: np.ndarray) -> float:
    """The farthest clip time before (``side`` -1) or after (+1) a lane's keys whose
    extrapolation stays representable there (±inf: no limit).

    ``rate``: the lane's slope or angular velocity (``linear``, which grows from the end key)
    or its per-cycle change (``cycle_offset``); ``cycle``/``bounce`` map in float64 up to
    ``GPU_CYCLES`` cycles from the first key.
    """
    if mode == Extrapolation.CONSTANT:
        return side * math.inf
    period = last - first
    if mode in (Extrapolation.CYCLE, Extrapolation.BOUNCE):
        return first + side * GPU_CYCLES * period
    if kind == VECTOR_KIND:  # values in float32: keep a margin for the key they add to
        size, limit = float(np.abs(rate).max(initial=0.0)), FLOAT32_MAX / 2.0
    else:  # half-angle vectors, turned in float64 as on the CPU (extrapolation._turn)
        size, limit = float(np.linalg.norm(rate[:3])), MAX_TURN / 2.0
    reach = limit / size if size > 0.0 else math.inf
    # A margin on each, so that rounding never puts the CPU's own count past its limit there: it
    # turns ``rate * overshoot`` of a rounded time, and counts floor((t - first) / period)
    # cycles, one more than the cycles reached before the first key (the CPU refused 453 of
    # 3000 random channels' edges).
    # (Never inside the keys, which need no extrapolation.)
    if mode == Extrapolation.LINEAR:
        end = last if side > 0 else first
        edge = end + side * reach * (1.0 - LIMIT_MARGIN)
        if math.isfinite(edge):
            edge -= side * 4.0 * float(np.spacing(abs(edge)))  # the time's own rounding there too
        return edge
    cycles = min(reach, GPU_CYCLES)
    if math.isfinite(cycles):
        cycles = max(math.floor(cycles) - 2, 1 if side > 0 else 0)
    return first + side * cycles * period


def drawable_times(headers: np.ndarray) -> tuple[float, float]:
    """The clip times whose extrapolation every lane represents on the GPU (float32 values,
    float64 cycle counts and angles): outside them a crowd's update is refused, as the CPU path
    refuses its own limits (``extrapolation.too_far_outside``). They lie within the times the CPU
    path samples: the GPU path never draws a time the CPU path refuses."""
    low, high = -math.inf, math.inf
    for header in headers:
        kind, (pre, post) = int(header["info"][0]), (int(m) for m in header["modes"][:2])
        first, last = (float(v) for v in header["ends"])
        if not last - first > 0.0:
            continue  # one key: constant
        low = max(low, _limit(kind, pre, first, last, -1, _rate(header, pre, "slope_pre")))
        high = min(high, _limit(kind, post, first, last, 1, _rate(header, post, "slope_post")))
    return low, high


def _rate(header: np.void, mode: int, slope: str) -> np.ndarray:
    """What a lane's extrapolation on one side grows by: per cycle (``delta``) or per second
    (rotation lanes: their float64 copies, which the shader turns with)."""
    name = "delta" if mode == Extrapolation.CYCLE_OFFSET else slope
    rotation = int(header["info"][0]) != VECTOR_KIND
    return np.asarray(header[name + "64" if rotation else name], dtype=np.float64)
