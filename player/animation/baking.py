"""Baking: keyframe channels → raw samples at a fixed rate (the inverse of curve fitting).

``bake_clip(clip, fps)`` samples every channel at ``t = clip.start + i / fps`` and stores the
samples as ``linear`` keys (rotations: ``slerp``), so a baked clip plays back the samples and
straight lines (arcs) between them; ``fit_clip`` turns it back into few cubic keys.
"""

from __future__ import annotations

import math

import numpy as np

from player.animation.channel import Channel
from player.animation.clip import Clip, Track
from player.animation.rotation_channel import RotationChannel
from player.animation.validation import as_key_times
from player.errors import InvalidArgumentError
from player.maths import quaternion as quat

#: Refuse grids larger than this many samples per channel (a typo in fps, not a real bake: an
#: hour of 120 fps capture is 432 000 a channel) ...
MAX_SAMPLES = 10_000_000
#: ... and a whole clip of more than this many (an hour of 120 fps capture of 32 joints is 14
#: million; a baked sample keeps up to ~230 bytes, so this is at most ~4.6 GB). Both are
#: checked before any channel is baked.
MAX_CLIP_SAMPLES = 20_000_000
#: A grid time closer than this fraction of a frame to the range's end is the end itself.
END_SNAP = 1e-6


def _rate(fps: object) -> float:
    """``fps`` as a finite number > 0."""
    if isinstance(fps, bool) or not isinstance(fps, int | float | np.integer | np.floating):
        raise InvalidArgumentError(f"fps must be a number, got {fps!r}", field="fps")
    if not math.isfinite(fps) or fps <= 0:
        raise InvalidArgumentError(f"fps must be finite and > 0, got {fps!r}", field="fps")
    return float(fps)


def bake_times(start: float, end: float, fps: float, origin: float | None = None) -> np.ndarray:
    """Times ``origin + i / fps`` within [start, end], with ``start`` and ``end`` themselves included.

    ``origin`` (default ``start``) anchors the grid; grid times within ``END_SNAP`` of a frame
    from either end are replaced by that end, so no span is a sliver.
    """
    fps = _rate(fps)
    start, end = float(start), float(end)
    origin = start if origin is None else float(origin)
    if not (math.isfinite(start) and math.isfinite(end) and math.isfinite(origin)) or end < start:
        raise InvalidArgumentError(f"bake range [{start!r}, {end!r}] is not a finite interval", field="fps")
    if (end - origin) * fps > MAX_SAMPLES:
        raise InvalidArgumentError(
            f"baking [{start:g}, {end:g}] at {fps:g} fps makes more than {MAX_SAMPLES} samples", field="fps"
        )
    if end == start:
        return np.array([start])
    first = max(math.ceil((start - origin) * fps - END_SNAP), 0)
    last = math.floor((end - origin) * fps + END_SNAP)
    grid = origin + np.arange(first, last + 1) / fps
    snap = END_SNAP / fps
    inner = grid[(grid > start + snap) & (grid < end - snap)]
    return np.concatenate([[start], inner, [end]])


def bake_samples(channel: Channel | RotationChannel, times: object) -> np.ndarray:
    """The channel's values at ``times`` (strictly increasing): (S,) or (S, D); rotations (S, 4) unit."""
    if not isinstance(channel, Channel | RotationChannel):
        raise InvalidArgumentError("bake_samples needs a Channel or a RotationChannel", field="channel")
    return np.asarray(channel.evaluate(as_key_times(times)), dtype=np.float64)


def bake_channel(
    channel: Channel | RotationChannel, fps: float, origin: float | None = None
) -> Channel | RotationChannel:
    """``channel`` sampled over its own key range on the grid ``origin + i / fps`` as linear/slerp keys."""
    times = bake_times(channel.start, channel.end, fps, origin)
    values = bake_samples(channel, times)
    modes = {"pre": channel.pre, "post": channel.post}
    if isinstance(channel, RotationChannel):
        baked = RotationChannel(times, values, interpolation="slerp", **modes)
    else:
        baked = Channel(times, values, rule_in="linear", rule_out="linear", **modes)
    return keep_linear_slopes(channel, baked)


def keep_linear_slopes(
    source: Channel | RotationChannel, made: Channel | RotationChannel
) -> Channel | RotationChannel:
    """``made`` (a channel rebuilt from ``source``'s samples, over its range) given ``source``'s
    end slopes where ``linear`` extrapolation follows them: for vector channels the first key's
    in tangent and the last key's out tangent, which no span uses; for rotations the end
    angular velocities (``velocity_pre``/``velocity_post``). The curve within the range is
    unchanged.

    Without this a baked or fitted channel would extrapolate along its own end spans, drifting
    ever further from the source's line (a rotation whose last baked span crossed a key of the
    source turned 60° a second too slowly from then on).
    """
    if isinstance(made, Channel) and isinstance(source, Channel):
        if source.pre == "linear":
            made.set_tangents(0, tangent_in=source.tangent_in[0])
        if source.post == "linear":
            made.set_tangents(-1, tangent_out=source.tangent_out[-1])
    elif isinstance(made, RotationChannel) and isinstance(source, RotationChannel):
        pre, post = source.end_velocities
        if source.pre == "linear":
            made.velocity_pre = _same_frame(pre, source.aligned_values[0], made.aligned_values[0])
        if source.post == "linear":
            made.velocity_post = _same_frame(post, source.aligned_values[-1], made.aligned_values[-1])
    return made


def _same_frame(velocity: np.ndarray, source_key: np.ndarray, made_key: np.ndarray) -> np.ndarray:
    """``velocity`` (in the frame of ``source_key``) in the frame of ``made_key``, the same
    orientation to within the bake's or fit's rounding: exactly the source's motion from there."""
    turn = quat.multiply(quat.conjugate(made_key), source_key)
    return quat.rotate(turn, velocity)


def bake_clip(clip: Clip, fps: float) -> Clip:
    """Every channel sampled at ``t = clip.start + i / fps`` (end times included exactly) as linear keys.

    Each channel keeps its own key range (the grid restricted to it, plus its first and last
    key times) and its ``pre``/``post`` modes, so extrapolation means what it meant; when all
    channels span the clip (BVH, baked or fitted clips) this is the grid over [start, end].
    """
    if not isinstance(clip, Clip):
        raise InvalidArgumentError("bake_clip needs a Clip", field="clip")
    fps = _rate(fps)
    with np.errstate(over="ignore"):  # all checked first: channel by channel it filled gigabytes
        counts = [(track.channel.end - track.channel.start) * fps + 2.0 for track in clip.tracks]
    for track, count in zip(clip.tracks, counts, strict=True):
        if not count <= MAX_SAMPLES:
            channel = track.channel
            raise InvalidArgumentError(
                f"{track.target}/{track.path}: baking [{channel.start:g}, {channel.end:g}] at {fps:g} fps "
                f"makes more than {MAX_SAMPLES} samples",
                field="fps",
            )
    if not sum(counts) <= MAX_CLIP_SAMPLES:
        raise InvalidArgumentError(
            f"baking {clip.name!r} ({len(clip.tracks)} channels) at {fps:g} fps makes more than "
            f"{MAX_CLIP_SAMPLES} samples",
            field="fps",
        )
    tracks = [
        Track(track.target, track.path, bake_channel(track.channel, fps, clip.start)) for track in clip.tracks
    ]
    return Clip(clip.name, tracks, start=clip.given_start)
