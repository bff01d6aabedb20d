"""One mesh on the GPU: vertex and index buffers, its textures, and per-instance buffers.

The buffers, the vertex array and the textures (base colour, emissive) are created once, and
the material's uniform values worked out once; each frame only the instance buffers are
written (their storage grows, keeping the same buffer objects, when a crowd gets bigger). An
instance is the top three rows of its affine model matrix (48 bytes; the last row is always
0, 0, 0, 1) and, in a buffer of its own, its tint: a compute pass writing the rows stores three
vec4s per instance, and GPU animation writes the tints once.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from player.animation.validation import FLOAT32_MAX
from player.errors import InvalidArgumentError, PlayerWarning
from player.loaders.model import MeshData
from player.maths.colour import linear_to_srgb, srgb_to_linear
from player.maths.transforms import to_gl
from player.rendering.winding import FRONT

if TYPE_CHECKING:
    import moderngl

#: Per-instance floats of the rows buffer: the model matrix's top three rows (it is affine; its
#: last row is 0, 0, 0, 1). The RGBA tints live in a buffer of their own, which GPU animation
#: writes once rather than every frame.
INSTANCE_FLOATS = 12
#: Largest |last row - (0, 0, 0, 1)| of a model matrix taken as affine.
AFFINE_TOLERANCE = 1e-9
#: How the rows buffer feeds the vertex shaders (``mesh.vert``, ``skinned.vert``).
INSTANCE_FORMAT = "4f 4f 4f/i"
INSTANCE_ATTRIBUTES = ("in_row0", "in_row1", "in_row2")
#: Texels per row of a joint palette texture (a multiple of 4: one matrix never wraps a row).
PALETTE_WIDTH = 1024
#: Texture units: base colour, joint palettes, morph targets, morph weights, emissive.
BASE_COLOR_UNIT, PALETTE_UNIT, MORPH_TARGETS_UNIT, MORPH_WEIGHTS_UNIT, EMISSIVE_UNIT = range(5)


ALPHA_MODES = ("OPAQUE", "MASK", "BLEND")
REPEAT, CLAMP_TO_EDGE, MIRRORED_REPEAT = 10497, 33071, 33648
#: glTF wrap enums → the shader's wrap codes.
WRAP_MODES = {REPEAT: 0, CLAMP_TO_EDGE: 1, MIRRORED_REPEAT: 2}
NEAREST, LINEAR = 9728, 9729


@dataclass(frozen=True, eq=False)
class PreparedBatch:
    """A draw whose ``count`` instance rows (and joint palettes of ``joint_count`` joints) the GPU
    already wrote into mesh ``mesh``'s buffers (see ``player.rendering.gpu_animation``)."""

    mesh: int
    count: int
    joint_count: int = 0
    #: Morph weights (count, T) when the mesh's nodes give their own (else the mesh's are used).
    morph_weights: np.ndarray | None = None
    #: How its triangles face on screen (``winding``: FRONT, MIRRORED or VARIES per instance).
    winding: int = FRONT
    #: Where its instances stand on average (world), to order blended draws; None: unknown.
    center: tuple[float, float, float] | None = None


def texture_filter(ctx: moderngl.Context, modes: tuple[int | None, int | None]) -> tuple[int, int]:
    """moderngl's (min, mag) filter for glTF's (magFilter, minFilter); trilinear when unset."""
    magnification, minification = modes
    minify = {
        NEAREST: ctx.NEAREST,
        LINEAR: ctx.LINEAR,
        9984: ctx.NEAREST_MIPMAP_NEAREST,
        9985: ctx.LINEAR_MIPMAP_NEAREST,
        9986: ctx.NEAREST_MIPMAP_LINEAR,
        9987: ctx.LINEAR_MIPMAP_LINEAR,
    }.get(minification, ctx.LINEAR_MIPMAP_LINEAR)
    magnify = ctx.NEAREST if magnification == NEAREST else ctx.LINEAR
    return minify, magnify


