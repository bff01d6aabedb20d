"""Static triangle meshes (OBJ, PLY, STL, OFF, glTF/GLB) read through trimesh into ``MeshData``.

trimesh is used only here: its scene is flattened to world space (one ``MeshData`` per placed
geometry) and its conventions are converted at this boundary. Colours become float RGBA in
[0, 1]; UVs follow glTF (origin at the image's top-left, v down), so ``texture`` rows, which
start at the image's top, need no flip; vertices are kept as the file gives them (no merging).
Animated glTF models are read by ``player.loaders.gltf``; this is the static-geometry path.
"""

from __future__ import annotations

import dataclasses
import io
import json
import logging
import os
import warnings
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from player.animation.skinning import Skin, blend_matrices, draw_palette, skin_vertices
from player.animation.validation import FLOAT32_MAX
from player.errors import (
    FileReadError,
    GltfFormatError,
    InvalidArgumentError,
    MeshFormatError,
    MissingFileWarning,
)
from player.loaders.mesh_checks import (
    check_off,
    check_ply,
    check_stl,
    clean_obj,
    is_binary_stl,
    off_triangles,
    off_vertex_extras,
)
from player.loaders.model import MeshData
from player.loaders.pixels import rgba_pixels
from player.loaders.text_file import (
    as_path,
    decode_text,
    json_outside_strings,
    nested_too_deeply,
    read_regular_file,
)
from player.maths.colour import srgb_to_linear

#: trimesh logs through the "trimesh" logger without a handler of its own, so Python's last
#: resort printed its warnings (a whole traceback where scipy is missing: "unable to use sparse
#: matrix, falling back!") on stderr. A library's null handler keeps them to the application's
#: own logging configuration.
logging.getLogger("trimesh").addHandler(logging.NullHandler())

#: File extensions ``load_mesh`` accepts (lower case), mapped to trimesh's file type names.
MESH_FORMATS: dict[str, str] = {
    ".obj": "obj",
    ".ply": "ply",
    ".stl": "stl",
    ".off": "off",
    ".gltf": "gltf",
    ".glb": "glb",
}
#: Largest mesh file (or file it refers to) read; bigger ones are refused.
MAX_MESH_BYTES = 1 << 30
#: Structure checks made before trimesh reads a file (see ``player.loaders.mesh_checks``).
CHECKS = {"ply": check_ply, "stl": check_stl, "off": check_off}


def load_mesh(path: str | os.PathLike[str]) -> list[MeshData]:
    """Every triangle mesh of a mesh file, in world space, as float32/uint32 ``MeshData``.

    A missing or unreadable file (or a FIFO, device or folder) raises ``FileReadError``; an
    unsupported extension, malformed content or a file without triangles raises
    ``MeshFormatError`` with one clear reason.
    """
    file = as_path(path)
    file_type = _file_type(file)
    data = read_regular_file(file, limit=MAX_MESH_BYTES)
    if not data:
        raise MeshFormatError(str(file), "", "the file is empty")
    if file_type in ("gltf", "glb"):
        return _gltf_meshes(file)
    scene = _read_scene(file, file_type, _checked(file, file_type, data))
    meshes: list[MeshData] = []
    placements = _placements(scene)
    drawn: dict[str, int] = {}
    for _, geometry_name in placements:
        drawn[geometry_name] = drawn.get(geometry_name, 0) + 1
    for node, geometry_name in placements:
        geometry = scene.geometry[geometry_name]
        if not _is_triangle_mesh(geometry) or len(geometry.faces) == 0:
            continue
        transform = np.asarray(scene.graph[node][0], dtype=np.float64)
        name = str(geometry_name) if drawn[geometry_name] == 1 else f"{geometry_name}@{node}"
        try:
            meshes.append(_mesh_data(name, geometry, transform, file))
        except MeshFormatError:
            raise
        except Exception as failure:  # trimesh computes normals and visuals lazily
            raise MeshFormatError(str(file), name, f"cannot read geometry: {_describe(failure)}") from None
    if not meshes:
        raise MeshFormatError(str(file), "", f"no triangle geometry found in this {file_type.upper()} file")
    if file_type == "off":
        meshes = [_with_off_extras(file, data, mesh) for mesh in meshes]
    return meshes


