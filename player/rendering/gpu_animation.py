"""Crowd animation on the GPU: a compute shader samples a clip and runs the hierarchy per instance.

``GpuClip`` packs one clip bound to one skeleton into read-only storage buffers, once: every
channel's keys and span coefficients (built from ``Track.channel.data``, the same immutable
data the CPU sampler packs) and the nodes in topological order with their rest pose.
``GpuCrowd`` plays it for N instances: per frame it writes the N clip times (the only upload)
and dispatches ``shaders/animate.comp``, which evaluates every channel (all extrapolation
modes; step, slerp, squad and cubic rotations), composes local TRS over the rest pose and
writes world matrices; further passes write each mesh's instance rows (placement × world, tint)
straight into the ``GpuMesh`` instance buffer and skinned meshes' joint palettes into their
palette texture, so the vertex shaders draw them with no CPU copy. ``GpuStageAnimator`` does
this for a whole ``Stage`` drawn by a ``Renderer``.

Results equal the CPU path (``Sampler`` → ``PoseBinding.world_matrices``) to float32 precision;
clip times are float32, so a time within float32 rounding of a key may land on either side.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from player.animation.clip import ROTATION, SCALE, TRANSLATION, Clip, Track
from player.animation.curve_data import CurveData
from player.animation.looping import wrap_playhead
from player.animation.pose import Pose, PoseLayout, ScalarColumns
from player.animation.rotation_data import RotationData
from player.animation.rules import RotationInterpolation
from player.animation.skeleton import Skeleton
from player.animation.skinning import Skin
from player.errors import InvalidArgumentError
from player.maths import quaternion as quat
from player.maths.transforms import to_gl
from player.rendering.context import GraphicsUnavailableError, shader
from player.rendering.gpu_mesh import INSTANCE_FLOATS, PALETTE_WIDTH, GpuMesh, PreparedBatch

if TYPE_CHECKING:
    import moderngl

    from player.rendering.renderer import Renderer
    from player.rendering.stage import Character, MeshBatch, Stage

#: OpenGL version with compute shaders and storage buffers.
COMPUTE_GL_VERSION = 430
#: Invocations per work group (llvmpipe runs them as SIMD lanes).
LOCAL_SIZE = 64
#: vec4 slots per key in the key data buffer (must match animate_common.glsl).
KEY_STRIDE = 5
#: Largest work-group count along one axis that GL 4.3 guarantees.
MAX_GROUPS = 65535
#: Bytes per stored world matrix: its top three rows (affine; the last row is 0, 0, 0, 1).
WORLD_BYTES = 48
#: Below this 4D angle slerp uses linear weights (animate_common.glsl's arc_slerp).
TINY_ARC = 1e-4
VECTOR_KIND = 0

# Storage buffer bindings (animate.comp).
TIMES, CHANNELS, KEY_TIMES, KEY_DATA, NODES, POSE, WORLD = range(7)
PLACEMENT, TINTS, SLOTS, MESH_NODES, ROWS, JOINTS, BUCKETS = range(7, 14)
#: Span-search buckets per span of a channel (an even grid over its key range).
BUCKETS_PER_SPAN = 2

CHANNEL_DTYPE = np.dtype(
    [
        ("info", "<i4", 4),
        ("modes", "<i4", 4),
        ("range", "<f4", 4),
        ("slope_pre", "<f4", 4),
        ("slope_post", "<f4", 4),
        ("delta", "<f4", 4),
    ]
)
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
JOINT_DTYPE = np.dtype([("node", "<i4", 4), ("inverse_bind", "<f4", 16)])


def require_compute(ctx: moderngl.Context) -> None:
    """Raise ``GraphicsUnavailableError`` unless ``ctx`` has compute shaders (OpenGL 4.3+)."""
    version = int(getattr(ctx, "version_code", 0) or 0)
    if version < COMPUTE_GL_VERSION:
        raise GraphicsUnavailableError(
            f"GPU animation needs OpenGL {COMPUTE_GL_VERSION // 100}.{COMPUTE_GL_VERSION % 100 // 10} "
            f"compute shaders; this context has OpenGL {version // 100}.{version % 100 // 10}"
        )


def compute_program(ctx: moderngl.Context, stage: str, node_count: int = 1) -> moderngl.ComputeShader:
    """``animate.comp`` compiled for one pass (``ANIMATE``, ``ROWS`` or ``PALETTE``)."""
    version, _, body = shader("animate.comp").partition("\n")
    defines = (
        f"#define PASS_{stage}\n#define LOCAL_SIZE {LOCAL_SIZE}\n#define NODE_COUNT {max(node_count, 1)}\n"
    )
    return ctx.compute_shader(f"{version}\n{defines}{body}")


def set_uniforms(program: moderngl.ComputeShader, **values: int) -> None:
    """Set integer uniforms the program uses (the compiler may drop unused ones)."""
    for name, value in values.items():
        if name in program:
            program[name].value = int(value)


def dispatch(program: moderngl.ComputeShader, invocations: int) -> None:
    """Run ``program`` over ``invocations`` (one per x index; a second axis past 65535 groups)."""
    groups = -(-invocations // LOCAL_SIZE)
    if groups == 0:
        return
    columns = min(groups, MAX_GROUPS)
    program.run(columns, -(-groups // columns))


def _padded(vectors: np.ndarray, width: int) -> np.ndarray:
    """Rows (..., D) padded with zeros (or cut) to ``width`` components."""
    out = np.zeros((*vectors.shape[:-1], width))
    take = min(width, vectors.shape[-1])
    out[..., :take] = vectors[..., :take]
    return out


@dataclass(frozen=True)
class _Lane:
    """One packed channel lane: header row, key times (K, 2), key data (K, KEY_STRIDE, 4), buckets."""

    header: np.ndarray
    key_times: np.ndarray
    key_data: np.ndarray
    buckets: np.ndarray


def span_buckets(times: np.ndarray) -> tuple[np.ndarray, float]:
    """The span at the start of each bucket of an even grid over the keys, and buckets per second.

    The shader looks up a time's bucket, then walks to its span (forward or back), so the grid
    only has to be close: float32 rounding of the bucket index costs a step, never a wrong span.
    """
    spans = len(times) - 1
    if spans < 2:
        return np.zeros(1, dtype=np.int64), 0.0
    count = BUCKETS_PER_SPAN * spans
    starts = times[0] + (times[-1] - times[0]) * np.arange(count) / count
    table = np.clip(np.searchsorted(times, starts, side="right") - 1, 0, spans - 1)
    return table, count / (times[-1] - times[0])


def _key_times(times: np.ndarray, inv_dt: np.ndarray) -> np.ndarray:
    """(time, 1/dt of the span starting there) per key; 0 for the last key."""
    return np.stack([times, np.append(inv_dt, 0.0)[: len(times)]], axis=1)


def _header(kind: int, data: CurveData | RotationData, buckets: np.ndarray, rate: float) -> np.ndarray:
    """A channel header row (CHANNEL_DTYPE) without key or bucket offsets, nor end extras."""
    header = np.zeros((), dtype=CHANNEL_DTYPE)
    header["info"] = (kind, 0, len(data.times), 0)
    header["modes"] = (data.pre, data.post, 0, len(buckets))
    first, last = float(data.times[0]), float(data.times[-1])
    header["range"] = (first, last, last - first, rate)
    return header


def vector_lanes(data: CurveData) -> list[_Lane]:
    """A vector channel as ceil(D / 4) lanes of 4 components: keys, then per span A, B, C, D."""
    lanes = []
    spans = len(data.times) - 1
    buckets, rate = span_buckets(data.times)
    for start in range(0, data.dimension, 4):
        part = slice(start, start + 4)
        header = _header(VECTOR_KIND, data, buckets, rate)
        header["slope_pre"] = _padded(np.asarray(data.slope_pre)[part], 4)
        header["slope_post"] = _padded(np.asarray(data.slope_post)[part], 4)
        header["delta"] = _padded(data.cycle_delta[part], 4)
        block = np.zeros((len(data.times), KEY_STRIDE, 4))
        block[:, 0] = _padded(data.values[:, part], 4)
        if spans:
            block[:spans, 1:5] = _padded(data.coefficients[:, :, part], 4)
        lanes.append(_Lane(header, _key_times(data.times, data.inv_dt), block, buckets))
    return lanes


def _arcs(start: np.ndarray, end: np.ndarray) -> np.ndarray:
    """4D angle between paired unit quaternions and 1/sin of it (0 for tiny arcs): (S, 2)."""
    diff = np.linalg.norm(start - end, axis=-1)
    summ = np.linalg.norm(start + end, axis=-1)
    angle = 2.0 * np.arctan2(diff, summ)
    tiny = angle < TINY_ARC
    inverse_sine = np.where(tiny, 0.0, 1.0 / np.where(tiny, 1.0, np.sin(angle)))
    return np.stack([angle, inverse_sine], axis=-1)


def rotation_lane(data: RotationData) -> _Lane:
    """A rotation channel as one lane: keys, then per span its arcs (slerp, squad) or cubic."""
    kind = int(data.interpolation)
    buckets, rate = span_buckets(data.times)
    header = _header(kind + 1, data, buckets, rate)
    header["slope_pre"] = data.velocity_pre
    header["slope_post"] = data.velocity_post
    header["delta"] = _padded(quat.log(data.cycle_delta)[:3], 4)
    keys = np.asarray(data.keys, dtype=np.float64)
    spans = len(keys) - 1
    block = np.zeros((len(keys), KEY_STRIDE, 4))
    block[:, 0] = keys
    if spans and kind in (RotationInterpolation.SLERP, RotationInterpolation.SQUAD):
        block[:spans, 1, :2] = _arcs(keys[:-1], keys[1:])
    if spans and kind == RotationInterpolation.SQUAD:
        block[:spans, 1, 2:] = _arcs(data.inner_a, data.inner_b)
        block[:spans, 2] = data.inner_a
        block[:spans, 3] = data.inner_b
    if spans and kind == RotationInterpolation.CUBIC:
        block[:spans, 1:5] = data.cubic
    return _Lane(header, _key_times(data.times, data.inv_dt), block, buckets)


def track_lanes(track: Track) -> list[_Lane]:
    """The lanes of one track (one for rotations and 3-vectors)."""
    if track.path == ROTATION:
        return [rotation_lane(track.channel.data)]
    return vector_lanes(track.channel.data)


def pack_lanes(lanes: Sequence[_Lane]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Headers (C,), key times (K + 1, 2), key data ((K + 1) * KEY_STRIDE, 4) and buckets, end to end.

    One padding key at the end keeps every lookup of "the key after this one" in range.
    """
    headers = np.zeros(len(lanes), dtype=CHANNEL_DTYPE)
    key_times, key_data, buckets = [], [], [np.zeros(0, dtype=np.int64)]
    first = first_bucket = 0
    for index, lane in enumerate(lanes):
        headers[index] = lane.header
        headers["info"][index, 1] = first
        headers["info"][index, 3] = first * KEY_STRIDE
        headers["modes"][index, 2] = first_bucket
        key_times.append(lane.key_times)
        key_data.append(lane.key_data)
        buckets.append(lane.buckets)
        first += len(lane.key_times)
        first_bucket += len(lane.buckets)
    key_times.append(np.zeros((1, 2)))
    key_data.append(np.zeros((1, KEY_STRIDE, 4)))
    times = np.concatenate(key_times).astype(np.float32)
    data = np.concatenate(key_data).reshape(-1, 4).astype(np.float32)
    table = np.concatenate([*buckets, [0]]).astype(np.int32)
    return headers, times, data, table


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


