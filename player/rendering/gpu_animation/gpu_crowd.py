"""``GpuCrowd``: N instances of one ``GpuClip`` animated per frame, written into meshes on the GPU.

A crowd owns the per-instance buffers (clip times, pose, world matrices, placement, tints,
slots) and, per mesh it feeds (a ``MeshTarget``), the node and joint tables; ``update`` uploads
the N times and dispatches the animate, rows and palette passes. Its inputs are checked here,
where they enter, so the shader never sees a malformed array; ``read_*`` copy results back.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from player.animation.clip import ROTATION, SCALE, TRANSLATION
from player.animation.pose import Pose
from player.animation.skinning import Skin
from player.animation.validation import as_float_array
from player.errors import InvalidArgumentError, TimeRangeError
from player.maths.transforms import to_gl
from player.rendering.gpu_animation.animate_source import ROWS_FIRST, Outputs
from player.rendering.gpu_animation.compute import (
    JOINTS,
    MESH_NODES,
    PLACEMENT,
    POSE,
    ROWS,
    SLOTS,
    TIMES,
    TINTS,
    WORLD,
    dispatch,
    draw_barriers,
    set_uniforms,
)
from player.rendering.gpu_animation.gpu_clip import GpuClip
from player.rendering.gpu_mesh import INSTANCE_FLOATS, GpuMesh

if TYPE_CHECKING:
    import moderngl

#: Bytes per stored world matrix: its top three rows (affine; the last row is 0, 0, 0, 1).
WORLD_BYTES = 48
JOINT_DTYPE = np.dtype([("node", "<i4", 4), ("inverse_bind", "<f4", 16)])


@dataclass(eq=False)
class MeshTarget:
    """Where a crowd writes one mesh's instance rows (and, skinned, its joint palette)."""

    mesh: GpuMesh
    nodes: np.ndarray
    node_buffer: moderngl.Buffer
    joint_count: int = 0
    mesh_node: int = -1
    joint_buffer: moderngl.Buffer | None = None
    #: The mesh's ``rows_version`` when this crowd last wrote its rows' tints (-1: never).
    tinted: int = -1
    #: A skinned mesh's rows are the placements alone (glTF ignores its node's transform; its
    #: palette moves it): the ``rows_version`` when they were last written (-1: never).
    placed: int = -1


def _drawn_at(targets: list[MeshTarget]) -> tuple[tuple[int, ...], ...]:
    """Per mesh, the nodes it is drawn at: the key of the generated passes that write its rows."""
    return tuple(tuple(int(n) for n in target.nodes) for target in targets)


def _int_array(values: object, field: str) -> np.ndarray:
    """A 1-D integer array (bools and fractions refused)."""
    array = np.asarray(values)
    if array.dtype.kind not in "iu" or array.ndim != 1:
        raise InvalidArgumentError(f"{field} must be a 1-D array of integers", field=field)
    return array.astype(np.int64)


