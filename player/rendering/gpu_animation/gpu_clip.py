"""``GpuClip``: one clip bound to one skeleton, packed into read-only GPU buffers once.

The packed clip (channel headers, keys, buckets and the node table, see ``lanes``) and its
compiled passes are shared by every ``GpuCrowd`` that plays it, so a crowd only owns its
per-instance buffers. It also records which lanes belong to which track, for reading poses back.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from player.animation.binding import unbound_error
from player.animation.clip import ROTATION, SCALE, TRANSLATION, Clip, Track
from player.animation.pose import PoseLayout, ScalarColumns
from player.animation.skeleton import Skeleton
from player.errors import InvalidArgumentError
from player.rendering.gpu_animation.animate_source import (
    BASE_BLOCKS,
    GENERATED_LIMIT,
    ROWS_FIRST,
    Outputs,
    animate_main,
    rows_main,
)
from player.rendering.gpu_animation.compute import (
    BUCKETS,
    CHANNELS,
    KEY_DATA,
    KEY_TIMES,
    NODES,
    compute_program,
    require_compute,
    software_renderer,
    storage_limits,
    uniform_block_bytes,
)
from player.rendering.gpu_animation.lanes import (
    CHANNEL_DTYPE,
    _Lane,
    drawable_times,
    float32_overflow,
    lane_features,
    node_table,
    pack_lanes,
    track_lanes,
)

if TYPE_CHECKING:
    import moderngl


class GpuClip:
    """One clip bound to one skeleton, packed into read-only GPU buffers once and shared.

    Every track is evaluated (free channels too, for ``GpuCrowd.read_pose``); translation,
    rotation and scale tracks drive their nodes. A track whose target is not a node raises,
    unless ``strict=False`` (it is then listed in ``unbound``), as ``PoseBinding`` does.
    ``generated`` picks the ANIMATE pass: written for this clip (``animate_source``; the
    default up to ``GENERATED_LIMIT`` lanes + nodes) or the loop pass (``False``).
    ``uniform_keys`` reads the keys from a uniform block instead of a storage buffer: by
    default where they fit and the GL is software (llvmpipe's uniform reads are cheaper; a
    GPU serves a crowd's scattered reads better from storage, NVIDIA serializing uniform
    reads that differ within a warp). ``True`` where they do not fit raises.
    """

    def __init__(
        self,
        ctx: moderngl.Context,
        clip: Clip,
        skeleton: Skeleton,
        strict: bool = True,
        generated: bool | None = None,
        uniform_keys: bool | None = None,
    ) -> None:
        require_compute(ctx)
        if not isinstance(clip, Clip):
            raise InvalidArgumentError("GpuClip needs a Clip", field="clip")
        if not isinstance(skeleton, Skeleton):
            raise InvalidArgumentError("GpuClip needs a Skeleton", field="skeleton")
        fixed = skeleton.local_rest[skeleton.matrix_nodes]
        if fixed.size and not np.allclose(fixed[:, 3], [0.0, 0.0, 0.0, 1.0], rtol=0.0, atol=1e-12):
            raise InvalidArgumentError(
                "GPU animation needs affine fixed node matrices (last row 0, 0, 0, 1)", field="skeleton"
            )
        self.ctx, self.clip, self.skeleton = ctx, clip, skeleton
        lanes: list[_Lane] = []
        self.track_lanes: list[tuple[Track, int, int]] = []  # track, first lane, lane count
        bound: dict[str, dict[int, int]] = {TRANSLATION: {}, ROTATION: {}, SCALE: {}}
        self.unbound: list[str] = []
        for track in clip.tracks:
            own = track_lanes(track)
            overflow = next(filter(None, map(float32_overflow, own)), None)
            if overflow is not None:
                message = f"clip {clip.name!r}: {track.label} has {overflow}, which the GPU path animates in"
                raise InvalidArgumentError(message, field="clip")
            self.track_lanes.append((track, len(lanes), len(own)))
            if track.path in bound:
                if skeleton.has(track.target):
                    bound[track.path][skeleton.index(track.target)] = len(lanes)
                else:
                    self.unbound.append(track.label)
            lanes += own
        if strict and self.unbound:
            raise unbound_error(clip.name, self.unbound)
        self.lane_count = len(lanes)
        self.layout = self._layout()
        headers, key_times, key_data, buckets = pack_lanes(lanes)
        self._headers, self._key_times, self._nodes = headers, key_times, node_table(skeleton, bound)
        self._features = lane_features(headers)
        #: The clip times the GPU's float32 extrapolation represents (``lanes.drawable_times``).
        self.drawable_times = drawable_times(headers)
        if generated is None:
            generated = self.lane_count + skeleton.count <= GENERATED_LIMIT
        self.generated = bool(generated)
        fits = 0 < key_data.nbytes <= uniform_block_bytes(ctx)
        if uniform_keys and not fits:
            raise InvalidArgumentError(
                f"clip {clip.name!r}: its keys ({key_data.nbytes} bytes) do not fit a uniform block "
                f"here ({uniform_block_bytes(ctx)} bytes)",
                field="uniform_keys",
            )
        if uniform_keys is None:
            uniform_keys = fits and software_renderer(ctx)
        #: vec4s of key data the ANIMATE pass reads from a uniform block (0: a storage buffer).
        self.uniform_keys = key_data.nbytes // 16 if uniform_keys else 0
        blocks, bindings = storage_limits(ctx)
        #: How many meshes' instance rows the ANIMATE pass writes itself (the rest: rows passes)
        #: and one generated rows pass (besides world, placement and slots); 0: the loop passes.
        self.direct_rows = max(0, min(blocks - BASE_BLOCKS, bindings - ROWS_FIRST)) if self.generated else 0
        self.rows_batch = max(0, min(blocks - 3, bindings - ROWS_FIRST)) if self.generated else 0
        self._passes: dict[str, moderngl.ComputeShader] = {}
        self._animate: dict[Outputs, moderngl.ComputeShader] = {}
        self._rows: dict[tuple[tuple[int, ...], ...], moderngl.ComputeShader] = {}
        self.channels = self.key_times = self.key_data = self.buckets = self.nodes = None
        try:  # a failure part way (a shader the driver refuses) frees what was made
            self.channels = ctx.buffer(headers.tobytes() or bytes(CHANNEL_DTYPE.itemsize))
            self.key_times = ctx.buffer(key_times.tobytes())
            self.key_data = ctx.buffer(key_data.tobytes())
            self.buckets = ctx.buffer(buckets.tobytes())
            self.nodes = ctx.buffer(self._nodes.tobytes())
        except BaseException:
            self.release()
            raise

    def animate_program(self, outputs: Outputs) -> moderngl.ComputeShader:
        """The ANIMATE pass writing ``outputs``, compiled on first use and shared by every crowd.

        The loop pass (``generated`` False) always writes the pose and the world matrices,
        and no rows.
        """
        key = outputs if self.generated else Outputs(pose=True, world=True)
        if key not in self._animate:
            main = animate_main(self._headers, self._key_times, self._nodes, key) if self.generated else ""
            self._animate[key] = compute_program(
                self.ctx, "ANIMATE", self.node_count, self._features, main, self.uniform_keys
            )
        return self._animate[key]

    def rows_program(self, rows: tuple[tuple[int, ...], ...]) -> moderngl.ComputeShader:
        """A generated rows pass writing meshes drawn at ``rows`` (per mesh its nodes), shared."""
        if rows not in self._rows:
            main = rows_main(self.node_count, rows)
            self._rows[rows] = compute_program(self.ctx, "ROWS", self.node_count, self._features, main)
        return self._rows[rows]

    def pass_program(self, stage: str) -> moderngl.ComputeShader:
        """The ``ROWS``, ``TINTS`` or ``PALETTE`` pass, compiled once, shared by every crowd."""
        if stage not in self._passes:
            self._passes[stage] = compute_program(self.ctx, stage)
        return self._passes[stage]

    @property
    def node_count(self) -> int:
        """Number of skeleton nodes (world matrices per instance)."""
        return self.skeleton.count

    def _layout(self) -> PoseLayout:
        """The pose layout of ``read_pose``: rows and scalar columns in track order."""
        rows: dict[str, list[str]] = {TRANSLATION: [], ROTATION: [], SCALE: []}
        columns: list[ScalarColumns] = []
        for track, _, _ in self.track_lanes:
            if track.path in rows:
                rows[track.path].append(track.target)
                continue
            start = columns[-1].stop if columns else 0
            stop = start + track.channel.dimension
            columns.append(ScalarColumns(track.target, track.path, start, stop, track.channel.is_scalar))
        return PoseLayout(tuple(rows[TRANSLATION]), tuple(rows[ROTATION]), tuple(rows[SCALE]), tuple(columns))

    def bind(self) -> None:
        """Bind the clip's read-only buffers to their storage-buffer slots (the keys to their
        uniform block instead, with ``uniform_keys``)."""
        self.channels.bind_to_storage_buffer(CHANNELS)
        self.key_times.bind_to_storage_buffer(KEY_TIMES)
        if self.uniform_keys:
            self.key_data.bind_to_uniform_block(KEY_DATA)
        else:
            self.key_data.bind_to_storage_buffer(KEY_DATA)
        self.buckets.bind_to_storage_buffer(BUCKETS)
        self.nodes.bind_to_storage_buffer(NODES)

    @property
    def nbytes(self) -> int:
        """Bytes of GPU memory the packed clip takes (stored once for every crowd)."""
        return sum(b.size for b in (self.channels, self.key_times, self.key_data, self.buckets, self.nodes))

    def release(self) -> None:
        """Free the GL objects (calling it again does nothing)."""
        for obj in (
            self.channels,
            self.key_times,
            self.key_data,
            self.buckets,
            self.nodes,
            *self._animate.values(),
            *self._rows.values(),
            *self._passes.values(),
        ):
            if obj is not None:
                obj.release()
        self._animate.clear()
        self._rows.clear()
        self._passes.clear()