class GpuClip:
    """One clip bound to one skeleton, packed into read-only GPU buffers once and shared.

    Every track is evaluated (free channels too, for ``GpuCrowd.read_pose``); translation,
    rotation and scale tracks drive their nodes. A track whose target is not a node raises,
    unless ``strict=False`` (it is then listed in ``unbound``), as ``PoseBinding`` does.
    """

    def __init__(self, ctx: moderngl.Context, clip: Clip, skeleton: Skeleton, strict: bool = True) -> None:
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
            self.track_lanes.append((track, len(lanes), len(own)))
            if track.path in bound:
                if skeleton.has(track.target):
                    bound[track.path][skeleton.index(track.target)] = len(lanes)
                else:
                    self.unbound.append(track.label)
            lanes += own
        if strict and self.unbound:
            raise InvalidArgumentError(
                f"clip {clip.name!r} animates nodes the skeleton does not have: {', '.join(self.unbound)}"
            )
        self.lane_count = len(lanes)
        self.layout = self._layout()
        headers, key_times, key_data, buckets = pack_lanes(lanes)
        self.channels = ctx.buffer(headers.tobytes() or bytes(CHANNEL_DTYPE.itemsize))
        self.key_times = ctx.buffer(key_times.tobytes())
        self.key_data = ctx.buffer(key_data.tobytes())
        self.buckets = ctx.buffer(buckets.tobytes())
        self.nodes = ctx.buffer(node_table(skeleton, bound).tobytes())
        self.program = compute_program(ctx, "ANIMATE", skeleton.count)
        self._passes: dict[str, moderngl.ComputeShader] = {}

    def pass_program(self, stage: str) -> moderngl.ComputeShader:
        """The ``ROWS`` or ``PALETTE`` pass, compiled on first use and shared by every crowd."""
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
        """Bind the clip's read-only buffers to their storage-buffer slots."""
        self.channels.bind_to_storage_buffer(CHANNELS)
        self.key_times.bind_to_storage_buffer(KEY_TIMES)
        self.key_data.bind_to_storage_buffer(KEY_DATA)
        self.buckets.bind_to_storage_buffer(BUCKETS)
        self.nodes.bind_to_storage_buffer(NODES)

    @property
    def nbytes(self) -> int:
        """Bytes of GPU memory the packed clip takes (stored once for every crowd)."""
        return sum(b.size for b in (self.channels, self.key_times, self.key_data, self.buckets, self.nodes))

    def release(self) -> None:
        """Free the GL objects."""
        for obj in (
            self.channels,
            self.key_times,
            self.key_data,
            self.nodes,
            self.program,
            *self._passes.values(),
        ):
            obj.release()
        self._passes.clear()


