"""glTF mesh primitives as ``MeshData``: float32 attributes, uint32 triangles, base colour.

Rules: each primitive is one ``MeshData`` named after its mesh (``mesh{m}`` when unnamed; with
``.{p}`` appended when the mesh has several primitives). ``TRIANGLES`` (the default mode)
are used as they are, ``TRIANGLE_STRIP`` and ``TRIANGLE_FAN`` are converted to triangles with
the spec's winding; ``POINTS`` and ``LINE*`` primitives are skipped (listed in ``skipped``),
not an error, since the renderer draws triangles only. Without ``indices`` the vertices are
taken in order. Missing normals are computed (area-weighted face normals summed per vertex).
``COLOR_0`` becomes RGBA in [0, 1] (VEC3 gets alpha 1; float colours are clamped). The
texture is the material's ``baseColorTexture`` decoded with Pillow to RGBA uint8 (rows top
first, as glTF's UV origin is the top left); the UVs are the ``TEXCOORD_n`` set it names.
``JOINTS_0``/``WEIGHTS_0`` are decoded by ``skins.vertex_influences`` (see its rules).
"""

from __future__ import annotations

import io
import warnings
from dataclasses import dataclass, field

import numpy as np

from player.loaders.gltf.accessors import (
    BYTE,
    FLOAT_ONLY,
    NORMALIZED_SIGNED,
    NORMALIZED_UNSIGNED,
    SHORT,
    UNSIGNED_BYTE,
    UNSIGNED_INTEGERS,
    UNSIGNED_SHORT,
    Format,
    buffer_view_range,
    read_accessor,
)
from player.loaders.gltf.container import GltfDocument, JsonObject, decode_data_uri
from player.loaders.gltf.skins import vertex_influences
from player.loaders.model import MeshData

POINTS, LINES, LINE_LOOP, LINE_STRIP, TRIANGLES, TRIANGLE_STRIP, TRIANGLE_FAN = range(7)
SKIPPED_MODES = {POINTS: "POINTS", LINES: "LINES", LINE_LOOP: "LINE_LOOP", LINE_STRIP: "LINE_STRIP"}
#: Every 1- and 2-byte integer format, normalized or not (KHR_mesh_quantization), and FLOAT.
QUANTIZED: tuple[Format, ...] = FLOAT_ONLY + tuple(
    (component, normalized)
    for component in (BYTE, UNSIGNED_BYTE, SHORT, UNSIGNED_SHORT)
    for normalized in (False, True)
)
#: Image formats Pillow may decode (glTF core: PNG and JPEG; WebP through EXT_texture_webp).
IMAGE_FORMATS = ("PNG", "JPEG", "WEBP")


@dataclass
class LoadedMeshes:
    """Every drawable primitive (and its JSON), which ``MeshData`` each glTF mesh became, what was skipped."""

    meshes: list[MeshData] = field(default_factory=list)
    primitives: list[JsonObject] = field(default_factory=list)
    per_mesh: list[list[int]] = field(default_factory=list)
    primitive_count: int = 0
    skipped: list[str] = field(default_factory=list)

    def node_meshes(self, document: GltfDocument) -> dict[int, list[int]]:
        """Node index → indices of the ``MeshData`` drawn there (nodes with a ``mesh`` only)."""
        result = {}
        for index, node in enumerate(document.items("nodes")):
            mesh = node.reference("mesh", "meshes", None)
            if mesh is not None and self.per_mesh[mesh]:
                result[index] = list(self.per_mesh[mesh])
        return result


class Textures:
    """Decodes each image once (Pillow), shared by every primitive whose material uses it."""

    def __init__(self, document: GltfDocument) -> None:
        self.document = document
        self.decoded: dict[int, np.ndarray] = {}

    def image(self, index: int) -> np.ndarray:
        """Image ``index`` as (H, W, 4) uint8 RGBA."""
        if index not in self.decoded:
            self.decoded[index] = decode_image(self.document, index)
        return self.decoded[index]