def _with_off_extras(file: Path, data: bytes, mesh: MeshData) -> MeshData:
    """``mesh`` with the normals and colours a NOFF / COFF file gives per vertex (trimesh drops
    them; it keeps the vertices in file order)."""
    try:
        normals, colors = off_vertex_extras(data)
    except ValueError as failure:
        raise MeshFormatError(str(file), "", str(failure)) from None
    count = len(mesh.positions)
    if (normals is not None and len(normals) != count) or (colors is not None and len(colors) != count):
        return mesh  # not the file's vertices one for one: keep what trimesh gave
    changes: dict[str, np.ndarray] = {}
    if normals is not None:
        changes["normals"] = _frozen(_unit(normals), np.float32)
    if colors is not None:
        changes["colors"] = _frozen(_decoded(colors), np.float32)
    return dataclasses.replace(mesh, **changes)


def _gltf_meshes(file: Path) -> list[MeshData]:
    """A glTF file's meshes at rest, each placed by its node's rest world matrix, or a skinned
    one by its joints' (``_skinned_rest``: glTF ignores a skinned mesh node's own transform).

    Read by player's own glTF loader, not trimesh: it honours sparse accessors, the
    ``texCoord`` set, default morph weights, alpha modes, sidedness, exact base colours,
    percent-encoded URIs and flat normals where NORMAL is missing, and a node's zero scale.
    """
    from player.loaders.gltf import load_gltf

    try:
        model = load_gltf(file)
    except GltfFormatError as failure:
        raise MeshFormatError(failure.path, failure.location, failure.reason) from None
    except FileReadError as failure:  # a buffer or image it refers to (the file itself was read)
        reason = str(failure).removeprefix(f"{file}: ")
        raise MeshFormatError(str(file), "", f"a file it refers to cannot be read: {reason}") from None
    world = model.skeleton.rest_world()
    drawn = Counter(index for indices in model.node_meshes.values() for index in indices)
    meshes = []
    for node, indices in sorted(model.node_meshes.items()):
        for index in indices:
            mesh = model.meshes[index]
            name = mesh.name if drawn[index] == 1 else f"{mesh.name}@{model.skeleton.names[node]}"
            weights = model.node_weights.get(node, mesh.morph_weights)  # a node's own override the mesh's
            skin = None if mesh.skin is None else model.skins[mesh.skin]
            meshes.append(_placed(file, name, mesh, world, node, weights, skin))
    if not meshes:
        raise MeshFormatError(str(file), "", "no triangle geometry found in this glTF file")
    return meshes