@dataclass(eq=False)
class MeshTarget:
    """Where a crowd writes one mesh's instance rows (and, skinned, its joint palette)."""

    mesh: GpuMesh
    nodes: np.ndarray
    node_buffer: moderngl.Buffer
    joint_count: int = 0
    mesh_node: int = -1
    joint_buffer: moderngl.Buffer | None = None


def _int_array(values: object, field: str) -> np.ndarray:
    """A 1-D integer array (bools and fractions refused)."""
    array = np.asarray(values)
    if array.dtype.kind not in "iu" or array.ndim != 1:
        raise InvalidArgumentError(f"{field} must be a 1-D array of integers", field=field)
    return array.astype(np.int64)


def _float_array(values: object, shape: tuple[int, ...], field: str) -> np.ndarray:
    """A finite float64 array of exactly ``shape``."""
    try:
        array = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError):
        raise InvalidArgumentError(f"{field} must be numbers", field=field) from None
    if array.shape != shape:
        raise InvalidArgumentError(f"{field} must have shape {shape}, got {array.shape}", field=field)
    if not np.all(np.isfinite(array)):
        raise InvalidArgumentError(f"{field} must be finite (no NaN or infinity)", field=field)
    return array


class GpuCrowd:
    """N instances of one ``GpuClip``: per frame N clip times in, world matrices and rows out.

    Instance i is drawn as row ``slots[i] * len(nodes) + j`` of every mesh it is added to
    (``slots`` default to 0 .. N-1; ``slot_count`` is the rows' instance count, larger when
    several crowds fill one mesh), placed by ``placement[i]`` (default identity) and tinted by
    ``tints[i]`` (linear RGBA, default white). GL objects are made here, once.
    """

    def __init__(
        self,
        clip: GpuClip,
        count: int,
        *,
        placement: object = None,
        tints: object = None,
        slots: object = None,
        slot_count: int | None = None,
    ) -> None:
        if not isinstance(clip, GpuClip):
            raise InvalidArgumentError("GpuCrowd needs a GpuClip", field="clip")
        if isinstance(count, bool) or not isinstance(count, int | np.integer) or count < 1:
            raise InvalidArgumentError(
                f"instance count must be a positive integer, got {count!r}", field="count"
            )
        self.clip, self.count, self.ctx = clip, int(count), clip.ctx
        placement = np.broadcast_to(np.eye(4), (self.count, 4, 4)) if placement is None else placement
        tints = np.ones((self.count, 4)) if tints is None else tints
        placement = _float_array(placement, (self.count, 4, 4), "placement")
        tints = _float_array(tints, (self.count, 4), "tints")
        slots = np.arange(self.count) if slots is None else _int_array(slots, "slots")
        self.slot_count = self.count if slot_count is None else int(slot_count)
        if len(slots) != self.count or len(np.unique(slots)) != self.count:
            raise InvalidArgumentError(f"slots must be {self.count} distinct integers", field="slots")
        if slots.min() < 0 or slots.max() >= self.slot_count:
            raise InvalidArgumentError(f"slots must lie in 0 .. {self.slot_count - 1}", field="slots")
        ctx = self.ctx
        self.times = ctx.buffer(reserve=self.count * 4, dynamic=True)
        self.pose = ctx.buffer(reserve=self.count * max(clip.lane_count, 1) * 16)
        self.world = ctx.buffer(reserve=self.count * clip.node_count * WORLD_BYTES)
        self.placement = ctx.buffer(to_gl(placement).tobytes())
        self.tints = ctx.buffer(tints.astype(np.float32).tobytes())
        self.slots = ctx.buffer(slots.astype(np.int32).tobytes())
        self.targets: list[MeshTarget] = []

    def add_mesh(
        self, mesh: GpuMesh, nodes: Sequence[int] | np.ndarray, skin: Skin | None = None
    ) -> MeshTarget:
        """Write rows of ``mesh`` for ``nodes`` every update; a skinned mesh needs its ``skin``.

        The mesh's instance buffer (and palette texture) are sized here for ``slot_count``.
        """
        if not isinstance(mesh, GpuMesh):
            raise InvalidArgumentError("add_mesh needs a GpuMesh", field="mesh")
        nodes = _int_array(nodes, "nodes")
        node_count = self.clip.node_count
        if len(nodes) == 0 or nodes.min() < 0 or nodes.max() >= node_count:
            raise InvalidArgumentError(f"nodes must be node indices in 0 .. {node_count - 1}", field="nodes")
        rows = self.slot_count * len(nodes)
        mesh.reserve(rows)
        target = MeshTarget(mesh, nodes, self.ctx.buffer(nodes.astype(np.int32).tobytes()))
        if mesh.skinned:
            self._add_skin(target, skin, rows)
        self.targets.append(target)
        return target

    def _add_skin(self, target: MeshTarget, skin: Skin | None, rows: int) -> None:
        """The joint table of a skinned mesh's palette (relative to the mesh's first node)."""
        if not isinstance(skin, Skin):
            raise InvalidArgumentError(f"skinned mesh {target.mesh.mesh.name!r} needs its Skin", field="skin")
        if int(skin.joints.max()) >= self.clip.node_count:
            raise InvalidArgumentError(
                f"skin {skin.name!r} refers to nodes beyond the skeleton", field="skin"
            )
        joints = np.zeros(skin.joint_count, dtype=JOINT_DTYPE)
        joints["node"][:, 0] = skin.joints
        joints["inverse_bind"] = to_gl(skin.inverse_bind).reshape(-1, 16)
        target.joint_count = skin.joint_count
        target.mesh_node = int(target.nodes[0])
        target.joint_buffer = self.ctx.buffer(joints.tobytes())
        target.mesh.reserve_palette(rows * skin.joint_count)

    def update(self, times: object, barrier: bool = True) -> None:
        """Animate every instance at its clip time (``times`` (N,), already wrapped) on the GPU.

        Writes the times (the only upload), dispatches the passes and, with ``barrier``, makes
        their results visible to vertex fetches, texture reads and buffer reads.
        """
        times = _float_array(times, (self.count,), "times")
        self.times.write(times.astype(np.float32).tobytes())
        clip = self.clip
        clip.bind()
        self.times.bind_to_storage_buffer(TIMES)
        self.pose.bind_to_storage_buffer(POSE)
        self.world.bind_to_storage_buffer(WORLD)
        set_uniforms(
            clip.program, u_count=self.count, u_channel_count=clip.lane_count, u_node_count=clip.node_count
        )
        dispatch(clip.program, self.count)
        if self.targets:
            self.ctx.memory_barrier(self.ctx.SHADER_STORAGE_BARRIER_BIT)
            for target in self.targets:
                self._write_rows(target)
                if target.joint_count:
                    self._write_palette(target)
        if barrier:
            self.ctx.memory_barrier(draw_barriers(self.ctx))

    def _write_rows(self, target: MeshTarget) -> None:
        """Dispatch the rows pass into ``target``'s instance buffer."""
        self.placement.bind_to_storage_buffer(PLACEMENT)
        self.tints.bind_to_storage_buffer(TINTS)
        self.slots.bind_to_storage_buffer(SLOTS)
        target.node_buffer.bind_to_storage_buffer(MESH_NODES)
        target.mesh.instances.bind_to_storage_buffer(ROWS)
        program = self.clip.pass_program("ROWS")
        set_uniforms(
            program,
            u_count=self.count,
            u_node_count=self.clip.node_count,
            u_mesh_node_count=len(target.nodes),
        )
        dispatch(program, self.count * len(target.nodes))

    def _write_palette(self, target: MeshTarget) -> None:
        """Dispatch the palette pass into ``target``'s palette texture."""
        program = self.clip.pass_program("PALETTE")
        target.joint_buffer.bind_to_storage_buffer(JOINTS)
        self.slots.bind_to_storage_buffer(SLOTS)
        target.mesh.palette.bind_to_image(0, read=False, write=True)
        set_uniforms(
            program,
            u_count=self.count,
            u_node_count=self.clip.node_count,
            u_joint_count=target.joint_count,
            u_mesh_node=target.mesh_node,
            u_palette_width=PALETTE_WIDTH,
        )
        dispatch(program, self.count * target.joint_count)

    def read_world(self) -> np.ndarray:
        """World matrices (N, nodes, 4, 4) float64 of the last update (skeleton space, no placement)."""
        shape = (self.count, self.clip.node_count)
        rows = np.frombuffer(self.world.read(), dtype=np.float32).reshape(*shape, 3, 4)
        world = np.zeros((*shape, 4, 4))
        world[..., :3, :] = rows
        world[..., 3, 3] = 1.0
        return world

    def read_pose(self) -> Pose:
        """The last update's channel values as a ``Pose`` (rows and columns in track order)."""
        lanes = max(self.clip.lane_count, 1)
        data = np.frombuffer(self.pose.read(), dtype=np.float32).reshape(self.count, lanes, 4)
        data = data.astype(np.float64)
        parts: dict[str, list[np.ndarray]] = {TRANSLATION: [], ROTATION: [], SCALE: []}
        scalars = []
        for track, first, count in self.clip.track_lanes:
            values = data[:, first : first + count].reshape(self.count, -1)
            if track.path in parts:
                parts[track.path].append(values[:, : 4 if track.path == ROTATION else 3])
            else:
                scalars.append(values[:, : track.channel.dimension])

        def stacked(rows: list[np.ndarray], width: int) -> np.ndarray:
            """Per-track (N, width) values side by side as (N, rows, width)."""
            return np.stack(rows, axis=1) if rows else np.zeros((self.count, 0, width))

        return Pose(
            stacked(parts[TRANSLATION], 3),
            stacked(parts[ROTATION], 4),
            stacked(parts[SCALE], 3),
            np.concatenate(scalars, axis=1) if scalars else np.zeros((self.count, 0)),
            self.clip.layout,
        )

    def read_rows(self, target: MeshTarget) -> tuple[np.ndarray, np.ndarray]:
        """A mesh's instance rows as (matrices (M, 4, 4), tints (M, 4)) float64, as the mesh has them."""
        rows = self.slot_count * len(target.nodes)
        data = np.frombuffer(target.mesh.instances.read(rows * INSTANCE_FLOATS * 4), dtype=np.float32)
        data = data.reshape(rows, INSTANCE_FLOATS).astype(np.float64)
        return np.swapaxes(data[:, :16].reshape(rows, 4, 4), -1, -2), data[:, 16:]

    def read_palette(self, target: MeshTarget) -> np.ndarray:
        """A skinned mesh's joint palette (M, J, 4, 4) float64 as the palette texture holds it."""
        texels = np.frombuffer(target.mesh.palette.read(), dtype=np.float32).reshape(-1, 4)
        count = self.slot_count * target.joint_count
        matrices = texels[: count * 4].reshape(self.slot_count, target.joint_count, 4, 4)
        return np.swapaxes(matrices, -1, -2).astype(np.float64)

    def release(self) -> None:
        """Free the GL objects this crowd made (not the clip's, nor the meshes')."""
        owned = [self.times, self.pose, self.world, self.placement, self.tints, self.slots]
        for target in self.targets:
            owned.append(target.node_buffer)
            if target.joint_buffer is not None:
                owned.append(target.joint_buffer)
        for obj in owned:
            obj.release()


