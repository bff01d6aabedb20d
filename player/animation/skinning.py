"""Linear blend skinning, CPU side: ``Skin``, per-instance joint matrices and a reference skinner.

Conventions (those of ``Skeleton``): matrices act on column vectors, ``v' = M @ v``, stored as
ordinary row-major numpy arrays (translation in the last column); glTF's column-major
inverse-bind matrices are transposed when they are read.

Joint matrices are relative to the mesh node, as glTF 2.0 §3.7.3 defines them::

    joint_matrix[j] = inverse(world[mesh_node]) @ world[joints[j]] @ inverse_bind[j]

so a mesh drawn with its node's world matrix ends up with ``world[joints[j]] @
inverse_bind[j]``: the mesh node's own transform cancels, as the spec requires ("the transform
of the skinned mesh node MUST be ignored"). That is the frame of the reference skinner
(``skin_vertices``). The renderer does not cancel it in float32, which fails for a singular or
far mesh node: it draws under the instance's placement with ``draw_palette``, the joints'
matrices in the instance's frame and, last, the mesh node's (for unmoved vertices).

Blending (the contract the GPU shader follows too): a vertex with joints ``j`` and weights
``w`` (4 each) is moved by ``B = sum_k w[k] * M[j[k]] + (1 - sum_k w[k]) * R``, ``R`` the
mesh node's matrix (the identity in the mesh node's frame, ``skin_vertices``; the palette's
last entry when drawn). Loaded weights sum to 1 (to float32 rounding), which makes this plain
linear blend skinning; a vertex whose weights are all zero gets ``B = R``: it is not skinned
and follows the mesh node. (The shader divides the weighted sum by the weights' sum instead of
adding the rest of ``R``: drawn, ``R`` holds the mesh node's place, and 1e-7 of a node 1e7 out
moved vertices by a unit.) Normals use the inverse-transpose of B's 3×3 part and are
renormalized.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from player.animation.validation import all_finite, as_float_array, as_frame_array
from player.errors import InvalidArgumentError

#: Joint influences per vertex (one glTF JOINTS_0/WEIGHTS_0 set).
INFLUENCES = 4


@dataclass(frozen=True, eq=False)
class Skin:
    """The joints (node indices) that deform a mesh, with their inverse-bind matrices.

    ``joints`` (J,) int64 node indices, none repeated; ``inverse_bind`` (J, 4, 4) float64
    (identity when the file has none); ``skeleton`` the skeleton root node or None;
    ``mesh_node`` the node whose mesh this skin deforms (None for a skin no node uses);
    ``source`` the index of the skin in the file. A file's skin used by several nodes becomes
    one ``Skin`` per (skin, node) pair, which differ only in ``mesh_node``.
    """

    name: str
    joints: np.ndarray
    inverse_bind: np.ndarray
    skeleton: int | None = None
    mesh_node: int | None = None
    source: int | None = None

    def __post_init__(self) -> None:
        given = as_float_array(self.joints, "joints").reshape(-1)  # no booleans, text or NaN
        if given.size == 0:
            raise InvalidArgumentError("a skin needs at least one joint", field="joints")
        if (
            np.any(given != np.round(given))
            or np.any(given < 0)
            or np.any(given >= 2**53)
            or len(np.unique(given)) != len(given)
        ):
            raise InvalidArgumentError(
                "skin joints must be distinct, non-negative whole node indices", field="joints"
            )
        joints = given.astype(np.int64)
        for name in ("skeleton", "mesh_node"):
            node = getattr(self, name)
            if node is not None and (
                isinstance(node, bool) or not isinstance(node, int | np.integer) or node < 0
            ):
                raise InvalidArgumentError(
                    f"{name} must be None or a node index >= 0, got {node!r}", field=name
                )
        inverse_bind = np.array(self.inverse_bind, dtype=np.float64, copy=True)
        if inverse_bind.shape != (len(joints), 4, 4) or not np.all(np.isfinite(inverse_bind)):
            raise InvalidArgumentError(
                f"inverse_bind must be {len(joints)} finite 4×4 matrices, got shape {inverse_bind.shape}",
                field="inverse_bind",
            )
        joints.setflags(write=False)
        inverse_bind.setflags(write=False)
        object.__setattr__(self, "joints", joints)
        object.__setattr__(self, "inverse_bind", inverse_bind)

    @property
    def joint_count(self) -> int:
        """Number of joints J (the length of the joint-matrix palette)."""
        return len(self.joints)


def _posed(skin: Skin, world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``world`` (..., nodes, 4, 4) checked, and ``world[joints] @ inverse_bind`` (..., J, 4, 4),
    whose matrices must be finite (not the whole array: other nodes may be unused)."""
    world = as_frame_array(world, "world")  # the joints' matrices are checked below
    if world.ndim < 3 or world.shape[-2:] != (4, 4):
        raise InvalidArgumentError(
            f"world matrices must have shape (..., nodes, 4, 4), got {world.shape}", field="world"
        )
    nodes = world.shape[-3]
    if int(skin.joints.max()) >= nodes or (skin.mesh_node is not None and skin.mesh_node >= nodes):
        raise InvalidArgumentError(
            f"skin {skin.name!r} refers to nodes beyond the {nodes} world matrices", field="world"
        )
    posed = world[..., skin.joints, :, :] @ skin.inverse_bind
    if not all_finite(posed):
        raise InvalidArgumentError(
            f"skin {skin.name!r}: its joints' world matrices must be finite", field="world"
        )
    return world, posed