def _float_array(values: object, shape: tuple[int, ...], field: str) -> np.ndarray:
    """A finite float64 array of exactly ``shape`` (``as_float_array``'s checks: real numbers,
    no masked entries)."""
    array = as_float_array(values, field)
    if array.shape != shape:
        raise InvalidArgumentError(f"{field} must have shape {shape}, got {array.shape}", field=field)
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
        if not np.all(placement[:, 3] == (0.0, 0.0, 0.0, 1.0)):
            raise InvalidArgumentError(
                "placement matrices must be affine (last row 0, 0, 0, 1): instance rows hold no other",
                field="placement",
            )
        tints = _float_array(tints, (self.count, 4), "tints")
        self.slot_count = self.count if slot_count is None else int(slot_count)
        slots = self._checked_slots(np.arange(self.count) if slots is None else slots)
        ctx = self.ctx
        self.targets: list[MeshTarget] = []
        self._written = {"pose": True, "world": True}  # which buffers hold the last update's values
        self._planned: tuple | None = None  # (key, _plan()'s result)
        self.times = self.pose = self.world = self.placement = self.tints = self.slots = None
        try:  # a failure part way (out of GPU memory) frees what was made
            self.times = ctx.buffer(reserve=self.count * 8, dynamic=True)  # float64
            self.pose = ctx.buffer(reserve=self.count * max(clip.lane_count, 1) * 16)
            self.world = ctx.buffer(reserve=self.count * clip.node_count * WORLD_BYTES)
            self.placement = ctx.buffer(to_gl(placement).tobytes())
            self.tints = ctx.buffer(tints.astype(np.float32).tobytes())
            self.slots = ctx.buffer(slots.astype(np.int32).tobytes())
        except BaseException:
            self.release()
            raise

    def _checked_slots(self, slots: object) -> np.ndarray:
        """``slots`` as N distinct integers in 0 .. slot_count - 1, else ``InvalidArgumentError``."""
        slots = _int_array(slots, "slots")
        if len(slots) != self.count or len(np.unique(slots)) != self.count:
            raise InvalidArgumentError(f"slots must be {self.count} distinct integers", field="slots")
        if slots.min() < 0 or slots.max() >= self.slot_count:
            raise InvalidArgumentError(f"slots must lie in 0 .. {self.slot_count - 1}", field="slots")
        return slots

    def set_slots(self, slots: object) -> None:
        """Draw instance i as row ``slots[i]`` from the next update on (a new draw order, e.g.
        farthest first for blending): the slots are written, and the rows' tints again then."""
        slots = self._checked_slots(slots)
        self.slots.write(slots.astype(np.int32).tobytes())
        for target in self.targets:
            target.tinted = target.placed = -1  # stale: the next update writes them at the new slots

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
        try:
            if mesh.skinned:
                self._add_skin(target, skin, rows)
        except BaseException:  # e.g. a skinned mesh without its Skin: free the node table again
            _release_target(target)
            raise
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
        target.joint_count = skin.joint_count + 1  # the palette's last matrix: the mesh node's
        target.mesh_node = int(target.nodes[0])
        target.joint_buffer = self.ctx.buffer(joints.tobytes())
        target.mesh.reserve_palette(rows * target.joint_count)

    def update(self, times: object, barrier: bool = True) -> None:
        """Animate every instance at its clip time (``times`` (N,), already wrapped) on the GPU.

        Writes the times (the only upload), dispatches the passes and, with ``barrier``, makes
        their results visible to vertex fetches, texture reads and buffer reads. The ANIMATE
        pass writes the first ``clip.direct_rows`` meshes' rows itself, and the world matrices
        unless those rows are all there is to write (no rows or palette pass reads them, and
        ``read_world`` then animates them again); ``read_pose`` likewise.
        """
        times = _float_array(times, (self.count,), "times")
        # Uploaded and mapped in float64: only what the float32 values can hold limits the times.
        earliest, latest = (float(times.min()), float(times.max())) if times.size else (0.0, 0.0)
        low, high = self.clip.drawable_times
        if not (low <= earliest and latest <= high):
            reason = (
                "times too far outside the keys for the GPU path: its float32 extrapolation holds "
                f"from {low:g} to {high:g} s (values within ±1.7e38, turns under 2**52 radians)"
            )
            raise TimeRangeError(reason).at(times)
        self.times.write(times.astype(np.float64))  # mapped in double precision (map_time)
        direct, later, skinned, outputs = self._plan()
        for target in self.targets:
            if target.tinted != target.mesh.rows_version:
                self._write_tints(target)
            if target.joint_count and target.placed != target.mesh.rows_version:
                self._write_placements(target)
        if direct:
            self.placement.bind_to_storage_buffer(PLACEMENT)
            self.slots.bind_to_storage_buffer(SLOTS)
            for index, target in enumerate(direct):
                target.mesh.instances.bind_to_storage_buffer(ROWS_FIRST + index)
        self._animate(outputs)
        self._written = {"pose": not self.clip.generated, "world": outputs.world}
        if later or skinned:
            self.ctx.memory_barrier(self.ctx.SHADER_STORAGE_BARRIER_BIT)
            for batch in self._rows_batches(later):
                self._write_rows(batch)
            for target in self.targets:
                if target.joint_count:
                    self._write_palette(target)
        if barrier:
            self.ctx.memory_barrier(draw_barriers(self.ctx))

    def prepare(self) -> None:
        """Compile the passes ``update`` will run with the meshes added so far (else the first
        update does): a shader the driver refuses then fails here."""
        _, later, skinned, outputs = self._plan()
        self.clip.animate_program(outputs)
        for batch in self._rows_batches(later):
            if self.clip.rows_batch:
                self.clip.rows_program(_drawn_at(batch))
            else:
                self.clip.pass_program("ROWS")
        if self.targets:
            self.clip.pass_program("TINTS")
        if skinned:
            self.clip.pass_program("PALETTE")
            self.clip.pass_program("ROWS")  # the placements as rows

    def _plan(self) -> tuple[list[MeshTarget], list[MeshTarget], bool, Outputs]:
        """Which meshes the ANIMATE pass writes, which a rows pass, whether any is skinned, and the
        pass's outputs; worked out again only when meshes are added or the limit changes."""
        key = (len(self.targets), self.clip.direct_rows)
        if self._planned is None or self._planned[0] != key:
            animated = [t for t in self.targets if not t.joint_count]  # skinned rows: placements
            direct = animated[: self.clip.direct_rows]
            later = animated[len(direct) :]
            skinned = any(t.joint_count for t in self.targets)
            world = not self.clip.generated or not self.targets or bool(later) or skinned
            rows = _drawn_at(direct)
            self._planned = (key, (direct, later, skinned, Outputs(pose=False, world=world, rows=rows)))
        return self._planned[1]

    def _animate(self, outputs: Outputs) -> None:
        """Dispatch the ANIMATE pass writing ``outputs`` at the times in the times buffer."""
        clip = self.clip
        program = clip.animate_program(outputs)
        clip.bind()
        self.times.bind_to_storage_buffer(TIMES)
        self.pose.bind_to_storage_buffer(POSE)
        self.world.bind_to_storage_buffer(WORLD)
        set_uniforms(
            program, u_count=self.count, u_channel_count=clip.lane_count, u_node_count=clip.node_count
        )
        dispatch(program, self.count)

    def _recorded(self, output: str) -> None:
        """Make sure the pose and world buffers hold the last update's ``output`` (re-animating)."""
        if self._written[output]:
            return
        self._animate(Outputs(pose=True, world=True))
        self.ctx.memory_barrier(draw_barriers(self.ctx))
        self._written = {"pose": True, "world": True}

    def _rows_batches(self, targets: list[MeshTarget]) -> list[list[MeshTarget]]:
        """Meshes written together by one rows pass: ``clip.rows_batch`` at a time, or one each."""
        size = max(self.clip.rows_batch, 1)
        return [targets[start : start + size] for start in range(0, len(targets), size)]

    def _write_rows(self, batch: list[MeshTarget]) -> None:
        """Dispatch a rows pass into the meshes' instance buffers (generated for several, or loop)."""
        if self.clip.rows_batch:  # the world matrices are still bound from the ANIMATE pass
            self.placement.bind_to_storage_buffer(PLACEMENT)
            self.slots.bind_to_storage_buffer(SLOTS)
            for index, target in enumerate(batch):
                target.mesh.instances.bind_to_storage_buffer(ROWS_FIRST + index)
            program = self.clip.rows_program(_drawn_at(batch))
            set_uniforms(program, u_count=self.count)
            dispatch(program, self.count)
            return
        (target,) = batch
        self._loop_rows(target, placement_only=False)

    def _write_placements(self, target: MeshTarget) -> None:
        """The placements alone as a skinned mesh's rows (they change only with the slots or a
        new buffer)."""
        self._loop_rows(target, placement_only=True)
        target.placed = target.mesh.rows_version

    def _loop_rows(self, target: MeshTarget, placement_only: bool) -> None:
        """Dispatch the loop rows pass into ``target``'s instance buffer: placement × world of
        its nodes, or the placement alone."""
        self.placement.bind_to_storage_buffer(PLACEMENT)
        self.slots.bind_to_storage_buffer(SLOTS)
        target.node_buffer.bind_to_storage_buffer(MESH_NODES)
        target.mesh.instances.bind_to_storage_buffer(ROWS)
        program = self.clip.pass_program("ROWS")
        set_uniforms(
            program,
            u_count=self.count,
            u_node_count=self.clip.node_count,
            u_mesh_node_count=len(target.nodes),
            u_placement_only=int(placement_only),
        )
        dispatch(program, self.count * len(target.nodes))

    def _write_tints(self, target: MeshTarget) -> None:
        """Dispatch the TINTS pass: the tints of the mesh's rows (they do not change)."""
        program = self.clip.pass_program("TINTS")
        self.tints.bind_to_storage_buffer(TINTS)
        self.slots.bind_to_storage_buffer(SLOTS)
        target.mesh.tints.bind_to_storage_buffer(ROWS)
        set_uniforms(program, u_count=self.count, u_mesh_node_count=len(target.nodes))
        dispatch(program, self.count * len(target.nodes))
        target.tinted = target.mesh.rows_version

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
        )
        dispatch(program, self.count * target.joint_count)

    def read_world(self) -> np.ndarray:
        """World matrices (N, nodes, 4, 4) float64 of the last update (skeleton space, no placement)."""
        self._recorded("world")
        shape = (self.count, self.clip.node_count)
        rows = np.frombuffer(self.world.read(), dtype=np.float32).reshape(*shape, 3, 4)
        world = np.zeros((*shape, 4, 4))
        world[..., :3, :] = rows
        world[..., 3, 3] = 1.0
        return world

    def read_pose(self) -> Pose:
        """The last update's channel values as a ``Pose`` (rows and columns in track order)."""
        self._recorded("pose")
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
        matrices = np.zeros((rows, 4, 4))
        matrices[:, :3] = data.reshape(rows, 3, 4)
        matrices[:, 3, 3] = 1.0
        tints = np.frombuffer(target.mesh.tints.read(rows * 16), dtype=np.float32).reshape(rows, 4)
        return matrices, tints.astype(np.float64)

    def read_palette(self, target: MeshTarget) -> np.ndarray:
        """A skinned mesh's joint palette (M, J, 4, 4) float64 as the palette texture holds it."""
        texels = np.frombuffer(target.mesh.palette.read(), dtype=np.float32).reshape(-1, 4)
        count = self.slot_count * target.joint_count
        matrices = texels[: count * 4].reshape(self.slot_count, target.joint_count, 4, 4)
        return np.swapaxes(matrices, -1, -2).astype(np.float64)

    def release(self) -> None:
        """Free the GL objects this crowd made (not the clip's, nor the meshes'); again: nothing."""
        for obj in (self.times, self.pose, self.world, self.placement, self.tints, self.slots):
            if obj is not None:
                obj.release()
        for target in self.targets:
            _release_target(target)


def _release_target(target: MeshTarget) -> None:
    """Free the node and joint tables a crowd made for one mesh."""
    target.node_buffer.release()
    if target.joint_buffer is not None:
        target.joint_buffer.release()
