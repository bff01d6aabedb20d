"""glTF skins: ``Skin`` objects, the JOINTS_0/WEIGHTS_0 vertex attributes and which mesh each skin deforms.

Rules (glTF 2.0 §3.7.3), each violation a ``GltfFormatError`` naming the field:

- ``skin.joints``: at least one node index, in range, none repeated; the joints share one
  root (the spec's "common root"); ``skeleton``, when given, is that root or above it.
- ``inverseBindMatrices``: a FLOAT MAT4 accessor (transposed into our row-major convention),
  finite, last row ``[0, 0, 0, 1]`` (within 1e-6); it may hold more matrices than joints (the
  spec says "greater than or equal"), the first J are used; absent means identity matrices.
- A node's ``skin`` must be in range, and the node must have a ``mesh``; every drawable
  primitive of that mesh must have JOINTS_0 and WEIGHTS_0.
- ``JOINTS_0``: VEC4 UNSIGNED_BYTE or UNSIGNED_SHORT (returned as uint16); ``WEIGHTS_0``: VEC4
  FLOAT or normalized UNSIGNED_BYTE/UNSIGNED_SHORT (decoded c / 255, c / 65535; float32). Both
  or neither; as many elements as POSITION; weights finite and not negative.
- A joint index with a weight above zero must be below the skin's joint count. The index of a
  zero weight carries no meaning (exporters pad with anything): it is set to 0, as the spec
  says it SHOULD be, so no out-of-range index ever reaches the GPU.
- Weights whose sum is off by more than the official validator's tolerance (2e-7 per non-zero
  weight) are divided by their sum. The spec asks float weights to sum to 1 "as close as
  reasonably possible" and quantized ones to sum to exactly 255/65535; quantization rounding
  breaks that easily, and renormalizing is what the spec's own notes recommend, so it is done
  for every type. Sums within the tolerance are kept exactly as in the file.
- A vertex whose weights are all zero is left unskinned: it follows the mesh node (the
  blending rule of ``player.animation.skinning`` gives it the identity matrix).
- Several joints repeated in one vertex are simply added (the spec forbids it, but linear
  blending gives the same result as one merged weight).
- JOINTS_1/WEIGHTS_1 and further sets are read; each vertex's non-zero weights go into four
  slots (in set order), and a vertex with more than four non-zero weights is refused: the
  renderer blends four. Sets must run from 0 without a gap, each JOINTS_n with its WEIGHTS_n.

Shared skins: glTF lets several nodes use one skin, and the joint matrices depend on the mesh
node, so ``Model.skins`` holds one ``Skin`` per (skin, node) pair: first every skin of the
file in file order (``mesh_node`` = the first node using it, None when unused), then one more
entry for each further node that uses an already used skin. ``MeshData.skin`` is an index into
that list; a glTF mesh drawn by nodes with different skin entries (or by a skinned and an
unskinned node) gets one ``MeshData`` copy per entry (the arrays are shared, not copied).
"""

from __future__ import annotations

import dataclasses
import re
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from player.animation.skinning import INFLUENCES, Skin
from player.loaders.gltf.accessors import (
    FLOAT_ONLY,
    NORMALIZED_UNSIGNED,
    UNSIGNED_BYTE,
    UNSIGNED_SHORT,
    Format,
    read_accessor,
)
from player.loaders.gltf.container import GltfDocument, JsonObject
from player.loaders.model import MeshData

if TYPE_CHECKING:
    from player.loaders.gltf.meshes import LoadedMeshes

JOINT_FORMATS: tuple[Format, ...] = ((UNSIGNED_BYTE, False), (UNSIGNED_SHORT, False))
WEIGHT_FORMATS: tuple[Format, ...] = FLOAT_ONLY + NORMALIZED_UNSIGNED
#: Allowed |sum - 1| of a vertex's weights, per non-zero weight (glTF-Validator's threshold).
WEIGHT_SUM_TOLERANCE = 2e-7
#: Allowed deviation of an inverse-bind matrix's last row from [0, 0, 0, 1].
BOTTOM_ROW_TOLERANCE = 1e-6
_EXTRA_SET = re.compile(r"^(JOINTS|WEIGHTS)_([0-9]+)$")


@dataclass
class SkinnedMeshes:
    """The model's skins, its meshes with ``skin`` set (copies added where needed) and node → meshes."""

    skins: list[Skin]
    meshes: list[MeshData]
    node_meshes: dict[int, list[int]]