def _placed(
    file: Path,
    name: str,
    mesh: MeshData,
    world: np.ndarray,
    node: int,
    weights: np.ndarray | None,
    skin: Skin | None,
) -> MeshData:
    """A glTF primitive drawn at ``node`` as static geometry: its node's default morph
    ``weights`` (glTF ``nodes[i].weights``, else the mesh's) applied, then placed by the node's
    rest world matrix (``world`` (nodes, 4, 4); ``_place``), or with a ``skin`` posed by its
    joints at rest (``_skinned_rest``). Flat normals (``MeshData.flat_normals``) are made again
    from the triangles as they end up: the loader's are those of the unmorphed triangles."""
    positions = np.asarray(mesh.positions, dtype=np.float64)
    normals = np.asarray(mesh.normals, dtype=np.float64)
    if mesh.morph_positions is not None and weights is not None:
        weights = np.asarray(weights, dtype=np.float64)
        positions = positions + np.tensordot(weights, mesh.morph_positions, axes=1)
        if mesh.morph_normals is not None:
            normals = normals + np.tensordot(weights, mesh.morph_normals, axes=1)
    faces = np.asarray(mesh.indices, dtype=np.int64)
    transform = world[node]
    if skin is not None and mesh.joints is not None and mesh.weights is not None:
        positions, normals, faces = _skinned_rest(
            file, name, mesh, skin, world, node, positions, normals, faces
        )
        transform = np.eye(4)  # already in world space
    placed, normals, faces = _place(file, name, transform, positions, normals, faces)
    if mesh.flat_normals:  # the file had none: flat normals of the triangles as morphed and posed
        from player.loaders.gltf.meshes import face_normals

        normals = np.zeros_like(placed)
        normals[faces.reshape(-1)] = np.repeat(face_normals(placed, faces), 3, axis=0)
    return dataclasses.replace(
        mesh,
        positions=_frozen(placed, np.float32),
        normals=_frozen(normals, np.float32),
        indices=_frozen(faces, np.uint32),
        joints=None,
        weights=None,
        skin=None,
        morph_positions=None,
        morph_normals=None,
        morph_weights=None,
    )


