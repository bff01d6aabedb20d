"""The glTF node hierarchy as a ``Skeleton``: unique names, parents from ``children``, rest TRS.

Naming rule (clips target nodes by name, so names must be unique and non-empty): a node's
base name is its ``name``, or ``node{i}`` when it has none (or an empty one). Nodes are taken
in index order; the first node with a base name keeps it, a later node with the same base
name becomes ``{base}#{i}`` (``i`` its index), with ``#{i}`` appended again in the unlikely
case that this is itself some node's base name or already taken.

Every node of the file is in the skeleton, in file order (node indices stay valid). Nodes that
no parent lists are roots, whether or not the default scene lists them; ``scene_roots`` says
which roots the default scene (``scene``, else 0) shows.
"""

from __future__ import annotations

import numpy as np

from player.animation.skeleton import Skeleton, hierarchy_levels
from player.errors import InvalidArgumentError
from player.loaders.gltf.container import GltfDocument
from player.loaders.hierarchy import hierarchy_problem

#: Allowed deviation of a node matrix's last row from [0, 0, 0, 1] (as for inverse-bind matrices).
LAST_ROW_TOLERANCE = 1e-6


def unique_names(bases: list[str]) -> list[str]:
    """Unique names from base names: the first keeps its base, later ones get ``#{index}``."""
    reserved = set(bases)
    taken: set[str] = set()
    names = []
    for index, base in enumerate(bases):
        name = base
        if name in taken:
            name = f"{base}#{index}"
            while name in taken or name in reserved:
                name += f"#{index}"
        taken.add(name)
        names.append(name)
    return names


def node_names(document: GltfDocument) -> list[str]:
    """Every node's unique, non-empty name (see the module docstring for the rule)."""
    bases = []
    for index, node in enumerate(document.items("nodes")):
        name = node.string("name", "")
        bases.append(name or f"node{index}")
    return unique_names(bases)


def parent_indices(document: GltfDocument) -> np.ndarray:
    """Each node's parent (-1 for roots) from the ``children`` lists; two parents raise."""
    nodes = document.items("nodes")
    parents = np.full(len(nodes), -1, dtype=np.int64)
    for index, node in enumerate(nodes):
        for child in node.references("children", "nodes", []):
            if child == index:
                raise document.error(node.at("children"), f"node {index} lists itself as a child")
            if parents[child] != -1:
                raise document.error(
                    node.at("children"),
                    f"node {child} already has parent {int(parents[child])}: a node has one parent",
                )
            parents[child] = index
    return parents


def rest_transforms(
    document: GltfDocument,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict[int, np.ndarray]]:
    """Rest translation (N, 3), rotation (N, 4) x, y, z, w, scale (N, 3) and the ``matrix`` nodes.

    ``matrix`` is column-major in the file; it is returned as a row-major (column-vector
    convention, ``v' = M @ v``) 4×4 array, i.e. the file's 16 numbers reshaped and transposed.
    """
    nodes = document.items("nodes")
    translation = np.zeros((len(nodes), 3))
    rotation = np.tile([0.0, 0.0, 0.0, 1.0], (len(nodes), 1))
    scale = np.ones((len(nodes), 3))
    matrices: dict[int, np.ndarray] = {}
    for index, node in enumerate(nodes):
        matrix = node.numbers("matrix", 16, None)
        has_trs = any(node.has(key) for key in ("translation", "rotation", "scale"))
        if matrix is not None and has_trs:
            raise document.error(
                node.at("matrix"), "a node has either a matrix or translation/rotation/scale"
            )
        if matrix is not None:
            matrices[index] = np.array(matrix).reshape(4, 4).T
            last = matrices[index][3]
            if np.abs(last - (0.0, 0.0, 0.0, 1.0)).max() > LAST_ROW_TOLERANCE:
                raise document.error(  # glTF: a node matrix decomposes into TRS, so it is affine
                    node.at("matrix"), f"has last row {last.tolist()}, not [0, 0, 0, 1] (not affine)"
                )
            matrices[index][3] = (0.0, 0.0, 0.0, 1.0)  # within rounding: exactly affine from here on
        translation[index] = node.numbers("translation", 3, (0.0, 0.0, 0.0))
        rotation[index] = node.numbers("rotation", 4, (0.0, 0.0, 0.0, 1.0))
        scale[index] = node.numbers("scale", 3, (1.0, 1.0, 1.0))
        if not np.any(rotation[index]):
            raise document.error(node.at("rotation"), "a zero-length quaternion is not a rotation")
    # Scaled so the largest component is 1: huge (1e300) components normalize without overflow.
    rotation /= np.abs(rotation).max(axis=1, keepdims=True)
    return translation, rotation, scale, matrices


def scene_roots(document: GltfDocument, parents: np.ndarray) -> tuple[int, ...]:
    """The root nodes of the default scene (``scene``, else scene 0; none without scenes)."""
    if not document.items("scenes"):
        if document.root.has("scene"):
            document.root.reference("scene", "scenes")
        return ()
    scene_index = document.root.reference("scene", "scenes", 0)
    scene = document.item("scenes", scene_index)
    roots = scene.references("nodes", "nodes", [])
    for position, node in enumerate(roots):
        if parents[node] != -1:
            raise document.error(
                f"{scene.at('nodes')}[{position}]",
                f"node {node} is not a root (its parent is {int(parents[node])})",
            )
    return tuple(roots)


def scene_members(document: GltfDocument, roots: tuple[int, ...], parents: np.ndarray) -> np.ndarray:
    """Which nodes (bool per node) belong to the default scene: its roots and their descendants.

    A file without scenes is a library of nodes (glTF 2.0 §3.5): then every node counts.
    """
    if not document.items("scenes"):
        return np.ones(len(parents), dtype=bool)
    member = np.zeros(len(parents), dtype=bool)
    member[list(roots)] = True
    for level in hierarchy_levels(parents)[1:]:  # parents before children
        member[level] = member[parents[level]]
    return member


def load_skeleton(document: GltfDocument, names: list[str]) -> Skeleton:
    """The ``Skeleton`` of every node (named ``names``); a cycle in ``children`` or a hierarchy
    deeper than ``hierarchy.MAX_DEPTH`` raises."""
    parents = parent_indices(document)
    problem = hierarchy_problem(parents.tolist())
    if problem is not None:
        node, reason = problem
        raise document.error(f"nodes[{node}]", reason)
    translation, rotation, scale, matrices = rest_transforms(document)
    try:
        return Skeleton(names, parents, translation, rotation, scale, matrices)
    except InvalidArgumentError as failure:
        where = f"nodes[{failure.key}]" if failure.key is not None else "nodes"
        raise document.error(where, str(failure)) from None