def draw_barriers(ctx: moderngl.Context) -> int:
    """Barrier bits that make compute writes visible to draws and to buffer/texture reads."""
    return (
        ctx.VERTEX_ATTRIB_ARRAY_BARRIER_BIT
        | ctx.TEXTURE_FETCH_BARRIER_BIT
        | ctx.SHADER_IMAGE_ACCESS_BARRIER_BIT
        | ctx.BUFFER_UPDATE_BARRIER_BIT
        | ctx.TEXTURE_UPDATE_BARRIER_BIT
        | ctx.SHADER_STORAGE_BARRIER_BIT
    )


def gpu_ready(character: Character) -> bool:
    """True when the GPU path draws ``character`` like the CPU path.

    Not yet: characters without clips, BVH bone boxes, or clips animating morph weights.
    """
    if not character.groups or character.bone_mesh is not None:
        return False
    skeleton = character.skeleton
    for group in character.groups:
        for track in group.clip.tracks:
            morphed = track.path == "weights" and skeleton.has(track.target)
            if morphed and skeleton.index(track.target) in character.morph_defaults:
                return False
    return True


@dataclass(eq=False)
class _GpuCharacter:
    """A character's crowds (one per clip group) and its meshes' prepared batches."""

    character: Character
    crowds: list[GpuCrowd]
    batches: list[PreparedBatch]