def joint_matrices(skin: Skin, world: np.ndarray, mesh_world: np.ndarray | None = None) -> np.ndarray:
    """Joint matrices (..., J, 4, 4) of every instance from node world matrices (..., nodes, 4, 4).

    ``inverse(mesh_world) @ world[joints] @ inverse_bind``; ``mesh_world`` (..., 4, 4) defaults
    to ``world[..., skin.mesh_node]`` (to the identity, i.e. world-space joint matrices, for a
    skin without a mesh node). One batched product: no loop over instances or joints.
    """
    world, posed = _posed(skin, world)
    if mesh_world is None:
        if skin.mesh_node is None:
            return posed
        mesh_world = world[..., skin.mesh_node, :, :]
    mesh_world = as_float_array(mesh_world, "mesh_world")  # one matrix an instance: cheap to check
    if mesh_world.shape[-2:] != (4, 4):
        raise InvalidArgumentError(
            f"mesh_world must have shape (..., 4, 4), got {mesh_world.shape}", field="mesh_world"
        )
    try:
        inverse = np.linalg.inv(mesh_world)
    except np.linalg.LinAlgError:
        raise InvalidArgumentError(
            "the mesh node's world matrix is singular (zero scale?)", field="mesh_world"
        ) from None
    return inverse[..., None, :, :] @ posed


def draw_palette(skin: Skin, world: np.ndarray, inverse_placement: np.ndarray, mesh_node: int) -> np.ndarray:
    """What a skinned mesh is drawn with (under each instance's placement as its model matrix,
    given inverted, (N, 4, 4)): its joint matrices in the instance's own frame,
    ``inverse(placement) @ world[joints] @ inverse_bind`` (N, J, 4, 4), and after them
    ``inverse(placement) @ world[mesh_node]``, the matrix of vertices no joint moves:
    (N, J + 1, 4, 4).

    glTF ignores a skinned mesh's own node transform (only the joints move its vertices), so
    nothing here inverts it: a mesh node of zero scale draws, and one far out costs no float32
    precision (drawn under that node and joints relative to it, it was refused, and shifted
    by cancellation 1e6 out)."""
    world, joints = _posed(skin, world)
    inverse_placement = as_float_array(inverse_placement, "inverse_placement")
    return inverse_placement[:, None] @ np.concatenate([joints, world[:, mesh_node, None]], axis=1)


def blend_matrices(joints: np.ndarray, weights: np.ndarray, matrices: np.ndarray) -> np.ndarray:
    """Per-vertex matrices (V, 4, 4): ``sum_k w[k] M[j[k]] + (1 - sum_k w[k]) I`` (module docstring)."""
    matrices = as_float_array(matrices, "matrices")
    if matrices.ndim != 3 or matrices.shape[1:] != (4, 4):
        raise InvalidArgumentError(
            f"joint matrices must have shape (J, 4, 4), got {matrices.shape}", field="matrices"
        )
    joints = np.asarray(joints)
    weights = as_float_array(weights, "weights")
    if joints.ndim != 2 or joints.shape[1] != INFLUENCES or weights.shape != joints.shape:
        raise InvalidArgumentError(
            f"joints and weights must both have shape (V, {INFLUENCES}), got {joints.shape} and "
            f"{weights.shape}",
            field="joints",
        )
    if joints.dtype.kind not in "iu":
        raise InvalidArgumentError(f"joints must be integers, got {joints.dtype}", field="joints")
    if joints.size and (int(joints.min()) < 0 or int(joints.max()) >= len(matrices)):
        raise InvalidArgumentError(
            f"joint indices must be in [0, {len(matrices)}), got {int(joints.min())}..{int(joints.max())}",
            field="joints",
        )
    blended = np.einsum("vk,vkij->vij", weights, matrices[joints.astype(np.int64)])
    blended += (1.0 - weights.sum(axis=1))[:, None, None] * np.eye(4)
    return blended


def skin_vertices(
    positions: np.ndarray,
    normals: np.ndarray | None,
    joints: np.ndarray,
    weights: np.ndarray,
    matrices: np.ndarray,
) -> tuple[np.ndarray, np.ndarray | None]:
    """The reference skinner: positions (V, 3) and unit normals (V, 3) (or None) of one instance.

    ``matrices`` (J, 4, 4) are one instance's joint matrices (``joint_matrices(...)[i]``);
    results are float64, in the mesh node's frame. A normal whose blended matrix is singular
    comes out zero.
    """
    positions = as_float_array(positions, "positions")
    if positions.ndim != 2 or positions.shape[1] != 3 or len(positions) != len(np.asarray(joints)):
        raise InvalidArgumentError(
            f"positions must have shape (V, 3) with V = {len(np.asarray(joints))}, got {positions.shape}",
            field="positions",
        )
    blended = blend_matrices(joints, weights, matrices)
    linear = blended[:, :3, :3]
    moved = np.einsum("vij,vj->vi", linear, positions) + blended[:, :3, 3]
    if normals is None:
        return moved, None
    normals = as_float_array(normals, "normals")
    if normals.shape != positions.shape:
        raise InvalidArgumentError(
            f"normals must have shape {positions.shape}, got {normals.shape}", field="normals"
        )
    # Cofactor matrix = det · inverse-transpose: columns a1×a2, a2×a0, a0×a1 of A's columns a_i.
    a0, a1, a2 = linear[:, :, 0], linear[:, :, 1], linear[:, :, 2]
    cofactor = np.stack([np.cross(a1, a2), np.cross(a2, a0), np.cross(a0, a1)], axis=2)
    determinant = np.einsum("vi,vi->v", a0, cofactor[:, :, 0])
    turned = np.einsum("vij,vj->vi", cofactor, normals) * np.sign(determinant)[:, None]
    lengths = np.linalg.norm(turned, axis=1, keepdims=True)
    unit = np.divide(turned, lengths, out=np.zeros_like(turned), where=lengths > 0)
    return moved, unit
