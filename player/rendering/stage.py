"""What is on stage: characters (models, clips, instances) turned into draw batches per frame.

Everything here is CPU work and GL-free: for a time ``t`` every instance's playhead is mapped
to a clip time, every clip samples all its instances in one call, poses go through the node
hierarchy for all instances at once, and each mesh gets one batch of world matrices (one
instanced draw call). No Python loop runs over instances.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np

from player.animation.binding import PoseBinding
from player.animation.clip import Clip
from player.animation.looping import wrap_playhead
from player.animation.root_motion import translated_nodes
from player.animation.sampler import Sampler
from player.animation.skeleton import Skeleton
from player.animation.skinning import Skin, draw_palette
from player.animation.validation import FLOAT32_MAX, as_float_array, one_time, per_instance
from player.errors import InvalidArgumentError, TimeRangeError
from player.loaders.model import MeshData, Model
from player.maths.colour import srgb_to_linear
from player.rendering.winding import FRONT, mesh_winding, node_signs

WHITE = np.ones(4)


@dataclass(frozen=True, eq=False)
class MeshBatch:
    """One instanced draw: ``mesh`` (index into ``Stage.meshes``), world ``matrices`` (M, 4, 4),
    linear ``tints`` (M, 4), for skinned meshes each instance's joint ``palette`` (M, J, 4, 4),
    and, where a clip animates its node's morph ``weights`` or a node gives its own defaults
    (glTF ``nodes[i].weights``), those weights (M, T)."""

    mesh: int
    matrices: np.ndarray
    tints: np.ndarray
    palette: np.ndarray | None = None
    morph_weights: np.ndarray | None = None
    #: How its triangles face on screen (``winding``: FRONT, MIRRORED or VARIES per instance).
    winding: int = FRONT


@dataclass(frozen=True)
class Light:
    """A light in linear RGB: ``direction`` (unit, the way light travels) for directional ones."""

    kind: str
    color: np.ndarray
    direction: np.ndarray | None = None


@dataclass(frozen=True)
class Environment:
    """Background (sRGB), lights, and the ground (pattern, sRGB colours, size; None to hide it)."""

    background: tuple[float, float, float] = (0.05, 0.06, 0.08)
    lights: tuple[Light, ...] = (
        Light(
            "directional",
            np.array([1.0, 0.96, 0.9]),
            np.array([-0.4, -1.0, -0.3]) / np.linalg.norm([0.4, 1.0, 0.3]),
        ),
        Light("ambient", np.array([0.22, 0.24, 0.28])),
    )
    ground_pattern: str | None = "checker"
    ground_colors: tuple[tuple[float, ...], tuple[float, ...]] = ((0.30, 0.31, 0.33), (0.24, 0.25, 0.27))
    ground_size: float | None = None


def bone_mesh() -> MeshData:
    """A unit box from y=0 to y=1 (x, z in ±0.5): scaled along each parent→child bone."""
    corners = np.array([[x, y, z] for x in (-0.5, 0.5) for y in (0.0, 1.0) for z in (-0.5, 0.5)])
    faces = [  # (axis, sign) → the 4 corners of that face, counter-clockwise seen from outside
        (0, -1, [0, 1, 3, 2]), (0, 1, [4, 6, 7, 5]), (1, -1, [0, 2, 6, 4]),
        (1, 1, [1, 5, 7, 3]), (2, -1, [0, 4, 5, 1]), (2, 1, [2, 3, 7, 6]),
    ]  # fmt: skip
    positions, normals, indices = [], [], []
    for axis, sign, quad in faces:
        normal = np.zeros(3)
        normal[axis] = sign
        base = len(positions)
        positions += [corners[i] for i in quad]
        normals += [normal] * 4
        indices += [[base, base + 1, base + 2], [base, base + 2, base + 3]]
    return MeshData(
        "bone",
        np.array(positions, dtype=np.float32),
        np.array(normals, dtype=np.float32),
        np.array(indices, dtype=np.uint32),
        base_color=(0.85, 0.78, 0.62, 1.0),
    )


def tree_extents(roots: np.ndarray, poses: list[np.ndarray]) -> np.ndarray:
    """Per node (N,), the largest side of its tree's joints' bounding box over ``poses`` (each
    (N, 4, 4) world matrices): bones are sized by their own figure, so a prop or a second
    figure far away (a second BVH root) no longer makes every bone thick."""
    order = np.argsort(roots, kind="stable")
    starts = np.flatnonzero(np.r_[True, np.diff(roots[order]) != 0])
    extents = np.zeros(len(starts))
    for pose in poses:
        positions = pose[order, :3, 3]
        sides = np.maximum.reduceat(positions, starts) - np.minimum.reduceat(positions, starts)
        extents = np.maximum(extents, sides.max(axis=1))
    return extents[np.searchsorted(roots[order][starts], roots)]


def bone_matrices(
    world: np.ndarray, child_translation: np.ndarray, parents: np.ndarray, width: float | np.ndarray
) -> np.ndarray:
    """Matrices (N, B, 4, 4) placing the unit bone box from each parent joint to its child.

    ``child_translation`` (N, B, 3) is each child's local translation (the bone in the parent's
    frame); the box's +Y axis is turned onto it (shortest rotation) and stretched to its length.
    A bone of no length (a child animated onto its parent) collapses to a point, drawing nothing:
    it had drawn as a flat square of the bone's width.
    """
    length = np.linalg.norm(child_translation, axis=-1)
    width = np.where(length > 1e-12, width, 0.0)
    direction = child_translation / np.maximum(length, 1e-12)[..., None]
    y = np.array([0.0, 1.0, 0.0])
    axis = np.cross(y, direction)
    cos = direction[..., 1]
    # Rodrigues with k = axis (unnormalized, |k| = sin): R = I + [k] + [k]^2 / (1 + cos).
    k = np.zeros((*axis.shape[:-1], 3, 3))
    k[..., 0, 1], k[..., 0, 2], k[..., 1, 2] = -axis[..., 2], axis[..., 1], -axis[..., 0]
    k = k - np.swapaxes(k, -1, -2)
    flipped = cos < -1.0 + 1e-9  # pointing straight down: turn half way round x
    rotation = np.eye(3) + k + (k @ k) / np.where(flipped, 1.0, 1.0 + cos)[..., None, None]
    rotation[flipped] = np.diag([1.0, -1.0, -1.0])
    local = np.zeros((*child_translation.shape[:-1], 4, 4))
    local[..., :3, :3] = rotation * np.stack([width, length, width], -1)[..., None, :]
    local[..., 3, 3] = 1.0
    return world[:, parents] @ local


@dataclass(eq=False)
class ClipGroup:
    """The instances of one character that play one clip: its sampler and node binding."""

    clip: Clip
    members: np.ndarray
    sampler: Sampler
    binding: PoseBinding


def _check_morph_reach(model: Model, clips: list[Clip]) -> None:
    """Refuse clips whose morph weight keys move a mesh's vertices beyond float32 (weights of
    1e300 from a clip file made the mesh vanish, exit 0); the file loaders check their own."""
    for clip in clips:
        for track in clip.tracks:
            if track.path != "weights" or not model.skeleton.has(track.target):
                continue
            channel = track.channel
            largest = np.abs(np.asarray(channel.values)).reshape(channel.key_count, -1).max(axis=0)
            node = model.skeleton.index(track.target)
            for mesh in model.node_meshes.get(node, []):
                data = model.meshes[mesh]
                targets = 0 if data.morph_positions is None else len(data.morph_positions)
                if targets == len(largest) and not data.morph_reach(largest) <= FLOAT32_MAX:
                    raise InvalidArgumentError(
                        f"clip {clip.name!r}: {track.target}/weights keys up to {float(largest.max()):g} "
                        f"move the vertices of mesh {data.name!r} beyond the ±3.4e38 that float32 "
                        "drawing holds",
                        field="weights",
                    )


@dataclass(eq=False)
class Character:
    """A crowd of one model: N instances with positions, offsets, speeds, clips and tints.

    ``meshes`` are drawn at ``mesh_nodes`` (pairs of a mesh index into the stage's list and the
    node indices that draw it); BVH skeletons draw a bone per parent→child segment instead.
    """

    name: str
    skeleton: Skeleton
    positions: np.ndarray
    time_offsets: np.ndarray
    speeds: np.ndarray
    tints: np.ndarray
    scale: float
    groups: list[ClipGroup]
    mesh_nodes: list[tuple[int, np.ndarray]]
    mesh_skins: dict[int, Skin] = field(default_factory=dict)
    morph_defaults: dict[int, np.ndarray] = field(default_factory=dict)
    #: Nodes whose morph defaults are their own (glTF ``nodes[i].weights``), not their mesh's.
    weighted_nodes: frozenset[int] = frozenset()
    #: Per mesh, how its triangles face on screen (``winding``; meshes not listed: FRONT).
    mesh_windings: dict[int, int] = field(default_factory=dict)
    #: Per node, the sign of its world matrix's determinant over the clips played
    #: (``winding.node_signs``: 0 where it can change or reach zero); None until added.
    node_signs: np.ndarray | None = None
    bone_mesh: int | None = None
    bone_pairs: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), dtype=np.int64))
    #: Each bone's width (B,): 3.5 % of its tree's extent (``tree_extents``).
    bone_width: float | np.ndarray = 0.1
    #: Where the character came from, named in errors found while drawing it: its model's file,
    #: or what its builder says (``CLIP on MODEL``, ``SCENE: characters[i]``).
    source: str = ""
    #: The morph-target meshes it draws (index into the stage's list → data), whose morphed
    #: vertices each frame must stay within float32 (``batches``).
    morph_meshes: dict[int, MeshData] = field(default_factory=dict)

    @property
    def count(self) -> int:
        """Number of instances."""
        return len(self.positions)

    @cached_property
    def placement(self) -> np.ndarray:
        """Instance matrices (N, 4, 4): scale, then move onto the instance's spot (made once)."""
        matrices = np.zeros((self.count, 4, 4))
        matrices[:, [0, 1, 2], [0, 1, 2]] = self.scale
        matrices[:, :3, 3] = self.positions
        matrices[:, 3, 3] = 1.0
        return matrices

    @cached_property
    def inverse_placement(self) -> np.ndarray:
        """The placements inverted (N, 4, 4; a scale and a move, never singular; made once):
        skinned meshes' joint matrices are drawn in each instance's frame."""
        return np.linalg.inv(self.placement)

    @cached_property
    def rest_world(self) -> np.ndarray:
        """World matrices (N, nodes, 4, 4) of every instance standing in the rest pose (made once)."""
        return self.placement[:, None] @ self.skeleton.rest_world()

    def playheads(self, members: np.ndarray, t: float) -> np.ndarray:
        """Clip times before looping, ``offset + speed · t``, of instances ``members`` at stage
        time ``t``; a time so large that they overflow raises ``InvalidArgumentError``."""
        with np.errstate(over="ignore", invalid="ignore"):
            heads = self.time_offsets[members] + self.speeds[members] * t
        if not np.isfinite(heads).all():
            raise InvalidArgumentError(
                f"time {t:g} s is too large: offset + speed x time overflows float64", field="time"
            )
        return heads

    def pose(self, t: float, loop: str) -> tuple[np.ndarray, np.ndarray, dict[int, np.ndarray]]:
        """World matrices (N, nodes, 4, 4), local translations (N, nodes, 3) and animated morph
        weights (node → (N, T)) of every instance at time ``t``."""
        skeleton = self.skeleton
        world = np.empty((self.count, skeleton.count, 4, 4))
        translation = np.empty((self.count, skeleton.count, 3))
        weights: dict[int, np.ndarray] = {}
        if not self.groups:
            world[:] = self.rest_world
            translation[:] = skeleton.translation
        for group in self.groups:
            playheads = self.playheads(group.members, t)
            clip = group.clip
            times = wrap_playhead(playheads, clip.start, clip.end, loop)
            pose = group.sampler.sample(times, mode="sequential")
            local = group.binding.local_transforms(pose)
            if len(group.members) == self.count:  # one clip for everyone: write in place
                skeleton.world_from_trs(
                    local.translation, local.rotation, local.scale, base=self.placement, out=world
                )
            else:
                world[group.members] = skeleton.world_from_trs(
                    local.translation, local.rotation, local.scale, base=self.placement[group.members]
                )
            translation[group.members] = local.translation
            for columns in pose.layout.scalar_columns:
                if columns.path == "weights" and skeleton.has(columns.target):
                    node = skeleton.index(columns.target)
                    default = self.morph_defaults.get(node)
                    if default is None or len(default) != columns.stop - columns.start:
                        continue
                    node_weights = weights.setdefault(
                        node, np.broadcast_to(default, (self.count, len(default))).copy()
                    )
                    node_weights[group.members] = pose.scalars[:, columns.start : columns.stop]
        return world, translation, weights

    def morph_weights(
        self, nodes: np.ndarray, animated: dict[int, np.ndarray] | None = None
    ) -> np.ndarray | None:
        """Morph weights (N · len(nodes), T), instance-major like the rows, of a mesh drawn at
        ``nodes``: ``animated`` ones (node → (N, T)) where given, else each node's defaults.
        None when every node takes the mesh's own weights (the mesh then supplies them)."""
        animated = {} if animated is None else animated
        if not any(node in animated or node in self.weighted_nodes for node in nodes):
            return None
        defaults = self.morph_defaults
        per_node = [
            animated.get(node, np.broadcast_to(defaults[node], (self.count, *defaults[node].shape)))
            for node in nodes
        ]
        return np.stack(per_node, axis=1).reshape(self.count * len(nodes), per_node[0].shape[-1])

    def _check_morph_weights(self, mesh: MeshData, weights: np.ndarray, t: float) -> None:
        """Refuse a frame whose morph weights (M, T) move ``mesh``'s vertices beyond float32:
        between keys (tangents) or past them (extrapolation) the weights can outgrow the keys,
        and the GPU's float32 morph drew nothing there."""
        largest = np.abs(weights).max(axis=0)
        if not mesh.morph_reach(largest) <= FLOAT32_MAX:
            raise InvalidArgumentError(
                f"{self.source or self.name}: at t = {t:g} s the morph weights of mesh {mesh.name!r} "
                f"(up to {float(largest.max()):g}) move its vertices beyond the ±3.4e38 that float32 "
                "drawing holds",
                field="time",
            )

    def batches(self, t: float, loop: str) -> list[MeshBatch]:
        """One batch per mesh of this character at time ``t``; a ``TimeRangeError`` names the
        character's source (``TimeRangeError.of``), as its other errors found while drawing do."""
        try:
            world, translation, weights = self.pose(t, loop)
        except TimeRangeError as failure:
            raise failure.of(self.source or self.name) from None
        batches = []
        for mesh, nodes in self.mesh_nodes:
            tints = np.repeat(self.tints, len(nodes), axis=0)
            skin = self.mesh_skins.get(mesh)
            palette = None
            if skin is None:
                matrices = world[:, nodes].reshape(-1, 4, 4)
            else:  # one node per skinned mesh, drawn under the placement only
                matrices = self.placement
                try:
                    palette = draw_palette(skin, world, self.inverse_placement, int(nodes[0]))
                except InvalidArgumentError as failure:  # joints' matrices not finite: which model
                    raise InvalidArgumentError(
                        f"{self.source or self.name}: {failure}", field=failure.field
                    ) from None
            morph = self.morph_weights(nodes, weights)
            if morph is not None and mesh in self.morph_meshes:
                self._check_morph_weights(self.morph_meshes[mesh], morph, t)
            winding = self.mesh_windings.get(mesh, FRONT)
            batches.append(MeshBatch(mesh, matrices, tints, palette, morph, winding))
        if self.bone_mesh is not None and len(self.bone_pairs):
            parents, children = self.bone_pairs[:, 0], self.bone_pairs[:, 1]
            bones = bone_matrices(world, translation[:, children], parents, self.bone_width)
            winding = self.mesh_windings.get(self.bone_mesh, FRONT)
            tints = np.repeat(self.tints, len(parents), axis=0)
            batches.append(MeshBatch(self.bone_mesh, bones.reshape(-1, 4, 4), tints, winding=winding))
        return batches