class GpuStageAnimator:
    """A ``Stage`` animated on the GPU into a ``Renderer``'s meshes (``batches(t)`` per frame).

    Characters the GPU path cannot draw yet (see ``gpu_ready``) keep the CPU path. Build it
    after the renderer and keep it for that stage: it writes into the renderer's GpuMeshes.
    """

    def __init__(self, renderer: Renderer, stage: Stage) -> None:
        self.ctx = renderer.ctx
        require_compute(self.ctx)
        self.stage = stage
        self.clips: dict[tuple[int, int], GpuClip] = {}
        self.characters: list[_GpuCharacter | Character] = []
        for character in stage.characters:
            if gpu_ready(character):
                self.characters.append(self._build(renderer, character))
            else:
                self.characters.append(character)

    def _clip(self, clip: Clip, skeleton: Skeleton) -> GpuClip:
        """The packed clip for (clip, skeleton), made once and shared by every crowd."""
        key = (id(clip), id(skeleton))
        if key not in self.clips:
            self.clips[key] = GpuClip(self.ctx, clip, skeleton)
        return self.clips[key]

    def _build(self, renderer: Renderer, character: Character) -> _GpuCharacter:
        """One crowd per clip group, each writing its members' rows of every mesh."""
        crowds = []
        for group in character.groups:
            crowd = GpuCrowd(
                self._clip(group.clip, character.skeleton),
                len(group.members),
                placement=character.placement[group.members],
                tints=character.tints[group.members],
                slots=group.members,
                slot_count=character.count,
            )
            for mesh, nodes in character.mesh_nodes:
                crowd.add_mesh(renderer.gpu_mesh(self.stage, mesh), nodes, character.mesh_skins.get(mesh))
            crowds.append(crowd)
        batches = []
        for mesh, nodes in character.mesh_nodes:
            skin = character.mesh_skins.get(mesh)
            joints = skin.joint_count if skin is not None else 0
            batches.append(PreparedBatch(mesh, character.count * len(nodes), joints))
        return _GpuCharacter(character, crowds, batches)

    def batches(self, t: float) -> list[MeshBatch | PreparedBatch]:
        """Every draw of the frame at time ``t``: GPU-animated characters dispatched, the rest sampled."""
        out: list[MeshBatch | PreparedBatch] = []
        animated = False
        for entry in self.characters:
            if not isinstance(entry, _GpuCharacter):
                out += entry.batches(t, self.stage.loop)
                continue
            character = entry.character
            for group, crowd in zip(character.groups, entry.crowds, strict=True):
                members = group.members
                playheads = character.time_offsets[members] + character.speeds[members] * t
                clip = group.clip
                crowd.update(wrap_playhead(playheads, clip.start, clip.end, self.stage.loop), barrier=False)
                animated = True
            out += entry.batches
        if animated:
            self.ctx.memory_barrier(draw_barriers(self.ctx))
        return out

    def release(self) -> None:
        """Free the crowds' and clips' GL objects (the renderer keeps its meshes)."""
        for entry in self.characters:
            if isinstance(entry, _GpuCharacter):
                for crowd in entry.crowds:
                    crowd.release()
        for clip in self.clips.values():
            clip.release()
        self.clips.clear()
