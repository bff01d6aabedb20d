"""``load_gltf``: a .gltf/.glb file as a ``Model``; ``gltf_summary`` for ``player info``.

The returned ``GltfModel`` is a ``Model`` with one extra field, ``info`` (``GltfInfo``): the
raw counts of the file (nodes, meshes, primitives, skins), the default scene's roots, each
clip's sampler interpolations and the primitives skipped (points and lines).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from player.errors import GltfFormatError, InvalidArgumentError
from player.loaders.gltf.animation import load_animations
from player.loaders.gltf.container import GltfDocument, load_document
from player.loaders.gltf.meshes import load_meshes
from player.loaders.gltf.nodes import load_skeleton, node_names, parent_indices, scene_members, scene_roots
from player.loaders.gltf.skins import load_skins
from player.loaders.model import Model
from player.loaders.text_file import as_path


@dataclass(frozen=True)
class GltfInfo:
    """What a glTF file holds beyond the ``Model`` fields (counts as in the file)."""

    nodes: int = 0
    meshes: int = 0
    primitives: int = 0
    skins: int = 0
    scene_roots: tuple[int, ...] = ()
    interpolations: dict[str, tuple[str, ...]] = field(default_factory=dict)
    skipped_primitives: tuple[str, ...] = ()


@dataclass(eq=False)
class GltfModel(Model):
    """A ``Model`` loaded from glTF, with the file's ``info``."""

    info: GltfInfo = field(default_factory=GltfInfo)


def load_gltf(path: str | os.PathLike[str], *, decode_images: bool = True) -> GltfModel:
    """Load a glTF 2.0 file: skeleton of every node, one clip per animation, mesh primitives, skins.

    Malformed input raises ``GltfFormatError`` (naming the file and the field), a missing or
    unreadable file ``FileReadError``. With ``decode_images=False`` (summaries: ``player info``)
    each image's header is read and checked but not its pixels: every texture is a read-only
    all-zero array of the image's shape.
    """
    path = as_path(path)
    try:
        document = load_document(path)
        return build_model(document, decode_images)
    except MemoryError:
        raise GltfFormatError(str(path), "", "the file needs more memory than is available") from None


def build_model(document: GltfDocument, decode_images: bool = True) -> GltfModel:
    """The model of a parsed document (``decode_images``: see ``load_gltf``)."""
    names = node_names(document)
    skeleton = load_skeleton(document, names)
    roots = scene_roots(document, parent_indices(document))
    shown = scene_members(document, roots, skeleton.parents)  # nodes of other scenes are not drawn
    animations = load_animations(document, names)
    meshes = load_meshes(document, decode_images)
    for loaded in animations:  # animated morph weights, at their largest key
        for track in loaded.clip.tracks:
            node = names.index(track.target) if track.path == "weights" else None
            mesh = None if node is None else document.items("nodes")[node].reference("mesh", "meshes", None)
            if mesh is not None:
                largest = np.abs(track.channel.values).reshape(track.channel.key_count, -1).max(axis=0)
                where = f"animations ({loaded.clip.name!r}) weights of nodes[{node}]"
                meshes.check_morph_reach(document, mesh, largest, where)
    skinned = load_skins(document, meshes, skeleton.parents)
    info = GltfInfo(
        nodes=document.count("nodes"),
        meshes=document.count("meshes"),
        primitives=meshes.primitive_count,
        skins=document.count("skins"),
        scene_roots=roots,
        interpolations={loaded.clip.name: loaded.interpolations for loaded in animations},
        skipped_primitives=tuple(meshes.skipped),
    )
    return GltfModel(
        path=document.label,
        skeleton=skeleton,
        clips={loaded.clip.name: loaded.clip for loaded in animations},
        meshes=skinned.meshes,
        node_meshes={node: drawn for node, drawn in skinned.node_meshes.items() if shown[node]},
        node_weights=meshes.node_weights(document),
        skins=skinned.skins,
        info=info,
    )


def gltf_summary(model: Model) -> dict[str, Any]:
    """A JSON-ready overview of a loaded glTF model (for ``player info``).

    ``{"file", "nodes", "meshes", "primitives", "skins", "animations": [{"name", "duration",
    "channels", "interpolations"}]}``; ``duration`` is the clip's ``end - start`` in seconds.
    """
    if not isinstance(model, GltfModel):
        raise InvalidArgumentError("gltf_summary needs a model returned by load_gltf", field="model")
    info = model.info
    return {
        "file": model.path,
        "nodes": info.nodes,
        "meshes": info.meshes,
        "primitives": info.primitives,
        "skins": info.skins,
        "animations": [
            {
                "name": name,
                "duration": clip.duration,
                "channels": len(clip.tracks),
                "interpolations": list(info.interpolations.get(name, ())),
            }
            for name, clip in model.clips.items()
        ],
    }