def _skinned_rest(
    file: Path,
    name: str,
    mesh: MeshData,
    skin: Skin,
    world: np.ndarray,
    node: int,
    positions: np.ndarray,
    normals: np.ndarray,
    faces: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A skinned primitive's positions, normals and triangles in world space at rest, as glTF
    2.0 §3.7.3 poses it: each vertex moved by its weighted ``world[joint] @ inverse_bind``
    (weights divided by their sum, as the shader does), one that no joint weighs by the mesh
    node's ``world[node]``; a triangle whose corners' matrices mirror is turned to face out.
    Joint matrices that overflow raise ``MeshFormatError``."""
    try:  # the drawn palette, at rest, in world space: the joints', then the mesh node's
        with np.errstate(over="ignore", invalid="ignore"):
            palette = draw_palette(skin, world[None], np.eye(4)[None], node)[0]
    except InvalidArgumentError:  # world @ inverse_bind overflowed float64
        raise MeshFormatError(
            str(file), name, "the skin's joint matrices at rest overflow (not finite)"
        ) from None
    weights = np.asarray(mesh.weights, dtype=np.float64)
    joints = np.asarray(mesh.joints, dtype=np.int64)
    sums = weights.sum(axis=1)
    weighted = (sums > 0)[:, None]
    first = np.arange(weights.shape[1]) == 0  # an unweighted vertex: all of it to the mesh node
    weights = np.where(weighted, weights / np.where(weighted, sums[:, None], 1.0), first * 1.0)
    joints = np.where(weighted, joints, np.where(first, skin.joint_count, 0))
    moved, turned = skin_vertices(positions, normals, joints, weights, palette)
    mirrored = np.linalg.det(blend_matrices(joints, weights, palette)[:, :3, :3]) < 0
    flip = mirrored[faces].sum(axis=1) >= 2
    faces = np.where(flip[:, None], faces[:, [0, 2, 1]], faces)
    assert turned is not None  # normals were given
    return moved, turned, faces


def _place(
    file: Path,
    name: str,
    transform: np.ndarray,
    positions: np.ndarray,
    normals: np.ndarray,
    faces: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Positions, unit normals and triangles placed by ``transform`` (4, 4): normals by the
    cofactor matrix (the inverse transpose up to scale, and defined for a flattening scale too),
    triangles turned where the transform mirrors, so they keep facing outwards."""
    linear = transform[:3, :3]
    placed = positions @ linear.T + transform[:3, 3]
    _check_values(file, name, placed, "vertex positions")
    mirrors = np.linalg.det(linear) < 0
    columns = linear.T
    cofactor = np.stack(
        [
            np.cross(columns[1], columns[2]),
            np.cross(columns[2], columns[0]),
            np.cross(columns[0], columns[1]),
        ],
        axis=1,
    )
    normals = _unit(normals @ (cofactor.T * (-1.0 if mirrors else 1.0)))
    return placed, normals, faces[:, [0, 2, 1]] if mirrors else faces


def _file_type(file: Path) -> str:
    """trimesh's name for the file's format, from its extension."""
    suffix = file.suffix.lower()
    if suffix not in MESH_FORMATS:
        supported = ", ".join(MESH_FORMATS)
        raise MeshFormatError(
            str(file), "", f"unsupported mesh format {suffix or '(no extension)'!r} (supported: {supported})"
        )
    return MESH_FORMATS[suffix]


def _checked(file: Path, file_type: str, data: bytes) -> bytes | None:
    """What trimesh is to parse once the content passed its format's checks: the OBJ as
    ``clean_obj`` rewrote it, an OFF with its polygons fanned into triangles, an ASCII STL
    re-encoded as UTF-8, or None for the file itself."""
    if file_type == "obj":
        return clean_obj(file, data)
    if file_type == "gltf":
        _check_json(file, data)
    elif file_type == "glb" and data[:4] != b"glTF":
        raise MeshFormatError(str(file), "", "not a GLB file (it does not start with 'glTF')")
    elif file_type in CHECKS:
        CHECKS[file_type](file, data)
        if file_type == "off":
            return off_triangles(data)
        ascii_stl = file_type == "stl" and not is_binary_stl(data) and data.lstrip()[:5].lower() == b"solid"
        if ascii_stl and not _is_utf8(data):
            # An ASCII STL whose solid name is in another encoding: trimesh would guess it with
            # charset_normalizer, an optional package; Latin-1 keeps every byte and the facets.
            return data.decode("latin-1").encode("utf-8")
    return None


def _is_utf8(data: bytes) -> bool:
    try:
        data.decode("utf-8")
    except UnicodeDecodeError:
        return False
    return True


def _check_json(file: Path, data: bytes) -> None:
    """A .gltf must be a JSON object; trimesh's own message for other text is misleading."""
    text = decode_text(data, file, MeshFormatError)
    try:
        document = json.loads(text)
    except json.JSONDecodeError as failure:
        raise MeshFormatError(
            str(file), f"line {failure.lineno} column {failure.colno}", f"invalid JSON: {failure.msg}"
        ) from None
    except RecursionError:
        where, reason = nested_too_deeply(json_outside_strings(text), "", "invalid JSON")
        raise MeshFormatError(str(file), where, reason) from None
    if not isinstance(document, dict):
        raise MeshFormatError(str(file), "", "a glTF file must hold a JSON object")


def _describe(failure: BaseException) -> str:
    """One line naming what trimesh (or a library under it) complained about."""
    text = " ".join(str(failure).split())
    return f"{type(failure).__name__}: {text}" if text else type(failure).__name__


def _read_scene(file: Path, file_type: str, text: bytes | None) -> Any:
    """trimesh's scene of ``text`` (None: of the file), vertices unmerged; any trimesh failure
    becomes ``MeshFormatError``."""
    try:
        import trimesh
    except ImportError:
        raise MeshFormatError(str(file), "", "reading meshes needs trimesh (pip install trimesh)") from None
    source = str(file) if text is None else io.BytesIO(text)
    resolver = _resolver(file)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            scene = trimesh.load_scene(source, file_type=file_type, resolver=resolver, process=False)
    except FileReadError as failure:  # a file it refers to, read by ``_resolver``
        raise MeshFormatError(str(file), "", f"a file it refers to cannot be read ({failure})") from None
    except MemoryError:
        raise MeshFormatError(str(file), "", "the file describes more data than fits in memory") from None
    except RecursionError:
        raise MeshFormatError(str(file), "", "the file is nested too deeply") from None
    except FileNotFoundError as failure:  # a buffer or image the file refers to (resolved by trimesh)
        missing = failure.filename or " ".join(str(failure).split())
        raise MeshFormatError(str(file), "", f"a file it refers to is missing: {missing}") from None
    except Exception as failure:  # trimesh raises ValueError, KeyError, IndexError, struct.error ...
        raise MeshFormatError(
            str(file), "", f"not a readable {file_type.upper()} file ({_describe(failure)})"
        ) from None
    if resolver.unread:  # trimesh goes on without a material or texture it cannot read: say so
        listed = "; ".join(f"{name} ({why})" for name, why in resolver.unread.items())
        warnings.warn(MissingFileWarning(f"{file}: drawn without {listed}"), stacklevel=3)
    return scene


#: File names a mesh's material may point at as its texture (checked to decode, see _decodable).
IMAGE_SUFFIXES = frozenset({".png", ".jpg", ".jpeg", ".bmp", ".tga", ".gif", ".tif", ".tiff", ".webp"})


def _decodable(data: bytes) -> bool:
    """Whether Pillow reads ``data`` as an image (trimesh leaves out one it cannot, silently)."""
    from PIL import Image

    try:
        with Image.open(io.BytesIO(data)) as image:
            image.verify()
    except Exception:  # Pillow raises many kinds for a broken image
        return False
    return True


def _resolver(file: Path) -> Any:
    """trimesh's resolver of the files a mesh names (materials, textures, buffers): confined to
    the mesh's folder like trimesh's own, but reading only regular files (a FIFO would block)."""
    from trimesh.resolvers import FilePathResolver

    class RegularFiles(FilePathResolver):
        #: What could not be read, by name, and why: the loader warns about it afterwards.
        unread: dict[str, str]

        def get(self, name: str) -> bytes:
            for candidate in (name.strip(), name.strip().lstrip("/"), os.path.split(name)[-1]):
                try:
                    found = self.absolute(candidate)
                except ValueError:  # outside the folder
                    continue
                if found.exists():
                    try:
                        data = read_regular_file(found, limit=MAX_MESH_BYTES)
                    except FileReadError as failure:
                        why = " ".join(str(failure).split())
                        self.unread.setdefault(name, why.removeprefix(f"{found}: "))
                        raise
                    if found.suffix.lower() in IMAGE_SUFFIXES and not _decodable(data):
                        self.unread.setdefault(name, "not an image that can be decoded")
                    return data
            self.unread.setdefault(name, "not found next to it")
            raise FileNotFoundError(name)

    resolver = RegularFiles(str(file))
    resolver.unread = {}
    return resolver


def _placements(scene: Any) -> list[tuple[str, str]]:
    """(node, geometry name) for every geometry the scene graph places, in the graph's order."""
    placements = []
    for node in scene.graph.nodes_geometry:
        geometry_name = scene.graph[node][1]
        if geometry_name in scene.geometry:
            placements.append((node, geometry_name))
    return placements


def _is_triangle_mesh(geometry: Any) -> bool:
    """True for trimesh ``Trimesh`` objects (point clouds and paths have no triangles)."""
    import trimesh

    return isinstance(geometry, trimesh.Trimesh)


def _mesh_data(name: str, mesh: Any, transform: np.ndarray, file: Path) -> MeshData:
    """One trimesh ``Trimesh`` placed by ``transform`` as ``MeshData`` (checked, converted)."""
    vertices = np.asarray(mesh.vertices, dtype=np.float64)
    faces = np.asarray(mesh.faces, dtype=np.int64).reshape(-1, 3)
    count = len(vertices)
    if faces.size and (faces.min() < 0 or faces.max() >= count):  # before trimesh uses the faces
        raise MeshFormatError(str(file), name, f"a face refers to a vertex outside 0..{count - 1}")
    _check_values(file, name, vertices, "vertex positions")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        normals = np.asarray(mesh.vertex_normals, dtype=np.float64)
    if normals.shape != vertices.shape:
        raise MeshFormatError(str(file), name, "vertex normals do not match the vertices")
    if not np.isfinite(normals).all():  # the file's own (computed ones are finite)
        raise MeshFormatError(str(file), name, "vertex normals contain NaN or infinity")
    positions, normals, faces = _place(file, name, transform, vertices, normals, faces)
    colors, per_face, uvs, texture, base_color = _visuals(mesh, count)
    for values, what in ((colors, "vertex colours"), (uvs, "texture coordinates")):
        if values is not None:
            _check_values(file, name, values, what)
    expected = len(faces) if per_face else count
    if colors is not None and colors.shape[0] != expected:  # trimesh lost track of which is whose
        raise MeshFormatError(
            str(file),
            name,
            f"{colors.shape[0]} {'face' if per_face else 'vertex'} colours for {expected} "
            f"{'triangles' if per_face else 'vertices'}: which colour is whose cannot be told",
        )
    if colors is not None and per_face:  # face colours: one vertex copy per corner
        corners = faces.reshape(-1)
        positions, normals = positions[corners], normals[corners]
        uvs = None if uvs is None else uvs[corners]
        colors = np.repeat(colors, 3, axis=0)
        faces = np.arange(len(corners), dtype=np.int64).reshape(-1, 3)
    return MeshData(
        name=name,
        positions=_frozen(positions, np.float32),
        normals=_frozen(normals, np.float32),
        indices=_frozen(faces, np.uint32),
        colors=None if colors is None else _frozen(colors, np.float32),
        uvs=None if uvs is None else _frozen(uvs, np.float32),
        texture=texture,
        base_color=base_color,
    )


def _check_values(file: Path, name: str, values: np.ndarray, what: str) -> None:
    """Refuse NaN, infinity and magnitudes a float32 cannot hold (they would become infinity)."""
    if not np.isfinite(values).all():
        raise MeshFormatError(str(file), name, f"{what} contain NaN or infinity")
    if values.size and np.abs(values).max() > FLOAT32_MAX:
        raise MeshFormatError(str(file), name, f"{what} exceed the float32 range")


def _unit(vectors: np.ndarray) -> np.ndarray:
    """Rows scaled to length 1; zero or non-finite rows (unused or degenerate vertices) become 0."""
    lengths = np.linalg.norm(vectors, axis=1, keepdims=True)
    good = np.isfinite(lengths) & (lengths > 1e-30)
    return np.where(good, vectors / np.where(good, lengths, 1.0), 0.0)


def _frozen(array: np.ndarray, dtype: type) -> np.ndarray:
    """A contiguous, read-only copy of ``array`` as ``dtype``."""
    result = np.ascontiguousarray(array, dtype=dtype)
    result.setflags(write=False)
    return result


def _decoded(rgba: np.ndarray) -> np.ndarray:
    """RGBA colours of a mesh file (sRGB-encoded, as Blender and MeshLab read PLY, OBJ and OFF
    colours) in linear light, as glTF's COLOR_0 and the shaders take them; alpha is linear.
    Read as linear, a byte of 128 had drawn as 188, lighter than in every other viewer."""
    return np.concatenate([srgb_to_linear(rgba[..., :3]), rgba[..., 3:]], axis=-1)


def _rgba(values: Any) -> np.ndarray:
    """trimesh colours (uint8 0..255, normalized uint16, or floats 0..1) as float RGBA in [0, 1],
    sRGB-encoded (``_decoded`` makes them linear)."""
    array = np.asarray(values)
    if array.dtype == np.uint16:
        result = array.astype(np.float64) / 65535.0
    elif array.dtype.kind in "uib":
        result = array.astype(np.float64) / 255.0
    else:
        with np.errstate(invalid="ignore"):  # a signaling NaN stays NaN (refused by the caller)
            result = array.astype(np.float64)
    if result.shape[-1] == 3:
        result = np.concatenate([result, np.ones((*result.shape[:-1], 1))], axis=-1)
    return np.where(np.isfinite(result), np.clip(result, 0.0, 1.0), np.nan)  # the caller refuses NaN


def _visuals(
    mesh: Any, count: int
) -> tuple[np.ndarray | None, bool, np.ndarray | None, np.ndarray | None, tuple[float, float, float, float]]:
    """(colours, whether they are per face, uvs, texture, base colour) from trimesh's visuals."""
    from trimesh.visual import ColorVisuals, TextureVisuals

    visual = mesh.visual
    colors = uvs = texture = None
    per_face = False
    base_color = (1.0, 1.0, 1.0, 1.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        if isinstance(visual, ColorVisuals):
            if visual.kind == "vertex":
                colors = _rgba(visual.vertex_colors)
            elif visual.kind == "face":
                colors = _rgba(visual.face_colors)
                per_face = True
        elif isinstance(visual, TextureVisuals):
            attribute = getattr(visual, "vertex_attributes", {}).get("color")
            if attribute is None:  # OBJ and PLY colours beside texture coordinates sit on the mesh
                attribute = getattr(mesh, "vertex_attributes", {}).get("color")
            if attribute is not None and len(attribute) == count:
                colors = _rgba(attribute)
            if visual.uv is not None and len(visual.uv) == count:
                uv = np.asarray(visual.uv, dtype=np.float64)[:, :2]
                uvs = np.column_stack([uv[:, 0], 1.0 - uv[:, 1]])  # trimesh flips v to OBJ's origin
            if not _placeholder(visual.material):  # trimesh's stand-in where the file has none
                texture, base_color = _material(visual.material)
    if colors is not None and colors.ndim != 2:
        colors = None
    return None if colors is None else _decoded(colors), per_face, uvs, texture, base_color


def _placeholder(material: Any) -> bool:
    """True for the grey material trimesh makes up for texture coordinates without a material
    (``empty_material``: 0.4 grey and a 2x2 grey texture): the mesh is then drawn white, as it
    is without texture coordinates."""
    from trimesh.visual.material import SimpleMaterial, empty_material

    if not isinstance(material, SimpleMaterial) or material.image is None:
        return False
    stand_in = empty_material()
    return (
        np.array_equal(np.asarray(material.diffuse), np.asarray(stand_in.diffuse))
        and material.image.size == stand_in.image.size
        and np.array_equal(np.asarray(material.image), np.asarray(stand_in.image))
    )


def _material(material: Any) -> tuple[np.ndarray | None, tuple[float, float, float, float]]:
    """Base-colour texture (H, W, 4) uint8 and RGBA factor of a trimesh material."""
    from trimesh.visual.material import PBRMaterial, SimpleMaterial

    image = None
    factor = None
    if isinstance(material, PBRMaterial):
        image, factor = material.baseColorTexture, material.baseColorFactor
    elif isinstance(material, SimpleMaterial):
        image, factor = material.image, material.diffuse
        if _made_up_diffuse(material):
            factor = None
    base = (1.0, 1.0, 1.0, 1.0)
    if factor is not None:
        rgba = _rgba(factor).reshape(-1)
        if rgba.size == 4 and np.all(np.isfinite(rgba)):
            base = (float(rgba[0]), float(rgba[1]), float(rgba[2]), float(rgba[3]))
    return _image_rgba(image), base


def _made_up_diffuse(material: Any) -> bool:
    """True when a trimesh material's diffuse is its 0.4 grey default, not a file's value (an
    MTL with ``map_Kd`` but no ``Kd``): that grey would darken the texture; white is drawn."""
    from trimesh.visual.material import SimpleMaterial

    given = "kd" in getattr(material, "kwargs", {})
    return not given and np.array_equal(np.asarray(material.diffuse), np.asarray(SimpleMaterial().diffuse))


def _image_rgba(image: Any) -> np.ndarray | None:
    """A PIL image (any mode) as a read-only (H, W, 4) uint8 RGBA array, top row first."""
    if image is None:
        return None
    result = np.ascontiguousarray(rgba_pixels(image))
    result.setflags(write=False)
    return result