def vertex_influences(
    document: GltfDocument, attributes: JsonObject, count: int
) -> tuple[np.ndarray | None, np.ndarray | None]:
    """A primitive's influences as (V, 4) uint16 joints and (V, 4) float32 weights, checked
    (module rules); (None, None) when it has none. JOINTS_n/WEIGHTS_n sets past the first are
    read too, and each vertex's non-zero weights gathered into four slots (more is refused
    naming the vertex); zero-weight joint indices are set to 0."""
    sets = sorted({int(match.group(2)) for key in attributes.data if (match := _EXTRA_SET.match(key))})
    if not sets:
        return None, None
    if sets != list(range(len(sets))):  # the spec's set indices start at 0 and run on
        missing = next(n for n in range(len(sets) + 1) if n not in sets)
        raise document.error(
            attributes.at(f"JOINTS_{missing}"), f"missing: the sets must run 0 to {sets[-1]}"
        )
    parts = [_influence_set(document, attributes, count, n) for n in sets]
    joints = np.concatenate([joint for joint, _ in parts], axis=1)
    weights = np.concatenate([weight for _, weight in parts], axis=1)
    where = f"{attributes.at('WEIGHTS_0')}"
    if weights.shape[1] > INFLUENCES:  # the non-zero weights first, in their order, four kept
        order = np.argsort(weights == 0.0, axis=1, kind="stable")
        joints = np.take_along_axis(joints, order, axis=1)
        weights = np.take_along_axis(weights, order, axis=1)
        over = weights[:, INFLUENCES:].any(axis=1)
        if over.any():
            vertex = int(np.argmax(over))
            raise document.error(
                where,
                f"vertex {vertex} has {int((weights[vertex] > 0).sum())} joint influences; at most "
                f"{INFLUENCES} per vertex are supported",
            )
        joints, weights = joints[:, :INFLUENCES], weights[:, :INFLUENCES]
    sums = weights.sum(axis=1)
    off = (sums > 0) & (np.abs(sums - 1.0) > WEIGHT_SUM_TOLERANCE * (weights > 0).sum(axis=1))
    weights = weights / np.where(off, sums, 1.0)[:, None]  # not in place: shared; x / 1.0 is x
    joints = np.where(weights > 0, joints, 0).astype(np.uint16)
    return joints, weights.astype(np.float32)


def _influence_set(
    document: GltfDocument, attributes: JsonObject, count: int, number: int
) -> tuple[np.ndarray, np.ndarray]:
    """JOINTS_n and WEIGHTS_n (V, 4) as read, both given, one per vertex, weights finite and
    not negative."""
    joints_key, weights_key = f"JOINTS_{number}", f"WEIGHTS_{number}"
    joints_index = attributes.integer(joints_key, None)
    weights_index = attributes.integer(weights_key, None)
    if joints_index is None or weights_index is None:
        present, missing = (joints_key, weights_key) if weights_index is None else (weights_key, joints_key)
        raise document.error(attributes.at(missing), f"missing: {present} needs {missing} with it")
    joints = read_accessor(document, joints_index, attributes.at(joints_key), ("VEC4",), JOINT_FORMATS)
    weights = read_accessor(document, weights_index, attributes.at(weights_key), ("VEC4",), WEIGHT_FORMATS)
    for key, values in ((joints_key, joints), (weights_key, weights)):
        if len(values) != count:
            raise document.error(attributes.at(key), f"has {len(values)} elements, POSITION has {count}")
    where = f"{attributes.at(weights_key)} (accessors[{weights_index}])"
    bad = ~np.isfinite(weights).all(axis=1)
    if bad.any():
        raise document.error(where, f"vertex {int(np.argmax(bad))} has a NaN or infinite weight")
    negative = (weights < 0).any(axis=1)
    if negative.any():
        vertex = int(np.argmax(negative))
        raise document.error(where, f"vertex {vertex} has a negative weight: {weights[vertex].tolist()}")
    return joints, weights


def load_skin(document: GltfDocument, index: int, parents: np.ndarray) -> Skin:
    """Skin ``index`` of the file, checked (module rules), with no mesh node yet."""
    skin = document.item("skins", index)
    skin.list("joints", min_items=1)
    joints = np.array(skin.references("joints", "nodes"), dtype=np.int64)
    matrices_index = skin.integer("inverseBindMatrices", None)
    if matrices_index is None:
        inverse_bind = np.tile(np.eye(4), (len(joints), 1, 1))
    else:
        inverse_bind = inverse_bind_matrices(document, skin, matrices_index, len(joints))
    skeleton = skin.reference("skeleton", "nodes", None)
    check_hierarchy(document, skin, joints, skeleton, parents)
    name = skin.string("name", "") or f"skin{index}"
    return Skin(name, joints, inverse_bind, skeleton, None, index)


def inverse_bind_matrices(document: GltfDocument, skin: JsonObject, index: int, count: int) -> np.ndarray:
    """The first ``count`` matrices of the ``inverseBindMatrices`` accessor, row-major, checked."""
    field = skin.at("inverseBindMatrices")
    where = f"{field} (accessors[{index}])"
    matrices = read_accessor(document, index, field, ("MAT4",), FLOAT_ONLY)
    if len(matrices) < count:
        raise document.error(where, f"has {len(matrices)} matrices, fewer than the {count} joints")
    matrices = matrices[:count]
    bad = ~np.isfinite(matrices).all(axis=(1, 2))
    if bad.any():
        raise document.error(where, f"matrix {int(np.argmax(bad))} is NaN or infinite")
    bottom = np.abs(matrices[:, 3] - [0.0, 0.0, 0.0, 1.0]).max(axis=1) > BOTTOM_ROW_TOLERANCE
    if bottom.any():
        row = int(np.argmax(bottom))
        raise document.error(
            where, f"matrix {row} has last row {matrices[row, 3].tolist()}, not [0, 0, 0, 1]"
        )
    return matrices


