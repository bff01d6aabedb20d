"""glTF mesh primitives as ``MeshData``: float32 attributes, uint32 triangles, base colour.

Rules: each primitive is one ``MeshData`` named after its mesh (``mesh{m}`` when unnamed; with
``.{p}`` appended when the mesh has several primitives). ``TRIANGLES`` (the default mode)
are used as they are, ``TRIANGLE_STRIP`` and ``TRIANGLE_FAN`` are converted to triangles with
the spec's winding; ``POINTS`` and ``LINE*`` primitives are skipped (listed in ``skipped``),
not an error, since the renderer draws triangles only. Without ``indices`` the vertices are
taken in order. Missing normals are flat, as the spec requires (each triangle gets its own
corners and its face normal).
``COLOR_0`` becomes RGBA in [0, 1] (VEC3 gets alpha 1; float colours are clamped). The
texture is the material's ``baseColorTexture`` decoded with Pillow to RGBA uint8 (rows top
first, as glTF's UV origin is the top left); the UVs are the ``TEXCOORD_n`` set it names. The
``emissiveTexture`` is decoded alike; it reads ``emissive_uvs``, its own set and transform,
only where those differ from the base colour texture's (else the ``uvs``).
``JOINTS_0``/``WEIGHTS_0`` are decoded by ``skins.vertex_influences`` (see its rules).
Material fields (alpha, sidedness, sampler) come from ``materials.material``. Morph ``targets``
(POSITION, NORMAL; TANGENT ignored) become (T, V, 3) displacement arrays; every primitive of a
mesh must have the same number of targets and ``mesh.weights`` (zeros when absent) one per target.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from player.animation.validation import FLOAT32_MAX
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
    read_accessor,
)
from player.loaders.gltf.container import GltfDocument, JsonObject
from player.loaders.gltf.materials import Material, Textures, material, transformed_uvs
from player.loaders.gltf.skins import vertex_influences
from player.loaders.model import MeshData

POINTS, LINES, LINE_LOOP, LINE_STRIP, TRIANGLES, TRIANGLE_STRIP, TRIANGLE_FAN = range(7)
#: Vertices all of a file's primitives may have together (after flat normals split corners):
#: about 3 GiB of vertex data.
MAX_DRAWN_VERTICES = 1 << 25
SKIPPED_MODES = {POINTS: "POINTS", LINES: "LINES", LINE_LOOP: "LINE_LOOP", LINE_STRIP: "LINE_STRIP"}
#: Every 1- and 2-byte integer format, normalized or not (KHR_mesh_quantization), and FLOAT.
QUANTIZED: tuple[Format, ...] = FLOAT_ONLY + tuple(
    (component, normalized)
    for component in (BYTE, UNSIGNED_BYTE, SHORT, UNSIGNED_SHORT)
    for normalized in (False, True)
)


@dataclass
class LoadedMeshes:
    """Every drawable primitive (and its JSON), which ``MeshData`` each glTF mesh became, what was skipped."""

    meshes: list[MeshData] = field(default_factory=list)
    primitives: list[JsonObject] = field(default_factory=list)
    #: Per drawable primitive, the file's vertex behind each of its vertices (None: the same).
    vertex_sources: list[np.ndarray | None] = field(default_factory=list)
    per_mesh: list[list[int]] = field(default_factory=list)
    #: Morph targets of each glTF mesh (0 without).
    target_counts: list[int] = field(default_factory=list)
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

    def check_morph_reach(self, document: GltfDocument, mesh: int, weights: np.ndarray, where: str) -> None:
        """Refuse morph weights (T,) under which mesh ``mesh``'s vertices leave float32's range,
        which the GPU morphs in (weights of 1e308 made the mesh vanish without a word)."""
        for index in self.per_mesh[mesh]:
            if not self.meshes[index].morph_reach(weights) <= FLOAT32_MAX:
                raise document.error(
                    where,
                    f"morph weights up to {float(np.abs(weights).max()):g} move meshes[{mesh}]'s "
                    f"vertices beyond the ±{FLOAT32_MAX:.3g} that float32 drawing holds",
                )

    def node_weights(self, document: GltfDocument) -> dict[int, np.ndarray]:
        """Node index → the morph weights (T,) a node's ``weights`` give its mesh in place of the
        mesh's own (glTF 2.0: as many as the mesh has targets; a node with weights has a mesh)."""
        result = {}
        for index, node in enumerate(document.items("nodes")):
            weights = node.list("weights", None)
            if weights is None:
                continue
            mesh = node.reference("mesh", "meshes", None)
            if mesh is None:
                raise document.error(
                    node.at("weights"), "needs a mesh on the node (they are its morph weights)"
                )
            targets = self.target_counts[mesh]
            if targets == 0:
                raise document.error(node.at("weights"), f"given, but meshes[{mesh}] has no morph targets")
            if len(weights) != targets:
                raise document.error(
                    node.at("weights"),
                    f"has {len(weights)} entries, meshes[{mesh}] has {targets} morph targets",
                )
            result[index] = np.array(node.numbers("weights", targets), dtype=np.float64)
            self.check_morph_reach(document, mesh, result[index], node.at("weights"))
        return result


