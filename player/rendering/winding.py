"""Which way a character's meshes face on screen: the sign of their model matrices' determinant.

A mirroring transform (a negative determinant: a negative scale on one axis, a mirrored node
or inverse-bind matrix, a negative instance scale) turns counter-clockwise triangles clockwise;
glTF 2.0 says the determinant of a node's global transform sets its winding. Culled as if
unmirrored, a single-sided material would show its inside. Each of a character's meshes is
classed once, from the rest pose, the placement and the clips' scale curves: ``FRONT`` (never
mirrored), ``MIRRORED`` (always) or ``VARIES`` (an animated scale that can reach zero, a
degenerate matrix, or nodes of both kinds in one draw). The renderer culls the first two with
GL and the last per fragment (``shaders/mesh.frag``).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np

from player.animation.clip import SCALE, Clip
from player.animation.curve_data import CurveData
from player.animation.extrapolation import CYCLE_OFFSET, LINEAR
from player.animation.skeleton import Skeleton
from player.animation.skinning import Skin

FRONT, MIRRORED, VARIES = 1, -1, 0


def _sign(determinants: np.ndarray) -> np.ndarray:
    """+1, -1, or 0 (degenerate) per determinant, as int64."""
    return np.sign(determinants).astype(np.int64)


def _span_extremes(coefficients: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Least and greatest value (S, D) of each span's cubic [A, B, C, D] (S, 4, D) on u in [0, 1]."""
    a, b, c, d = (coefficients[:, k] for k in range(4))
    candidates = [np.zeros_like(a), np.ones_like(a)]
    discriminant = b * b - 3.0 * a * c  # of p' = 3a u² + 2b u + c, over 4
    with np.errstate(divide="ignore", invalid="ignore"):
        root = np.sqrt(np.maximum(discriminant, 0.0))
        for sign in (-1.0, 1.0):
            u = np.where(a != 0.0, (-b + sign * root) / (3.0 * a), -c / (2.0 * b))
            candidates.append(np.where((discriminant >= 0.0) & np.isfinite(u), np.clip(u, 0.0, 1.0), 0.0))
    values = np.stack([((a * u + b) * u + c) * u + d for u in candidates])
    return values.min(axis=0), values.max(axis=0)


def scale_sign(data: CurveData) -> int:
    """Sign of det(S) at every time a scale channel gives: its keys, the cubics between them
    and its extrapolation. VARIES unless each axis keeps one sign, never reaching 0."""
    axis = np.sign(data.values[0])
    if np.any(axis == 0.0) or np.any(np.sign(data.values) != axis):
        return VARIES
    if len(data.coefficients):
        low, high = _span_extremes(data.coefficients)
        if np.any(np.where(axis > 0.0, low, -high) <= 0.0):  # a span reaches 0 on some axis
            return VARIES
    # Far out, linear extrapolation follows its slope and cycle_offset adds a cycle's change.
    heading = {
        LINEAR: (-data.slope_pre, data.slope_post),
        CYCLE_OFFSET: (-data.cycle_delta, data.cycle_delta),
    }
    for mode, end in ((data.pre, 0), (data.post, 1)):
        if mode in heading and np.any(heading[mode][end] * axis < 0.0):
            return VARIES
    return int(np.prod(axis))


def node_signs(skeleton: Skeleton, clips: Iterable[Clip]) -> np.ndarray:
    """Per node (J,), the sign of its world matrix's determinant in every pose the clips give.

    ``clips`` are those the instances play. Rotations and translations never change a sign; a
    node's scale channel sets its sign (``scale_sign``), and where some clips animate a node's
    scale and others keep its rest scale, all those signs must agree. Fixed matrix nodes keep
    their matrix's sign.
    """
    rest = _sign(np.linalg.det(skeleton.local_rest[:, :3, :3]))
    per_clip: list[dict[int, int]] = []
    for clip in clips:
        animated = {}
        for track in clip.tracks:
            if track.path == SCALE and skeleton.has(track.target):
                node = skeleton.index(track.target)
                if not skeleton.matrix_nodes[node]:
                    animated[node] = scale_sign(track.channel.data)
        per_clip.append(animated)
    local = rest.copy()
    for node in set().union(*per_clip):  # T · R · S: a unit quaternion's R has determinant 1
        signs = {animated.get(node, int(rest[node])) for animated in per_clip}
        local[node] = signs.pop() if len(signs) == 1 else VARIES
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