def frame_time(t: object) -> float:
    """A frame's time: one finite number of seconds, else ``InvalidArgumentError``."""
    if type(t) is float and math.isfinite(t):  # the window and render pass floats
        return t
    return one_time(t)


def _indices(values: object, count: int) -> np.ndarray:
    """One whole-number clip index per instance: (count,) int64."""
    array = as_float_array(values, "clip_index")
    if array.shape != (count,) or np.any(array != np.round(array)):
        raise InvalidArgumentError(
            f"clip_index must be one whole number per instance ({count},), got {array.shape}",
            field="clip_index",
        )
    return array.astype(np.int64)


@dataclass(eq=False)
class Stage:
    """Characters, the meshes they draw, the environment, and an optional fixed camera."""

    characters: list[Character] = field(default_factory=list)
    meshes: list[MeshData] = field(default_factory=list)
    environment: Environment = field(default_factory=Environment)
    camera_position: np.ndarray | None = None
    camera_target: np.ndarray | None = None
    fov: float = 40.0
    #: Clipping distances of the camera; None: chosen by the framing.
    camera_near: float | None = None
    camera_far: float | None = None
    loop: str = "clip"
    name: str = "stage"

    @property
    def duration(self) -> float:
        """Longest clip duration of any character (at speed 1)."""
        durations = [g.clip.duration for c in self.characters for g in c.groups]
        return max(durations, default=0.0)

    def add_character(
        self,
        model: Model,
        clips: list[Clip],
        *,
        positions: np.ndarray,
        clip_index: np.ndarray | None = None,
        time_offsets: np.ndarray | None = None,
        speeds: np.ndarray | None = None,
        tints: np.ndarray | None = None,
        scale: float = 1.0,
        bones: bool | None = None,
        source: str | None = None,
    ) -> Character:
        """Put ``len(positions)`` instances of ``model`` on stage; instance i plays ``clips[clip_index[i]]``.

        Tints are sRGB RGBA (converted to linear here). ``bones`` draws the skeleton as boxes
        (default: when the model has no meshes, as for BVH). ``source`` is what errors found while
        drawing the character name (default: the model's file).
        """
        if not isinstance(model, Model):
            raise InvalidArgumentError(f"model must be a Model, got {type(model).__name__}", field="model")
        if not isinstance(clips, list | tuple) or not all(isinstance(clip, Clip) for clip in clips):
            raise InvalidArgumentError("clips must be a list of Clip (one clip: [clip])", field="clips")
        positions = as_float_array(positions, "positions")
        if positions.ndim != 2 or positions.shape[1] != 3 or len(positions) == 0:
            raise InvalidArgumentError(
                f"positions must be (N, 3) with N >= 1, got shape {positions.shape}", field="positions"
            )
        count = len(positions)
        clip_index = np.zeros(count, dtype=np.int64) if clip_index is None else _indices(clip_index, count)
        offsets = (
            np.zeros(count) if time_offsets is None else per_instance(time_offsets, count, "time_offsets")
        )
        speeds = np.ones(count) if speeds is None else per_instance(speeds, count, "speeds")
        tint = np.tile(WHITE, (count, 1)) if tints is None else as_float_array(tints, "tints")
        if tint.shape != (count, 4):
            raise InvalidArgumentError(
                f"tints must be ({count}, 4) sRGB RGBA, got shape {tint.shape}", field="tints"
            )
        scale = as_float_array(scale, "scale")
        if scale.shape != () or scale == 0.0:  # negative mirrors the character (see ``winding``)
            raise InvalidArgumentError(f"scale must be one non-zero number, got {scale!r}", field="scale")
        scale = float(scale)
        linear_tints = np.concatenate([srgb_to_linear(tint[:, :3]), tint[:, 3:]], axis=1)
        if clips and (clip_index.min() < 0 or clip_index.max() >= len(clips)):
            raise InvalidArgumentError("clip_index out of range", field="clip_index")
        groups = []
        for index, clip in enumerate(clips):
            members = np.flatnonzero(clip_index == index)
            if len(members):
                sampler = Sampler(clip, len(members))
                groups.append(
                    ClipGroup(clip, members, sampler, PoseBinding(model.skeleton, sampler.compiled))
                )
        first = len(self.meshes)
        self.meshes.extend(model.meshes)
        drawn: dict[int, list[int]] = {}
        for node, mesh_indices in model.node_meshes.items():
            for mesh in mesh_indices:
                drawn.setdefault(first + mesh, []).append(node)
        mesh_nodes = [(mesh, np.array(nodes, dtype=np.int64)) for mesh, nodes in sorted(drawn.items())]
        skins = getattr(model, "skins", [])
        mesh_skins = {
            first + i: skins[mesh.skin]
            for i, mesh in enumerate(model.meshes)
            if getattr(mesh, "skin", None) is not None
        }
        character = Character(
            Path(model.path).stem,
            model.skeleton,
            positions,
            offsets,
            speeds,
            linear_tints,
            float(scale),
            groups,
            mesh_nodes,
            mesh_skins,
            source=str(model.path) if source is None else source,
            morph_meshes={
                first + i: mesh
                for i, mesh in enumerate(model.meshes)
                if getattr(mesh, "morph_positions", None) is not None
            },
        )
        node_weights = model.node_weights
        for node, mesh_indices in model.node_meshes.items():  # default weights of morphed nodes
            for mesh in mesh_indices:
                default = getattr(model.meshes[mesh], "morph_weights", None)
                if default is not None:
                    character.morph_defaults[node] = np.asarray(
                        node_weights.get(node, default), dtype=np.float64
                    )
        character.weighted_nodes = frozenset(
            node for node in node_weights if node in character.morph_defaults
        )
        _check_morph_reach(model, clips)
        if bones if bones is not None else not model.meshes:
            self._add_bones(character)
        signs = node_signs(model.skeleton, [group.clip for group in groups])  # the clips played
        character.node_signs = signs
        placement_sign = int(np.sign(scale))
        character.mesh_windings = {
            mesh: mesh_winding(signs, nodes, mesh_skins.get(mesh), placement_sign)
            for mesh, nodes in mesh_nodes
        }
        if character.bone_mesh is not None and len(character.bone_pairs):  # boxes in parent frames
            winding = mesh_winding(signs, character.bone_pairs[:, 0], None, placement_sign)
            character.mesh_windings[character.bone_mesh] = winding
        self.characters.append(character)
        return character

    def _add_bones(self, character: Character) -> None:
        """Draw the skeleton: a box per parent→child segment, sized from the rest pose and each
        clip's first pose. A child its clips translate gets a bone whatever its rest offset:
        BVH position channels replace the OFFSET, so a joint at offset 0 moved by them (every
        joint, in some captures) had no bone, and such a skeleton drew nothing. A first pose
        that overflows float64 raises: its extent of inf left no bone long enough to draw (a
        root at 5e307 with a joint 1.5e308 further rendered an empty frame, exit 0)."""
        skeleton = character.skeleton
        poses = [skeleton.rest_world()]
        moved: set[int] = set()
        for group in character.groups:
            first = Sampler(group.clip, 1).sample(np.array([group.clip.start]))
            pose = group.binding.world_matrices(first)
            overflow = skeleton.overflow(pose)
            if overflow is not None:
                raise InvalidArgumentError(
                    f"{character.source or character.name}: at t = {group.clip.start:g} (the start of "
                    f"clip {group.clip.name!r}) {overflow[1]}",
                    field="clip",
                )
            poses.append(pose[0])
            moved.update(translated_nodes(skeleton, group.clip))
        children = np.flatnonzero(skeleton.parents >= 0)
        pairs = np.stack([skeleton.parents[children], children], axis=1)
        lengths = np.linalg.norm(skeleton.translation[children], axis=1)
        extent = tree_extents(skeleton.roots, poses)[children]
        kept = (lengths > extent * 1e-4) | np.isin(children, sorted(moved))
        character.bone_pairs = pairs[kept]
        character.bone_width = np.maximum(extent[kept] * 0.035, 1e-4)
        character.bone_mesh = len(self.meshes)
        self.meshes.append(bone_mesh())

    def batches(self, t: float, characters: list[Character] | None = None) -> list[MeshBatch]:
        """Every instanced draw of the frame at time ``t`` (seconds since the start; one finite
        number, else ``InvalidArgumentError``), of ``characters`` (default: all). A
        ``TimeRangeError`` names ``t`` itself, not the clip times it maps to, and the source of
        the character it was raised for."""
        t = frame_time(t)
        chosen = self.characters if characters is None else characters
        if not isinstance(chosen, list | tuple) or not all(isinstance(c, Character) for c in chosen):
            raise InvalidArgumentError(
                f"characters must be a list of Character, got {characters!r:.60}", field="characters"
            )
        try:
            return [batch for character in chosen for batch in character.batches(t, self.loop)]
        except TimeRangeError as failure:
            raise failure.at(t) from None

    def bounds(
        self, times: np.ndarray, characters: list[Character] | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Box holding every drawn mesh (of ``characters``, default all) at the given times (for
        camera framing and the ground, and to find which characters are out of range)."""
        low, high = np.full(3, np.inf), np.full(3, -np.inf)
        boxes = {
            i: (m.positions.min(axis=0), m.positions.max(axis=0))
            for i, m in enumerate(self.meshes)
            if len(m.positions)
        }
        skinned: dict[int, tuple[np.ndarray, np.ndarray | None]] = {}
        for t in np.atleast_1d(times):
            for batch in self.batches(float(t), characters):
                if batch.mesh not in boxes or not len(batch.matrices):
                    continue
                placed = batch.matrices[:, None]  # (M, 1, 4, 4)
                if batch.palette is None:
                    parts = [(placed, box_corners(*boxes[batch.mesh])[None])]
                else:  # skinned: each joint's box under its matrix
                    joint_count = batch.palette.shape[1] - 1  # the last: vertices no joint moves
                    if batch.mesh not in skinned:
                        skinned[batch.mesh] = skinned_corners(self.meshes[batch.mesh], joint_count)
                    per_joint, rigid = skinned[batch.mesh]
                    parts = [(placed @ batch.palette[:, :joint_count], per_joint)]
                    if rigid is not None:
                        parts.append((placed @ batch.palette[:, joint_count:], rigid[None]))
                for transforms, corners in parts:  # (M, J, 4, 4) and (J, 8, 4)
                    points = np.einsum("mjab,jcb->mjca", transforms, corners)[..., :3].reshape(-1, 3)
                    points = points[~np.isnan(points).any(axis=1)]
                    if len(points):
                        low, high = np.minimum(low, points.min(axis=0)), np.maximum(high, points.max(axis=0))
        if not np.all(np.isfinite(low)):
            return np.full(3, -1.0), np.full(3, 1.0)
        return low, high


def box_corners(low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """The 8 corners (8, 4) of the box ``low``..``high``, homogeneous."""
    return np.array(
        [[x, y, z, 1.0] for x in (low[0], high[0]) for y in (low[1], high[1]) for z in (low[2], high[2])]
    )


def skinned_corners(mesh: MeshData, joint_count: int) -> tuple[np.ndarray, np.ndarray | None]:
    """Per joint, the corners (J, 8, 4) of the box of the vertices it moves (weight > 0; NaN for a
    joint that moves none), and the corners (8, 4) of the vertices no joint moves (they follow the
    mesh node; None when there are none). A skinned vertex is a weighted mean of its joints'
    transforms of it, so these boxes under their matrices bound the drawn mesh."""
    positions = np.asarray(mesh.positions, dtype=np.float64)
    weights = np.asarray(mesh.weights) > 0
    joints = np.asarray(mesh.joints, dtype=np.int64)
    moved = np.zeros((len(positions), joint_count), dtype=bool)
    vertices = np.broadcast_to(np.arange(len(positions))[:, None], joints.shape)
    used = weights & (joints < joint_count)
    moved[vertices[used], joints[used]] = True
    corners = np.full((joint_count, 8, 4), np.nan)
    for joint in np.flatnonzero(moved.any(axis=0)):  # once per mesh and framing, not per frame
        chosen = positions[moved[:, joint]]
        corners[joint] = box_corners(chosen.min(axis=0), chosen.max(axis=0))
    rigid = positions[~weights.any(axis=1)]
    return corners, (box_corners(rigid.min(axis=0), rigid.max(axis=0)) if len(rigid) else None)