def texture_size_limit(ctx: moderngl.Context) -> int:
    """The largest texture width or height this GL allows (16384 on llvmpipe)."""
    return int(ctx.info["GL_MAX_TEXTURE_SIZE"])


def data_shape(ctx: moderngl.Context, texels: int, what: str) -> tuple[int, int]:
    """(width, rows) of a data texture for ``texels`` RGBA texels: rows of PALETTE_WIDTH, or as
    wide as the GL allows when that many rows would pass its texture size limit.

    The shaders read each texture's own width (``textureSize``). More texels than the largest
    texture holds raise ``InvalidArgumentError`` naming ``what`` (before, GL refused the
    texture and the mesh was silently not drawn).
    """
    limit = texture_size_limit(ctx)
    width = min(PALETTE_WIDTH, limit)
    rows = max(-(-int(texels) // width), 1)
    if rows > limit:
        width = limit
        rows = -(-int(texels) // width)
    if rows > limit:
        raise InvalidArgumentError(
            f"{what} need {texels} texels, more than this GL's largest texture ({limit}x{limit}) "
            "holds: draw fewer instances",
            field="count",
        )
    return width, rows


#: The texture format whose RGB is sRGB-encoded (decoded by GL when sampled); alpha is linear.
GL_SRGB8_ALPHA8 = 0x8C43


def _data_texture(ctx: moderngl.Context, texels: np.ndarray, what: str) -> moderngl.Texture:
    """An RGBA32F texture holding ``texels`` (K, 4) row by row (read by texelFetch)."""
    width, rows = data_shape(ctx, len(texels), what)
    data = np.zeros((rows * width, 4), dtype=np.float32)
    data[: len(texels)] = texels
    texture = ctx.texture((width, rows), 4, data.tobytes(), dtype="f4")
    texture.filter = (ctx.NEAREST, ctx.NEAREST)
    return texture


def fit_texture(image: np.ndarray, limit: int, name: str, what: str = "texture") -> np.ndarray:
    """``image`` (H, W, 4), scaled down (box filter, aspect kept) when a side is over ``limit``:
    GL refuses larger textures, and the mesh would draw black. Says so with a ``PlayerWarning``
    naming the mesh and ``what`` (``texture``, ``emissive texture``)."""
    height, width = image.shape[:2]
    if max(height, width) <= limit:
        return image
    from PIL import Image

    scale = limit / max(height, width)
    size = (max(1, min(limit, round(width * scale))), max(1, min(limit, round(height * scale))))
    warnings.warn(
        f"the {what} of mesh {name!r} is {width}x{height}, more than this GL's {limit}-texel "
        f"limit: drawn scaled to {size[0]}x{size[1]}",
        PlayerWarning,
        stacklevel=2,
    )
    # Averaged in linear light, as GL averages the mipmaps of the sRGB texture (averaged as
    # sRGB codes, a black and white checker of one-texel squares became 128 instead of 188);
    # a channel at a time, so that only one float plane of the large image exists at once.
    decode = (srgb_to_linear(np.arange(256) / 255.0), np.arange(256) / 255.0)  # colour, alpha
    scaled = np.empty((size[1], size[0], 4))
    for channel in range(4):
        plane = decode[channel == 3].astype(np.float32)[image[..., channel]]
        scaled[..., channel] = Image.fromarray(plane, "F").resize(size, Image.Resampling.BOX)
        del plane
    scaled[..., :3] = linear_to_srgb(scaled[..., :3])
    return np.round(np.clip(scaled, 0.0, 1.0) * 255.0).astype(np.uint8)


def image_texture(
    ctx: moderngl.Context,
    image: np.ndarray,
    wrap: tuple[int, int],
    modes: tuple[int | None, int | None],
    name: str,
    what: str,
) -> moderngl.Texture:
    """An sRGB RGBA8 texture of ``image`` (H, W, 4) uint8, mipmapped, with glTF's ``wrap``
    (wrapS, wrapT) and filter ``modes`` (magFilter, minFilter); scaled down first past the GL's
    size limit (``fit_texture``, its warning naming mesh ``name`` and ``what``)."""
    image = fit_texture(np.ascontiguousarray(image, dtype=np.uint8), texture_size_limit(ctx), name, what)
    # sRGB storage: GL decodes each texel to linear before filtering and mipmapping, as glTF
    # asks (decoded after filtering, a black/white checker seen from afar was 128 instead of
    # 188, the average of the light).
    texture = ctx.texture(
        (image.shape[1], image.shape[0]), 4, image.tobytes(), internal_format=GL_SRGB8_ALPHA8
    )
    try:
        texture.build_mipmaps()
        # GL repeats or clamps to the edge; mirrored repeat folds the coordinates into [0, 1]
        # in the shader and clamps here, so no filter reaches across the opposite edge.
        wrap_s, wrap_t = (int(mode) for mode in wrap)
        texture.repeat_x, texture.repeat_y = wrap_s == REPEAT, wrap_t == REPEAT
        texture.filter = texture_filter(ctx, modes)
    except BaseException:
        texture.release()
        raise
    return texture


#: Program variants by how a mesh emits light (``emission``): a factor alone, an emissive
#: texture at the base colour UVs, one at UVs of its own; the shaders' defines for each.
EMISSION_FACTOR, EMISSION_TEXTURE, EMISSION_OWN_UVS = range(3)
EMISSION_DEFINES = {
    EMISSION_FACTOR: (),
    EMISSION_TEXTURE: ("EMISSIVE_TEXTURE",),
    EMISSION_OWN_UVS: ("EMISSIVE_TEXTURE", "EMISSIVE_UV"),
}


def emission(mesh: MeshData) -> int:
    """Which program variant draws ``mesh``'s emitted light (``EMISSION_*``): only meshes with an
    emissive texture sample one, and only those whose texture reads UVs of its own
    (``MeshData.emissive_uvs``) interpolate a second set."""
    if getattr(mesh, "emissive_texture", None) is None:
        return EMISSION_FACTOR
    return EMISSION_TEXTURE if getattr(mesh, "emissive_uvs", None) is None else EMISSION_OWN_UVS


def skinned(mesh: MeshData) -> bool:
    """True for meshes with per-vertex joints and weights (drawn with GPU skinning)."""
    return getattr(mesh, "joints", None) is not None and getattr(mesh, "weights", None) is not None


def _shaped(mesh: MeshData, name: str, shape: str, rows: int | None, columns: tuple[int, ...]) -> None:
    """Refuse ``mesh.<name>`` unless it is ``rows`` (any when None) rows of ``columns`` numbers."""
    array = getattr(mesh, name, None)
    if array is None and name not in ("positions", "normals", "indices"):
        return
    array = np.asarray(array)
    if array.ndim != 2 or array.shape[1] not in columns or (rows is not None and len(array) != rows):
        raise InvalidArgumentError(
            f"mesh {mesh.name!r}: {name} must be {shape}, got shape {array.shape}", field=name
        )


def check_mesh(mesh: MeshData) -> None:
    """Refuse a ``MeshData`` the vertex buffers cannot take as it is (``InvalidArgumentError``
    naming the mesh and the field): built through the API with RGB colours (V, 3) it drew black,
    with an index past its vertices GL read beyond the buffer, and an RGB or float texture
    failed in moderngl or drew black."""
    _shaped(mesh, "positions", "(V, 3)", None, (3,))
    count = len(mesh.positions)
    _shaped(mesh, "normals", f"(V, 3) for its {count} vertices", count, (3,))
    _shaped(mesh, "colors", f"(V, 4) RGBA for its {count} vertices", count, (4,))
    _shaped(mesh, "uvs", f"(V, 2) for its {count} vertices", count, (2,))
    _shaped(mesh, "emissive_uvs", f"(V, 2) for its {count} vertices", count, (2,))
    _shaped(mesh, "indices", "(F, 3) triangles", None, (3,))
    indices = np.asarray(mesh.indices)
    if indices.size and (indices.dtype.kind not in "iu" or indices.min() < 0 or indices.max() >= count):
        raise InvalidArgumentError(
            f"mesh {mesh.name!r}: indices must be whole numbers 0..{count - 1} (its vertices), "
            f"got {indices.dtype} from {indices.min()} to {indices.max()}",
            field="indices",
        )
    for name in ("texture", "emissive_texture"):
        texture = getattr(mesh, name, None)
        if texture is not None and (
            np.asarray(texture).dtype != np.uint8 or np.ndim(texture) != 3 or np.shape(texture)[2] != 4
        ):
            raise InvalidArgumentError(
                f"mesh {mesh.name!r}: {name} must be (H, W, 4) uint8 RGBA, got "
                f"{np.asarray(texture).dtype} of shape {np.shape(texture)}",
                field=name,
            )
    emissive = getattr(mesh, "emissive", (0.0, 0.0, 0.0))
    try:
        light = np.asarray(emissive, dtype=np.float64)
    except (TypeError, ValueError):
        light = np.full(1, np.nan)
    if light.shape != (3,) or not (
        np.isfinite(light).all() and (light >= 0).all() and light.max() <= FLOAT32_MAX
    ):
        raise InvalidArgumentError(
            f"mesh {mesh.name!r}: emissive must be 3 numbers >= 0 (linear RGB) that float32 holds, "
            f"got {emissive!r}",
            field="emissive",
        )


def interleave(mesh: MeshData) -> np.ndarray:
    """Vertex data (V, 12) float32: position, normal, colour (RGBA, white if none), uv (0 if none)."""
    count = len(mesh.positions)
    colors = np.ones((count, 4), dtype=np.float32) if mesh.colors is None else mesh.colors
    uvs = np.zeros((count, 2), dtype=np.float32) if mesh.uvs is None else mesh.uvs
    return np.ascontiguousarray(
        np.concatenate([mesh.positions, mesh.normals, colors, uvs], axis=1), dtype=np.float32
    )


def instance_data(matrices: np.ndarray, tints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-instance rows (M, 12) and tints (M, 4), float32: each model matrix's top three rows.

    Raises ``InvalidArgumentError`` for a projective model matrix, which the rows cannot hold,
    and for one that float32 cannot hold (NaN, or beyond ±3.4e38: a time so far past a clip that
    linear or cycle_offset extrapolation carries a character there).
    """
    matrices = np.asarray(matrices)
    with np.errstate(over="ignore", invalid="ignore"):
        rows = np.ascontiguousarray(matrices[:, :3], dtype=np.float32).reshape(-1, INSTANCE_FLOATS)
    if not np.isfinite(rows).all():
        raise InvalidArgumentError(
            "instance transforms are not finite in float32 (NaN, or beyond ±3.4e38: a time so far "
            "past a clip that its extrapolation moves a character out of range)",
            field="matrices",
        )
    last = np.abs(matrices[:, 3] - (0.0, 0.0, 0.0, 1.0)).max(initial=0.0)
    if not last <= AFFINE_TOLERANCE:
        raise InvalidArgumentError(
            f"instance model matrices must be affine (last row 0, 0, 0, 1); off by {last:.3g}",
            field="matrices",
        )
    return rows, np.ascontiguousarray(tints, dtype=np.float32)


class GpuMesh:
    """A mesh uploaded once, drawn instanced; ``draw`` writes the frame's instances and renders."""

    def __init__(
        self, ctx: moderngl.Context, program: moderngl.Program, mesh: MeshData, capacity: int = 64
    ) -> None:
        self.ctx = ctx
        self.mesh = mesh
        self.program = program
        self.vertices = self.indices = self.instances = self.tints = self.vao = None
        self.influences = self.palette = self.texture = self.emissive_texture = None
        self.emissive_uvs = None
        self.morph_targets = self.morph_weights = None
        #: The material's (uniform, value) pairs, worked out on the first draw (``bind_material``).
        self.material: list[tuple[moderngl.Uniform, object]] | None = None
        self.morph_count = 0
        self.skinned = skinned(mesh)
        self.capacity = max(int(capacity), 1)
        #: Counts replacements of the instance buffers' contents (growing them, CPU rows), so
        #: GPU animation, which writes the tints once, knows when to write them again.
        self.rows_version = 0
        check_mesh(mesh)
        try:  # a failure part way (e.g. a texture too large for the driver) frees what was made
            self._upload(ctx, program, mesh)
        except BaseException:
            self.release()
            raise

    def _upload(self, ctx: moderngl.Context, program: moderngl.Program, mesh: MeshData) -> None:
        """Create the buffers, the vertex array and the textures."""
        self.vertices = ctx.buffer(interleave(mesh).tobytes())
        self.indices = ctx.buffer(np.ascontiguousarray(mesh.indices, dtype=np.uint32).tobytes())
        self.instances = ctx.buffer(reserve=self.capacity * INSTANCE_FLOATS * 4, dynamic=True)
        self.tints = ctx.buffer(reserve=self.capacity * 16, dynamic=True)
        content = [
            (self.vertices, "3f 3f 4f 2f", "in_position", "in_normal", "in_color", "in_uv"),
            (self.instances, INSTANCE_FORMAT, *INSTANCE_ATTRIBUTES),
            (self.tints, "4f/i", "in_tint"),
        ]
        if self.skinned:
            influences = np.zeros(len(mesh.positions), dtype=[("joints", "<u4", 4), ("weights", "<f4", 4)])
            influences["joints"], influences["weights"] = mesh.joints, mesh.weights
            self.influences = ctx.buffer(influences.tobytes())
            content.append((self.influences, "4u4 4f", "in_joints", "in_weights"))
        variant = emission(mesh)
        if "u_emissive" in program and (
            ("u_emissive_texture" in program) != (variant != EMISSION_FACTOR)
            or ("in_emissive_uv" in program) != (variant == EMISSION_OWN_UVS)
        ):  # (a program without u_emissive, e.g. a vertex shader alone, draws no emission)
            defines = " and ".join(EMISSION_DEFINES[variant]) or "neither EMISSIVE_TEXTURE nor EMISSIVE_UV"
            raise InvalidArgumentError(
                f"mesh {mesh.name!r} needs the mesh program with {defines} for its emission "
                "(Renderer.program_for)",
                field="emissive_texture" if variant != EMISSION_OWN_UVS else "emissive_uvs",
            )
        if variant == EMISSION_OWN_UVS:  # else an emissive texture reads in_uv
            own = np.ascontiguousarray(mesh.emissive_uvs, dtype=np.float32)
            self.emissive_uvs = ctx.buffer(own.tobytes())
            content.append((self.emissive_uvs, "2f", "in_emissive_uv"))
        self.vao = ctx.vertex_array(program, content, index_buffer=self.indices, index_element_size=4)
        targets = getattr(mesh, "morph_positions", None)
        if targets is not None and len(targets):
            self.morph_count = len(targets)
            normals = getattr(mesh, "morph_normals", None)
            normals = np.zeros_like(targets) if normals is None else normals
            texels = np.zeros((len(mesh.positions), self.morph_count, 2, 4), dtype=np.float32)
            texels[..., 0, :3] = np.swapaxes(targets, 0, 1)
            texels[..., 1, :3] = np.swapaxes(normals, 0, 1)
            self.morph_targets = _data_texture(
                ctx, texels.reshape(-1, 4), f"the morph targets of mesh {mesh.name!r}"
            )
        if mesh.texture is not None:
            self.texture = image_texture(
                ctx,
                mesh.texture,
                getattr(mesh, "texture_wrap", (REPEAT, REPEAT)),
                getattr(mesh, "texture_filter", (None, None)),
                mesh.name,
                "texture",
            )
        if getattr(mesh, "emissive_texture", None) is not None:
            self.emissive_texture = image_texture(
                ctx,
                mesh.emissive_texture,
                getattr(mesh, "emissive_wrap", (REPEAT, REPEAT)),
                getattr(mesh, "emissive_filter", (None, None)),
                mesh.name,
                "emissive texture",
            )

    def _material_uniforms(self) -> list[tuple[moderngl.Uniform, object]]:
        """This mesh's material as (uniform, value) pairs: base colour, alpha mode, texture wrap,
        emission, shading and morph count, and the texture units it samples."""
        mesh, program = self.mesh, self.program
        wrap = getattr(mesh, "texture_wrap", (REPEAT, REPEAT))
        # Flat normals made at rest cannot follow a deforming mesh: the shader takes each
        # pixel's face normal instead (``MeshData.flat_normals``).
        deforms = self.morph_count > 0 or self.skinned
        values: dict[str, object] = {
            "u_base_color": tuple(float(c) for c in mesh.base_color),  # linear (glTF)
            "u_alpha_mode": ALPHA_MODES.index(getattr(mesh, "alpha_mode", "OPAQUE")),
            "u_alpha_cutoff": float(getattr(mesh, "alpha_cutoff", 0.5)),
            "u_wrap": tuple(WRAP_MODES.get(int(mode), 0) for mode in wrap),
            "u_flat_shading": bool(getattr(mesh, "flat_normals", False) and deforms),
            "u_morph_count": self.morph_count,
            "u_has_texture": self.texture is not None,
            "u_emissive": tuple(float(c) for c in getattr(mesh, "emissive", (0.0, 0.0, 0.0))),  # linear
        }
        if self.texture is not None:
            values["u_texture"] = BASE_COLOR_UNIT
        if self.emissive_texture is not None:
            values["u_emissive_texture"] = EMISSIVE_UNIT
            emissive_wrap = getattr(mesh, "emissive_wrap", (REPEAT, REPEAT))
            values["u_emissive_wrap"] = tuple(WRAP_MODES.get(int(mode), 0) for mode in emissive_wrap)
        if self.morph_count:
            values["u_morph_targets"] = MORPH_TARGETS_UNIT
        return [(program[name], value) for name, value in values.items()]

    def _write_texels(self, name: str, texels: np.ndarray, unit: int) -> None:
        """Write ``texels`` (K, 4) into the data texture attribute ``name`` and bind it to ``unit``.

        The texture is made once and re-made only when more rows are needed than it has.
        """
        texture = self._data_texture_for(name, len(texels))
        width = texture.width
        rows = max(-(-len(texels) // width), 1)  # only the rows in use: the texture may be larger
        data = np.zeros((rows * width, 4), dtype=np.float32)
        data[: len(texels)] = texels
        texture.write(data.tobytes(), viewport=(0, 0, width, rows))
        texture.use(unit)

    def _data_texture_for(self, name: str, texels: int) -> moderngl.Texture:
        """Data texture attribute ``name``, (re)made only when it cannot hold ``texels`` texels."""
        what = {"palette": "the joint palettes", "morph_weights": "the morph weights"}[name]
        width, rows = data_shape(self.ctx, texels, f"{what} of mesh {self.mesh.name!r}")
        texture = getattr(self, name)
        if texture is None or texture.width * texture.height < texels or texture.width != width:
            if texture is not None:
                texture.release()
            texture = _data_texture(self.ctx, np.zeros((width * rows, 4), dtype=np.float32), what)
            setattr(self, name, texture)
        return texture

    def _upload_morph_weights(self, count: int, weights: np.ndarray | None) -> None:
        """Each instance's morph weights (M, T); the mesh's default weights where none are given."""
        if weights is None:
            default = getattr(self.mesh, "morph_weights", None)
            default = np.zeros(self.morph_count) if default is None else default
            weights = np.broadcast_to(default, (count, self.morph_count))
        texels = np.zeros((count * self.morph_count, 4), dtype=np.float32)
        texels[:, 0] = np.asarray(weights, dtype=np.float32).reshape(-1)
        self._write_texels("morph_weights", texels, MORPH_WEIGHTS_UNIT)
        self.program["u_morph_weights"].value = MORPH_WEIGHTS_UNIT

    def _upload_palette(self, palette: np.ndarray) -> None:
        """Write every instance's joint matrices (M, J, 4, 4): each is 4 texels (its columns)."""
        self._write_texels("palette", to_gl(palette).reshape(-1, 4), PALETTE_UNIT)
        self._palette_uniforms(palette.shape[1])

    def _palette_uniforms(self, joint_count: int) -> None:
        """Point the skinned shader at the palette texture (unit 1) of ``joint_count`` joints."""
        self.palette.use(PALETTE_UNIT)
        self.program["u_palette"].value = PALETTE_UNIT
        self.program["u_joint_count"].value = joint_count

    def reserve(self, count: int) -> None:
        """Make the instance buffer hold at least ``count`` rows (the buffer object stays the same)."""
        if count > self.capacity:
            self.capacity = max(int(count), self.capacity * 2)
            self.instances.orphan(self.capacity * INSTANCE_FLOATS * 4)
            self.tints.orphan(self.capacity * 16)
            self.rows_version += 1

    def reserve_palette(self, matrices: int) -> moderngl.Texture:
        """The palette texture, (re)made to hold at least ``matrices`` joint matrices."""
        return self._data_texture_for("palette", int(matrices) * 4)

    def draw_prepared(
        self, count: int, joint_count: int = 0, morph_weights: np.ndarray | None = None
    ) -> None:
        """Draw ``count`` instances whose rows (and palettes) are already in this mesh's buffers,
        with ``morph_weights`` (count, T) if given, else the mesh's own."""
        if count == 0:
            return
        if count > self.capacity or (self.skinned and (not joint_count or self.palette is None)):
            raise InvalidArgumentError(
                f"mesh {self.mesh.name!r} holds no prepared rows for {count} instances"
            )
        if self.skinned:
            self._palette_uniforms(joint_count)
        self._render(count, morph_weights)

    def draw(
        self,
        matrices: np.ndarray,
        tints: np.ndarray,
        palette: np.ndarray | None = None,
        morph_weights: np.ndarray | None = None,
    ) -> None:
        """Draw every instance in one call (``matrices`` (M, 4, 4), ``tints`` (M, 4) linear).

        Skinned meshes also take each instance's joint matrices ``palette`` (M, J, 4, 4); meshes
        with morph targets take ``morph_weights`` (M, T) (default: the mesh's own weights).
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
        rows, row_tints = instance_data(matrices, tints)
        self.reserve(count)
        self.instances.write(rows.tobytes())
        self.tints.write(row_tints.tobytes())
        self.rows_version += 1
        self._render(count, morph_weights)

    def bind_material(self) -> None:
        """Set this mesh's material uniforms and bind its textures: what every draw of it needs
        first (a renderer drawing it once per instance sets them once, as ``render_bench`` does).
        The values are worked out on the first call and only written after that."""
        if self.material is None:
            self.material = self._material_uniforms()
        for uniform, value in self.material:
            uniform.value = value
        if self.texture is not None:
            self.texture.use(BASE_COLOR_UNIT)
        if self.emissive_texture is not None:
            self.emissive_texture.use(EMISSIVE_UNIT)
        if self.morph_count:
            self.morph_targets.use(MORPH_TARGETS_UNIT)

    def _render(self, count: int, morph_weights: np.ndarray | None) -> None:
        """Set the material and morph uniforms and draw ``count`` instances from the buffers."""
        self.bind_material()
        if self.morph_count:
            self._upload_morph_weights(count, morph_weights)
        self.vao.render(instances=count)

    def release(self) -> None:
        """Free the GL objects (the vertex array first; calling it again does nothing)."""
        for obj in (
            self.vao,
            self.vertices,
            self.indices,
            self.instances,
            self.tints,
            self.texture,
            self.emissive_texture,
            self.emissive_uvs,
            self.influences,
            self.palette,
            self.morph_targets,
            self.morph_weights,
        ):
            if obj is not None:
                obj.release()
