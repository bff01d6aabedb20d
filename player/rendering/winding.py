"""Which way a character's meshes face on screen: the sign of their model matrices' determinant.

A mirroring transform (a negative determinant: a negative scale on one axis, a mirrored node
or inverse-bind matrix, a negative instance scale) turns counter-clockwise triangles clockwise;
glTF 2.0 says the determinant of a node's global transform sets its winding. Culled as if
unmirrored, a single-sided material would show its inside. Each of a character's meshes is
classed once, from the rest pose, the placement and the clips' scale keys: ``FRONT`` (never
mirrored), ``MIRRORED`` (always) or ``VARIES`` (an animated scale whose key signs change, a
degenerate matrix, or nodes of both kinds in one draw). The renderer culls the first two with
GL and the last per fragment (``shaders/mesh.frag``).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np

from player.animation.clip import SCALE, Clip
from player.animation.skeleton import Skeleton
from player.animation.skinning import Skin

FRONT, MIRRORED, VARIES = 1, -1, 0


def _sign(determinants: np.ndarray) -> np.ndarray:
    """+1, -1, or 0 (degenerate) per determinant, as int64."""
    return np.sign(determinants).astype(np.int64)


def _scale_sign(keys: np.ndarray) -> int:
    """Sign of det(S) over a scale channel's keys (K, 3): VARIES unless each axis keeps one sign."""
    signs = np.sign(keys)
    if np.any(signs == 0) or np.any(signs != signs[:1]):
        return VARIES
    return int(np.prod(signs[0]))


def node_signs(skeleton: Skeleton, clips: Iterable[Clip]) -> np.ndarray:
    """Per node (J,), the sign of its world matrix's determinant in every pose the clips give.

    Rotations and translations never change a sign; a scale channel sets its node's by its
    keys' signs (``VARIES`` when they change). Fixed matrix nodes keep their matrix's sign.
    """
    local = _sign(np.linalg.det(skeleton.local_rest[:, :3, :3]))
    animated: dict[int, list[int]] = {}
    for clip in clips:
        for track in clip.tracks:
            if track.path == SCALE and skeleton.has(track.target):
                node = skeleton.index(track.target)
                if not skeleton.matrix_nodes[node]:
                    animated.setdefault(node, []).append(_scale_sign(np.asarray(track.channel.values)))
    for node, signs in animated.items():  # T · R · S: a unit quaternion's R has determinant 1
        local[node] = signs[0] if len(set(signs)) == 1 else VARIES
    world = local.copy()
    for node in skeleton.order:
        parent = skeleton.parents[node]
        if parent >= 0:
            world[node] = world[parent] * local[node]
    return world


def _agree(signs: np.ndarray) -> int:
    """The common sign of a draw's matrices, or VARIES when they differ or one is degenerate."""
    first = int(signs[0])
    return first if np.all(signs == first) else VARIES


def mesh_winding(signs: np.ndarray, nodes: Sequence[int], skin: Skin | None, placement_sign: int) -> int:
    """FRONT, MIRRORED or VARIES for a mesh drawn at ``nodes`` (skinned by ``skin``), given the
    nodes' signs (``node_signs``) and the sign of the instances' placement.

    A skinned vertex moves by placement · world[joint] · inverse_bind (the mesh node cancels),
    so its sign comes from the joints.
    """
    if skin is None:
        per_matrix = signs[np.asarray(nodes, dtype=np.int64)]
    else:
        per_matrix = signs[skin.joints] * _sign(np.linalg.det(skin.inverse_bind[:, :3, :3]))
    return _agree(per_matrix * placement_sign)