def load_meshes(document: GltfDocument) -> LoadedMeshes:
    """Every mesh's primitives, in file order."""
    loaded = LoadedMeshes()
    textures = Textures(document)
    for m, mesh in enumerate(document.items("meshes")):
        primitives = mesh.list("primitives", min_items=1)
        base = mesh.string("name", "") or f"mesh{m}"
        indices = []
        for p, value in enumerate(primitives):
            primitive = JsonObject(document, value, mesh.at(f"primitives[{p}]"))
            name = base if len(primitives) == 1 else f"{base}.{p}"
            data = load_primitive(document, primitive, name, textures)
            loaded.primitive_count += 1
            if data is None:
                loaded.skipped.append(f"{primitive.location} ({SKIPPED_MODES[primitive.integer('mode')]})")
                continue
            indices.append(len(loaded.meshes))
            loaded.meshes.append(data)
            loaded.primitives.append(primitive)
        loaded.per_mesh.append(indices)
    return loaded


def load_primitive(
    document: GltfDocument, primitive: JsonObject, name: str, textures: Textures
) -> MeshData | None:
    """One primitive as ``MeshData``; None for point and line primitives (skipped)."""
    mode = primitive.integer("mode", TRIANGLES, maximum=TRIANGLE_FAN)
    if mode in SKIPPED_MODES:
        return None
    attributes = primitive.object("attributes")
    positions = attribute(document, attributes, "POSITION", ("VEC3",), QUANTIZED, None)
    count = len(positions)
    indices = triangles(document, primitive, mode, count)
    normals = attribute(document, attributes, "NORMAL", ("VEC3",), FLOAT_ONLY + NORMALIZED_SIGNED, count)
    colors = attribute(
        document, attributes, "COLOR_0", ("VEC3", "VEC4"), FLOAT_ONLY + NORMALIZED_UNSIGNED, count
    )
    base_color, texture, uv_set = material(document, primitive, textures)
    uvs = attribute(document, attributes, f"TEXCOORD_{uv_set}", ("VEC2",), QUANTIZED, count)
    joints, weights = vertex_influences(document, attributes, count)
    if normals is None:
        normals = area_weighted_normals(positions, indices)
    return MeshData(
        name=name,
        positions=positions.astype(np.float32),
        normals=normals.astype(np.float32),
        indices=indices,
        colors=None if colors is None else rgba(colors),
        uvs=None if uvs is None else uvs.astype(np.float32),
        texture=texture,
        base_color=base_color,
        joints=joints,
        weights=weights,
    )


def attribute(
    document: GltfDocument,
    attributes: JsonObject,
    key: str,
    types: tuple[str, ...],
    formats: tuple[Format, ...],
    count: int | None,
) -> np.ndarray | None:
    """A vertex attribute as float64 (V, n), None when absent (POSITION is required).

    Its element count must be ``count`` (the POSITION count), and its values finite.
    """
    required = count is None
    index = attributes.integer(key) if required else attributes.integer(key, None)
    if index is None:
        return None
    values = read_accessor(document, index, attributes.at(key), types, formats).astype(np.float64)
    if count is not None and len(values) != count:
        raise document.error(attributes.at(key), f"has {len(values)} elements, POSITION has {count}")
    if not np.all(np.isfinite(values)):
        row = int(np.argmax(~np.isfinite(values).all(axis=1)))
        raise document.error(
            f"{attributes.at(key)} (accessors[{index}])", f"element {row} is NaN or infinite"
        )
    return values


def triangles(document: GltfDocument, primitive: JsonObject, mode: int, vertices: int) -> np.ndarray:
    """The primitive's triangles (F, 3) uint32: from ``indices`` or the vertex order, by mode."""
    index = primitive.integer("indices", None)
    if index is None:
        sequence = np.arange(vertices, dtype=np.int64)
    else:
        sequence = read_accessor(document, index, primitive.at("indices"), ("SCALAR",), UNSIGNED_INTEGERS)[
            :, 0
        ]
        sequence = sequence.astype(np.int64)
        if np.any(sequence >= vertices):
            bad = int(np.argmax(sequence >= vertices))
            raise document.error(
                f"{primitive.at('indices')} (accessors[{index}])",
                f"index {bad} is {int(sequence[bad])}, not below the vertex count {vertices}",
            )
    if mode == TRIANGLE_STRIP:
        faces = strip_triangles(sequence)
    elif mode == TRIANGLE_FAN:
        faces = fan_triangles(sequence)
    else:
        if len(sequence) % 3:
            what = "index" if index is not None else "vertex"
            raise document.error(
                primitive.location, f"{what} count {len(sequence)} is not a multiple of 3 (TRIANGLES)"
            )
        faces = sequence.reshape(-1, 3)
    return np.ascontiguousarray(faces, dtype=np.uint32)