def load_meshes(document: GltfDocument, decode_images: bool = True) -> LoadedMeshes:
    """Every mesh's primitives, in file order (``decode_images``: see ``Textures``)."""
    loaded = LoadedMeshes()
    textures = Textures(document, decode=decode_images)
    for m, mesh in enumerate(document.items("meshes")):
        primitives = mesh.list("primitives", min_items=1)
        base = mesh.string("name", "") or f"mesh{m}"
        objects = [
            JsonObject(document, value, mesh.at(f"primitives[{p}]")) for p, value in enumerate(primitives)
        ]
        weights = morph_weights(document, mesh, objects)
        loaded.target_counts.append(0 if weights is None else len(weights))
        indices = []
        for p, primitive in enumerate(objects):
            name = base if len(primitives) == 1 else f"{base}.{p}"
            result = load_primitive(document, primitive, name, textures, weights)
            loaded.primitive_count += 1
            if result is None:
                loaded.skipped.append(f"{primitive.location} ({SKIPPED_MODES[primitive.integer('mode')]})")
                continue
            indices.append(len(loaded.meshes))
            loaded.meshes.append(result[0])
            loaded.vertex_sources.append(result[1])
            loaded.primitives.append(primitive)
        loaded.per_mesh.append(indices)
        if weights is not None:
            loaded.check_morph_reach(document, m, weights, mesh.at("weights"))
    return loaded


def load_primitive(
    document: GltfDocument,
    primitive: JsonObject,
    name: str,
    textures: Textures,
    weights: np.ndarray | None = None,
) -> tuple[MeshData, np.ndarray | None] | None:
    """One primitive as ``MeshData``, and for each of its vertices the file's vertex it came from
    (None when they are the file's own); None for point and line primitives (skipped).

    ``weights`` are the mesh's default morph weights (see ``morph_weights``), None without targets.
    """
    mode = primitive.integer("mode", TRIANGLES, maximum=TRIANGLE_FAN)
    if mode in SKIPPED_MODES:
        return None
    attributes = primitive.object("attributes")
    positions = attribute(document, attributes, "POSITION", ("VEC3",), QUANTIZED, None)
    count = len(positions)
    indices = triangles(document, primitive, mode, count)
    normals = attribute(document, attributes, "NORMAL", ("VEC3",), FLOAT_ONLY + NORMALIZED_SIGNED, count)
    document.spend(  # a file can reuse one accessor in any number of meshes
        "drawn vertices",
        count if normals is not None else indices.size,  # flat normals split corners
        MAX_DRAWN_VERTICES,
        attributes.location,
        f"the file's meshes add up to more than {MAX_DRAWN_VERTICES} vertices to draw",
    )
    colors = attribute(
        document, attributes, "COLOR_0", ("VEC3", "VEC4"), FLOAT_ONLY + NORMALIZED_UNSIGNED, count
    )
    look = material(document, primitive, textures)
    read = attribute(document, attributes, f"TEXCOORD_{look.uv_set}", ("VEC2",), QUANTIZED, count)
    if look.texture is not None and read is None:  # the glTF validator's MESH_PRIMITIVE_TOO_FEW_TEXCOORDS
        raise document.error(
            attributes.location,
            f"has no TEXCOORD_{look.uv_set}, which its material's baseColorTexture reads "
            f"(texCoord {look.uv_set})",
        )
    uvs = None if read is None else transformed_uvs(document, look, read)
    emissive_uvs = emissive_coordinates(document, attributes, look, read, count)
    joints, influence = vertex_influences(document, attributes, count)
    morph_positions, morph_normals = morph_targets(document, primitive, count)
    corners = None
    if normals is None:  # glTF 2.0 §3.7.2.1: flat normals, so every triangle gets its own corners
        corners = indices.reshape(-1).astype(np.int64)
        normals = np.repeat(face_normals(positions, indices), 3, axis=0)
        positions, colors, uvs = positions[corners], _take(colors, corners), _take(uvs, corners)
        emissive_uvs = _take(emissive_uvs, corners)
        joints, influence = _take(joints, corners), _take(influence, corners)
        if morph_positions is not None:
            morph_positions = morph_positions[:, corners]
            morph_normals = None if morph_normals is None else morph_normals[:, corners]
        indices = np.arange(len(corners), dtype=np.uint32).reshape(-1, 3)
    emissive = look.emissive_texture
    emissive = None if emissive is None or emissive.image is None else emissive
    mesh = MeshData(
        name=name,
        positions=positions.astype(np.float32),
        normals=normals.astype(np.float32),
        indices=indices,
        colors=None if colors is None else rgba(colors),
        uvs=None if uvs is None else uvs.astype(np.float32),
        texture=look.texture,
        base_color=look.base_color,
        joints=joints,
        weights=influence,
        alpha_mode=look.alpha_mode,
        alpha_cutoff=look.alpha_cutoff,
        double_sided=look.double_sided,
        texture_wrap=look.texture_wrap,
        texture_filter=look.texture_filter,
        emissive=look.emissive,
        emissive_texture=None if emissive is None else emissive.image,
        emissive_uvs=None if emissive_uvs is None else emissive_uvs.astype(np.float32),
        emissive_wrap=(10497, 10497) if emissive is None else emissive.wrap,
        emissive_filter=(None, None) if emissive is None else emissive.filter,
        morph_positions=morph_positions,
        morph_normals=morph_normals,
        morph_weights=None if morph_positions is None else weights,
        flat_normals=corners is not None,
    )
    return mesh, corners


