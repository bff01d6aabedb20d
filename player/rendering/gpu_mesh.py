"""One mesh on the GPU: vertex and index buffers, a texture, and a per-instance buffer.

The buffers and the vertex array are created once; each frame only the instance buffer is
written (its storage grows, keeping the same buffer object, when a crowd gets bigger).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from player.errors import InvalidArgumentError
from player.loaders.model import MeshData
from player.maths.transforms import to_gl

if TYPE_CHECKING:
    import moderngl

#: Per-instance floats: a column-major mat4 and an RGBA tint.
INSTANCE_FLOATS = 20
#: Texels per row of a joint palette texture (a multiple of 4: one matrix never wraps a row).
PALETTE_WIDTH = 1024


def skinned(mesh: MeshData) -> bool:
    """True for meshes with per-vertex joints and weights (drawn with GPU skinning)."""
    return getattr(mesh, "joints", None) is not None and getattr(mesh, "weights", None) is not None


def interleave(mesh: MeshData) -> np.ndarray:
    """Vertex data (V, 12) float32: position, normal, colour (RGBA, white if none), uv (0 if none)."""
    count = len(mesh.positions)
    colors = np.ones((count, 4), dtype=np.float32) if mesh.colors is None else mesh.colors
    uvs = np.zeros((count, 2), dtype=np.float32) if mesh.uvs is None else mesh.uvs
    return np.ascontiguousarray(
        np.concatenate([mesh.positions, mesh.normals, colors, uvs], axis=1), dtype=np.float32
    )


def instance_data(matrices: np.ndarray, tints: np.ndarray) -> np.ndarray:
    """Per-instance rows (M, 20) float32: the model matrix column-major, then the tint."""
    return np.concatenate([to_gl(matrices).reshape(-1, 16), np.asarray(tints, dtype=np.float32)], axis=1)


class GpuMesh:
    """A mesh uploaded once, drawn instanced; ``draw`` writes the frame's instances and renders."""

    def __init__(
        self, ctx: moderngl.Context, program: moderngl.Program, mesh: MeshData, capacity: int = 64
    ) -> None:
        self.ctx = ctx
        self.mesh = mesh
        self.program = program
        self.vertices = ctx.buffer(interleave(mesh).tobytes())
        self.indices = ctx.buffer(np.ascontiguousarray(mesh.indices, dtype=np.uint32).tobytes())
        self.capacity = max(int(capacity), 1)
        self.instances = ctx.buffer(reserve=self.capacity * INSTANCE_FLOATS * 4, dynamic=True)
        content = [
            (self.vertices, "3f 3f 4f 2f", "in_position", "in_normal", "in_color", "in_uv"),
            (self.instances, "16f 4f/i", "in_model", "in_tint"),
        ]
        self.influences = self.palette = None
        self.skinned = skinned(mesh)
        if self.skinned:
            influences = np.zeros(len(mesh.positions), dtype=[("joints", "<u4", 4), ("weights", "<f4", 4)])
            influences["joints"], influences["weights"] = mesh.joints, mesh.weights
            self.influences = ctx.buffer(influences.tobytes())
            content.append((self.influences, "4u4 4f", "in_joints", "in_weights"))
        self.vao = ctx.vertex_array(program, content, index_buffer=self.indices, index_element_size=4)
        self.texture = None
        if mesh.texture is not None:
            image = np.ascontiguousarray(mesh.texture, dtype=np.uint8)
            self.texture = ctx.texture((image.shape[1], image.shape[0]), 4, image.tobytes())
            self.texture.build_mipmaps()
            self.texture.repeat_x = self.texture.repeat_y = True

    def _upload_palette(self, palette: np.ndarray) -> None:
        """Write every instance's joint matrices (M, J, 4, 4) into the palette texture.

        Each matrix is 4 RGBA32F texels (its columns); the texture grows (is re-made) only when
        a bigger crowd needs more rows.
        """
        joints = palette.shape[1]
        texels = to_gl(palette).reshape(-1, 4)
        rows = -(-len(texels) // PALETTE_WIDTH)
        if self.palette is None or self.palette.height < rows:
            if self.palette is not None:
                self.palette.release()
            self.palette = self.ctx.texture((PALETTE_WIDTH, max(rows, 1)), 4, dtype="f4")
            self.palette.filter = (self.ctx.NEAREST, self.ctx.NEAREST)
        data = np.zeros((rows * PALETTE_WIDTH, 4), dtype=np.float32)
        data[: len(texels)] = texels
        self.palette.write(data.tobytes(), viewport=(0, 0, PALETTE_WIDTH, rows))
        self.palette.use(1)
        self.program["u_palette"].value = 1
        self.program["u_joint_count"].value = joints
        self.program["u_palette_width"].value = PALETTE_WIDTH

    def draw(self, matrices: np.ndarray, tints: np.ndarray, palette: np.ndarray | None = None) -> None:
        """Draw every instance in one call (``matrices`` (M, 4, 4), ``tints`` (M, 4) linear).

        Skinned meshes also take each instance's joint matrices ``palette`` (M, J, 4, 4).
        """
        count = len(matrices)
        if count == 0:
            return
        if self.skinned:
            if palette is None or len(palette) != count:
                raise InvalidArgumentError(
                    f"skinned mesh {self.mesh.name!r} needs one joint palette per instance"
                )
            self._upload_palette(palette)
        data = instance_data(matrices, tints)
        if count > self.capacity:
            self.capacity = max(count, self.capacity * 2)
            self.instances.orphan(self.capacity * INSTANCE_FLOATS * 4)
        self.instances.write(data.tobytes())
        self.program["u_base_color"].value = tuple(float(c) for c in self.mesh.base_color)  # linear (glTF)
        self.program["u_has_texture"].value = self.texture is not None
        if self.texture is not None:
            self.texture.use(0)
            self.program["u_texture"].value = 0
        self.vao.render(instances=count)

    def release(self) -> None:
        """Free the GL objects."""
        for obj in (
            self.vao,
            self.vertices,
            self.indices,
            self.instances,
            self.texture,
            self.influences,
            self.palette,
        ):
            if obj is not None:
                obj.release()
