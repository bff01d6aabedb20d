"""What a model loader returns: a node hierarchy, its clips and (for meshes) geometry."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from player.animation.clip import Clip
from player.animation.skeleton import Skeleton
from player.animation.skinning import Skin
from player.errors import InvalidArgumentError


@dataclass(frozen=True, eq=False)
class MeshData:
    """One triangle mesh ready for upload: float32/uint32 arrays, optional attributes.

    ``positions`` (V, 3), ``normals`` (V, 3), ``indices`` (F, 3); ``colors`` (V, 4) in [0, 1],
    ``uvs`` (V, 2) and ``texture`` (H, W, 4) uint8 RGBA are None when the file has none;
    ``base_color`` is the material's RGBA factor. Skinned meshes also have ``joints`` (V, 4)
    uint16 (indices into their skin's joints), ``weights`` (V, 4) float32 (each row sums to 1,
    or is all zero for a vertex that follows the mesh node) and ``skin`` (an index into
    ``Model.skins``; None when the mesh is drawn rigidly).

    Material: ``alpha_mode`` is ``OPAQUE``, ``MASK`` (discard where alpha < ``alpha_cutoff``) or
    ``BLEND``; ``double_sided`` disables back-face culling. ``texture_wrap`` is (wrapS, wrapT) and
    ``texture_filter`` (magFilter, minFilter) as GL enums (33071 CLAMP_TO_EDGE, 33648 MIRRORED_REPEAT,
    10497 REPEAT; 9728 NEAREST, 9729 LINEAR, 9984-9987 mipmap modes), a filter None when the file
    leaves it to the renderer. Emission (glTF ``emissiveFactor`` × ``emissiveStrength``):
    ``emissive`` is linear RGB (each >= 0) added after lighting, which neither lights, vertex
    colours nor tints change; ``emissive_texture`` (H, W, 4) uint8, sRGB-encoded RGB, multiplies
    it, read at ``emissive_uvs`` (V, 2) where those differ from ``uvs`` (None: at ``uvs``), with
    its own ``emissive_wrap`` and ``emissive_filter``. Morph targets: ``morph_positions`` and
    ``morph_normals`` (T, V, 3) float32 displacements added as ``sum_t weight_t * target_t``
    (normals None when no target has them; zeros for a target without), ``morph_weights`` (T,)
    float64 default weights; all None without targets. ``flat_normals``: the loader made
    ``normals`` flat, one per triangle (the file had none); where such a mesh deforms (morph
    targets, a skin) the renderer shades each pixel with its triangle's normal as deformed, which
    stored normals cannot follow.
    """

    name: str
    positions: np.ndarray
    normals: np.ndarray
    indices: np.ndarray
    colors: np.ndarray | None = None
    uvs: np.ndarray | None = None
    texture: np.ndarray | None = None
    base_color: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    joints: np.ndarray | None = None
    weights: np.ndarray | None = None
    skin: int | None = None
    alpha_mode: str = "OPAQUE"
    alpha_cutoff: float = 0.5
    double_sided: bool = False
    texture_wrap: tuple[int, int] = (10497, 10497)
    texture_filter: tuple[int | None, int | None] = (None, None)
    morph_positions: np.ndarray | None = None
    morph_normals: np.ndarray | None = None
    morph_weights: np.ndarray | None = None
    flat_normals: bool = False
    emissive: tuple[float, float, float] = (0.0, 0.0, 0.0)
    emissive_texture: np.ndarray | None = None
    emissive_uvs: np.ndarray | None = None
    emissive_wrap: tuple[int, int] = (10497, 10497)
    emissive_filter: tuple[int | None, int | None] = (None, None)

    def morph_reach(self, weights: np.ndarray) -> float:
        """The largest coordinate the vertices can reach under morph weights (T,) of up to these
        sizes (inf where that overflows; the positions' own without targets): the GPU morphs in
        float32, where beyond ±3.4e38 a mesh vanishes."""
        rest = float(np.abs(self.positions).max(initial=0.0))
        if self.morph_positions is None or not self.morph_positions.size:
            return rest
        with np.errstate(over="ignore", invalid="ignore"):
            moved = np.abs(np.asarray(weights, dtype=np.float64)) @ np.abs(self.morph_positions).max(
                axis=(1, 2)
            )
            return float(rest + moved)


@dataclass(eq=False)
class Model:
    """A loaded file: ``skeleton`` (nodes), ``clips`` by name, ``meshes`` and which node draws which.

    ``node_meshes`` maps a node index to the indices of the meshes drawn at that node;
    ``node_weights`` a node index to the default morph weights its meshes take there instead of
    their own ``MeshData.morph_weights`` (glTF ``nodes[i].weights``); ``skins`` are the skins
    that deform meshes (``MeshData.skin`` indexes this list).
    """

    path: str
    skeleton: Skeleton
    clips: dict[str, Clip] = field(default_factory=dict)
    meshes: list[MeshData] = field(default_factory=list)
    node_meshes: dict[int, list[int]] = field(default_factory=dict)
    skins: list[Skin] = field(default_factory=list)
    node_weights: dict[int, np.ndarray] = field(default_factory=dict)

    def clip(self, name: str | None = None) -> Clip:
        """The clip called ``name``; without a name the first clip."""
        if not self.clips:
            raise InvalidArgumentError(f"{self.path}: has no animation clips")
        if name is None:
            return next(iter(self.clips.values()))
        if name not in self.clips:
            raise InvalidArgumentError(
                f"{self.path}: no clip named {name!r} (clips: {', '.join(self.clips)})", field="clip"
            )
        return self.clips[name]