def emissive_coordinates(
    document: GltfDocument, attributes: JsonObject, look: Material, read: np.ndarray | None, count: int
) -> np.ndarray | None:
    """The UVs (V, 2) ``look``'s emissive texture reads, transformed by its KHR_texture_transform;
    None without one, or where it reads the base colour texture's UVs as they are (the same
    set and transform: ``uvs`` serves both). ``read`` is the base colour set as the file has it.
    A set the primitive lacks raises, as for the base colour texture."""
    info = look.emissive_texture
    if info is None or info.image is None:
        return None
    if info.uv_set != look.uv_set:
        read = attribute(document, attributes, f"TEXCOORD_{info.uv_set}", ("VEC2",), QUANTIZED, count)
    if read is None:
        raise document.error(
            attributes.location,
            f"has no TEXCOORD_{info.uv_set}, which its material's emissiveTexture reads "
            f"(texCoord {info.uv_set})",
        )
    return None if info.reads_like(look) else transformed_uvs(document, info, read)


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
    if mode in (TRIANGLE_STRIP, TRIANGLE_FAN) and len(sequence) < 3:
        what = "index" if index is not None else "vertex"
        name = "TRIANGLE_STRIP" if mode == TRIANGLE_STRIP else "TRIANGLE_FAN"
        raise document.error(
            primitive.location, f"{what} count {len(sequence)} makes no triangle ({name} needs at least 3)"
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


def face_normals(positions: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Unit normal (F, 3) of each triangle, by its winding (0 for a triangle with no area)."""
    corners = positions[faces.astype(np.int64)]
    normals = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    lengths = np.linalg.norm(normals, axis=1, keepdims=True)
    return np.divide(normals, lengths, out=np.zeros_like(normals), where=lengths > 0)


def _take(values: np.ndarray | None, rows: np.ndarray) -> np.ndarray | None:
    """``values[rows]``, or None for an attribute the primitive does not have."""
    return None if values is None else values[rows]


def rgba(colors: np.ndarray) -> np.ndarray:
    """Colours (V, 3|4) as float32 RGBA in [0, 1]: alpha 1 for RGB, floats clamped."""
    if colors.shape[1] == 3:
        colors = np.concatenate([colors, np.ones((len(colors), 1))], axis=1)
    return np.clip(colors, 0.0, 1.0).astype(np.float32)


def morph_weights(
    document: GltfDocument, mesh: JsonObject, primitives: list[JsonObject]
) -> np.ndarray | None:
    """A mesh's default morph weights (T,) float64: ``weights`` or zeros; None without targets.

    Every primitive must have the same number of targets T (glTF 2.0 §3.7.2.2), ``weights`` T entries.
    """
    counts = [len(primitive.list("targets", [])) for primitive in primitives]
    for primitive, count in zip(primitives, counts, strict=True):
        if count != counts[0]:
            raise document.error(
                primitive.at("targets"),
                f"has {count} morph targets, {primitives[0].at('targets')} has {counts[0]} "
                "(every primitive of a mesh needs the same number)",
            )
    targets = counts[0]
    weights = mesh.list("weights", None)
    if weights is not None and len(weights) != targets:
        raise document.error(
            mesh.at("weights"), f"has {len(weights)} entries, the mesh has {targets} morph targets"
        )
    if targets == 0:
        return None
    if weights is None:
        return np.zeros(targets)
    return np.array(mesh.numbers("weights", targets), dtype=np.float64)


def morph_targets(
    document: GltfDocument, primitive: JsonObject, count: int
) -> tuple[np.ndarray | None, np.ndarray | None]:
    """The primitive's target displacements: positions (T, V, 3) and normals (T, V, 3) float32.

    A target without POSITION (or NORMAL) displaces nothing: zeros. Normals are None when no target
    has NORMAL, both None without targets; TANGENT (and any other attribute) is ignored.
    """
    values = primitive.list("targets", [])
    if not values:
        return None, None
    targets = [JsonObject(document, value, primitive.at(f"targets[{t}]")) for t, value in enumerate(values)]
    positions = np.zeros((len(targets), count, 3), dtype=np.float32)
    normals = np.zeros((len(targets), count, 3), dtype=np.float32)
    any_normal = False
    for t, target in enumerate(targets):
        offset = attribute(document, target, "POSITION", ("VEC3",), QUANTIZED, count)
        if offset is not None:
            positions[t] = offset
        normal = attribute(document, target, "NORMAL", ("VEC3",), FLOAT_ONLY + NORMALIZED_SIGNED, count)
        if normal is not None:
            normals[t] = normal
            any_normal = True
    return positions, normals if any_normal else None