def strip_triangles(sequence: np.ndarray) -> np.ndarray:
    """TRIANGLE_STRIP: triangle i is (v_i, v_{i+1+i%2}, v_{i+2-i%2}) (glTF 2.0 §3.7.2.1)."""
    i = np.arange(max(len(sequence) - 2, 0))
    odd = i % 2
    return np.stack([sequence[i], sequence[i + 1 + odd], sequence[i + 2 - odd]], axis=1)


def fan_triangles(sequence: np.ndarray) -> np.ndarray:
    """TRIANGLE_FAN: triangle i is (v_{i+1}, v_{i+2}, v_0)."""
    i = np.arange(max(len(sequence) - 2, 0))
    return np.stack([sequence[i + 1], sequence[i + 2], np.full(len(i), sequence[0] if len(i) else 0)], axis=1)


def area_weighted_normals(positions: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Unit vertex normals: the sum of adjacent face normals weighted by face area (0 where none)."""
    corners = positions[faces.astype(np.int64)]
    face_normals = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    flat = faces.reshape(-1).astype(np.int64)
    sums = np.stack(
        [np.bincount(flat, np.repeat(face_normals[:, c], 3), minlength=len(positions)) for c in range(3)],
        axis=1,
    )
    lengths = np.linalg.norm(sums, axis=1, keepdims=True)
    return np.divide(sums, lengths, out=np.zeros_like(sums), where=lengths > 0)


def rgba(colors: np.ndarray) -> np.ndarray:
    """Colours (V, 3|4) as float32 RGBA in [0, 1]: alpha 1 for RGB, floats clamped."""
    if colors.shape[1] == 3:
        colors = np.concatenate([colors, np.ones((len(colors), 1))], axis=1)
    return np.clip(colors, 0.0, 1.0).astype(np.float32)


def material(
    document: GltfDocument, primitive: JsonObject, textures: Textures
) -> tuple[tuple[float, float, float, float], np.ndarray | None, int]:
    """The primitive's base colour factor, base colour texture (or None) and its UV set."""
    index = primitive.reference("material", "materials", None)
    if index is None:
        return (1.0, 1.0, 1.0, 1.0), None, 0
    pbr = document.item("materials", index).object("pbrMetallicRoughness", None)
    if pbr is None:
        return (1.0, 1.0, 1.0, 1.0), None, 0
    factor = pbr.numbers("baseColorFactor", 4, (1.0, 1.0, 1.0, 1.0))
    reference = pbr.object("baseColorTexture", None)
    if reference is None:
        return factor, None, 0
    uv_set = reference.integer("texCoord", 0)
    texture = document.item("textures", reference.reference("index", "textures"))
    source = texture.reference("source", "images", None)
    return factor, None if source is None else textures.image(source), uv_set


def image_bytes(document: GltfDocument, index: int) -> bytes:
    """The encoded bytes of image ``index``: from its bufferView or its (data or file) URI."""
    image = document.item("images", index)
    uri = image.string("uri", None)
    view = image.reference("bufferView", "bufferViews", None)
    if (uri is None) == (view is None):
        raise document.error(image.location, "an image needs exactly one of uri and bufferView")
    if view is not None:
        image.string("mimeType")
        data, offset, length, _ = buffer_view_range(document, view, image.at("bufferView"))
        return data[offset : offset + length]
    if uri.startswith("data:"):
        return decode_data_uri(document, uri, image.at("uri"), None, None)
    return document.read_external(uri, image.at("uri"))


def decode_image(document: GltfDocument, index: int) -> np.ndarray:
    """Image ``index`` decoded with Pillow to (H, W, 4) uint8 RGBA; undecodable data raises."""
    where = f"images[{index}]"
    data = image_bytes(document, index)
    try:
        from PIL import Image
    except ModuleNotFoundError:
        raise document.error(where, "decoding textures needs Pillow (pip install pillow)") from None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error", Image.DecompressionBombWarning)
            with Image.open(io.BytesIO(data), formats=IMAGE_FORMATS) as picture:
                return np.array(picture.convert("RGBA"), dtype=np.uint8)
    except (
        OSError,
        ValueError,
        SyntaxError,
        Image.DecompressionBombError,
        Image.DecompressionBombWarning,
    ) as failure:
        raise document.error(where, f"cannot decode the image: {failure}") from None