def check_hierarchy(
    document: GltfDocument, skin: JsonObject, joints: np.ndarray, skeleton: int | None, parents: np.ndarray
) -> None:
    """The joints share one root node; ``skeleton`` is an ancestor of (or is) every joint."""
    current = joints.copy()
    found = current == skeleton
    while np.any(parents[current] != -1):
        current = np.where(parents[current] != -1, parents[current], current)
        found |= current == skeleton
    if np.any(current != current[0]):
        other = int(np.argmax(current != current[0]))
        raise document.error(
            skin.at("joints"),
            f"joints {int(joints[0])} and {int(joints[other])} are in different node trees (roots "
            f"{int(current[0])} and {int(current[other])}): a skin's joints need a common root",
        )
    if skeleton is not None and not found.all():
        joint = int(joints[np.argmax(~found)])
        raise document.error(
            skin.at("skeleton"),
            f"node {skeleton} is not joint {joint} or one of its ancestors (the skeleton must be "
            "the joints' common root or above it)",
        )


def check_joint_range(
    document: GltfDocument,
    primitive: JsonObject,
    mesh: MeshData,
    skin: Skin,
    user: str,
    sources: np.ndarray | None = None,
) -> None:
    """Every weighted joint index of ``mesh`` is below the joint count of ``skin``; a bad one is
    named by the file's vertex number (``sources``: the file's vertex behind each mesh vertex)."""
    attributes = primitive.object("attributes")
    if mesh.joints is None or mesh.weights is None:
        raise document.error(
            attributes.location, f"missing JOINTS_0/WEIGHTS_0: the primitive is drawn by skinned {user}"
        )
    bad = (mesh.weights > 0) & (mesh.joints >= skin.joint_count)
    if bad.any():
        bad_vertices = np.flatnonzero(bad.any(axis=1))
        file_vertices = bad_vertices if sources is None else sources[bad_vertices]
        vertex = int(bad_vertices[np.argmin(file_vertices)])  # the first in the file's own order
        slot = int(np.argmax(bad[vertex]))
        raise document.error(
            f"{attributes.at('JOINTS_0')} (accessors[{attributes.integer('JOINTS_0')}])",
            f"vertex {int(file_vertices.min())} uses joint {int(mesh.joints[vertex, slot])} (weight "
            f"{float(mesh.weights[vertex, slot]):.6g}), but skins[{skin.source}] of {user} has only "
            f"{skin.joint_count} joints",
        )


def load_skins(document: GltfDocument, loaded: LoadedMeshes, parents: np.ndarray) -> SkinnedMeshes:
    """Every skin, one entry per (skin, node) pair, and the meshes bound to them (module docstring)."""
    base = [load_skin(document, index, parents) for index in range(document.count("skins"))]
    skins = list(base)
    entry_of_node: dict[int, int] = {}
    used: set[int] = set()
    for index, node in enumerate(document.items("nodes")):
        skin_index = node.reference("skin", "skins", None)
        if skin_index is None:
            continue
        if node.reference("mesh", "meshes", None) is None:
            raise document.error(node.at("skin"), "a node with a skin must also have a mesh")
        if skin_index in used:
            entry_of_node[index] = len(skins)
            skins.append(dataclasses.replace(base[skin_index], mesh_node=index))
        else:
            used.add(skin_index)
            entry_of_node[index] = skin_index
            skins[skin_index] = dataclasses.replace(base[skin_index], mesh_node=index)
    meshes = list(loaded.meshes)
    owner: dict[int, int | None] = {}
    copies: dict[tuple[int, int | None], int] = {}
    node_meshes: dict[int, list[int]] = {}
    for node, indices in loaded.node_meshes(document).items():
        entry = entry_of_node.get(node)
        placed = []
        for mesh in indices:
            if mesh not in owner:
                owner[mesh] = entry
                meshes[mesh] = bind(document, loaded, mesh, skins, entry, node)
            if owner[mesh] == entry:
                placed.append(mesh)
                continue
            if (mesh, entry) not in copies:
                copies[(mesh, entry)] = len(meshes)
                meshes.append(bind(document, loaded, mesh, skins, entry, node))
            placed.append(copies[(mesh, entry)])
        node_meshes[node] = placed
    return SkinnedMeshes(skins, meshes, node_meshes)


def bind(
    document: GltfDocument, loaded: LoadedMeshes, mesh: int, skins: list[Skin], entry: int | None, node: int
) -> MeshData:
    """``loaded.meshes[mesh]`` with ``skin`` set to ``entry``, its joint indices checked against it.

    At a node without a skin (``entry`` None) the mesh is drawn rigidly there, so its joints and
    weights are dropped: they mean nothing without a skin (glTF 2.0 §3.7.3).
    """
    data = loaded.meshes[mesh]
    if entry is None:
        return dataclasses.replace(data, skin=None, joints=None, weights=None)
    check_joint_range(
        document, loaded.primitives[mesh], data, skins[entry], f"nodes[{node}]", loaded.vertex_sources[mesh]
    )
    return dataclasses.replace(data, skin=entry)
