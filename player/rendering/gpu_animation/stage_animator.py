"""``GpuStageAnimator``: a whole ``Stage`` animated on the GPU into a ``Renderer``'s meshes.

It decides per character whether the GPU path can draw it like the CPU path (``gpu_ready``),
builds one ``GpuCrowd`` per clip group over shared ``GpuClip``s, and per frame dispatches them
all with a single barrier before the draws; characters it cannot draw keep the CPU path.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from player.animation.clip import ROTATION, SCALE, TRANSLATION, Clip
from player.animation.looping import wrap_playhead
from player.animation.sampler import Sampler
from player.animation.skeleton import Skeleton
from player.errors import InvalidArgumentError, TimeRangeError
from player.rendering.blending import farthest_first
from player.rendering.gpu_animation.compute import draw_barriers, require_compute
from player.rendering.gpu_animation.gpu_clip import GpuClip
from player.rendering.gpu_animation.gpu_crowd import GpuCrowd
from player.rendering.gpu_mesh import PreparedBatch
from player.rendering.stage import frame_time
from player.rendering.winding import FRONT

if TYPE_CHECKING:
    from player.rendering.camera import Camera
    from player.rendering.renderer import Renderer
    from player.rendering.stage import Character, MeshBatch, Stage

#: The track paths that move a skeleton's nodes, the only ones the GPU path draws.
NODE_PATHS = (TRANSLATION, ROTATION, SCALE)


def split_free(clip: Clip) -> tuple[Clip, Clip | None]:
    """``clip``'s tracks that move nodes (``clip`` itself when they are all there is) and its
    free channels (None without any), each as a clip over ``clip``'s time range."""
    free = [track for track in clip.tracks if track.path not in NODE_PATHS]
    if not free:
        return clip, None
    drawn = [track for track in clip.tracks if track.path in NODE_PATHS]
    return Clip(clip.name, drawn, start=clip.start), Clip(clip.name, free, start=clip.start)


def gpu_ready(character: Character) -> bool:
    """True when the GPU path draws ``character`` like the CPU path.

    Not yet: characters without clips, BVH bone boxes, or clips animating morph weights.
    """
    if not character.groups or character.bone_mesh is not None:
        return False
    skeleton = character.skeleton
    for group in character.groups:
        for track in group.clip.tracks:
            morphed = track.path == "weights" and skeleton.has(track.target)
            if morphed and skeleton.index(track.target) in character.morph_defaults:
                return False
    return True


class _Unpackable(InvalidArgumentError):
    """A clip the GPU path cannot pack (float32 limits): its character keeps the CPU path."""


@dataclass(eq=False)
class _GpuCharacter:
    """A character's crowds (one per clip group) and its meshes' prepared batches."""

    character: Character
    crowds: list[GpuCrowd]
    batches: list[PreparedBatch]
    #: Per clip group, its free channels on the CPU for two instances (``GpuStageAnimator._parts``),
    #: or None.
    free: list[Sampler | None]
    #: Whether any of its meshes blends (its instances' rows then go farthest first).
    blended: bool = False
    #: The row each instance was last drawn as (``slots``): its rank, farthest first; None: as added.
    ranks: np.ndarray | None = None

    def order_for(self, camera: Camera) -> None:
        """Write a blended character's instances farthest first from ``camera`` (by where each
        stands), as the CPU path orders its blended instances; only when the order changed."""
        ranks = np.empty(self.character.count, dtype=np.int64)
        ranks[farthest_first(self.character.positions, camera.position, camera.target)] = np.arange(
            self.character.count
        )
        if self.ranks is not None and np.array_equal(ranks, self.ranks):
            return
        for group, crowd in zip(self.character.groups, self.crowds, strict=True):
            crowd.set_slots(ranks[group.members])
        self.ranks = ranks


class GpuStageAnimator:
    """A ``Stage`` animated on the GPU into a ``Renderer``'s meshes (``batches(t)`` per frame).

    Characters the GPU path cannot draw yet (see ``gpu_ready``) keep the CPU path. Build it
    after the renderer and keep it for that stage: it writes into the renderer's GpuMeshes.
    """

    def __init__(self, renderer: Renderer, stage: Stage) -> None:
        self.ctx = renderer.ctx
        require_compute(self.ctx)
        self.stage = stage
        self.clips: dict[tuple[int, int], GpuClip] = {}
        self._split: dict[int, tuple[Clip, Sampler | None]] = {}  # per clip (``_parts``)
        self.characters: list[_GpuCharacter | Character] = []
        self._building: list[GpuCrowd] = []  # crowds of the character being built
        try:  # a failure part way frees what was made
            for character in stage.characters:
                entry: _GpuCharacter | Character = character
                if gpu_ready(character):
                    try:
                        entry = self._build(renderer, character)
                    except _Unpackable:  # keys float32 cannot hold: the CPU path draws it
                        for crowd in self._building:
                            crowd.release()
                        self._building = []
                self.characters.append(entry)
        except BaseException:
            self.release()
            raise

    def _clip(self, clip: Clip, skeleton: Skeleton) -> GpuClip:
        """The packed clip for (clip, skeleton), made once and shared by every crowd.

        Only the tracks the skeleton's nodes draw are packed: free channels (a ``blink``, morph
        weights of meshes without morph targets) are never drawn, so their values, however large,
        must neither fail the GPU's float32 packing nor narrow the times it draws.
        """
        key = (id(clip), id(skeleton))
        if key not in self.clips:
            try:
                self.clips[key] = GpuClip(self.ctx, self._parts(clip)[0], skeleton)
            except InvalidArgumentError as failure:  # its keys or extrapolation leave float32
                raise _Unpackable(str(failure), field=failure.field) from None
        return self.clips[key]

    def _parts(self, clip: Clip) -> tuple[Clip, Sampler | None]:
        """``clip``'s tracks that move nodes, and a CPU sampler of its free channels for two
        instances (None without any), made once per clip: sampled at a group's earliest and
        latest clip time each frame, it refuses the times the CPU path would refuse for them (too
        many cycles, a linear extrapolation that overflows), which lie only farther out. (A
        ``cycle_offset`` channel whose values come within a cycle's change of float64's limit
        can overflow between the two and pass.)"""
        if id(clip) not in self._split:
            drawn, free = split_free(clip)
            self._split[id(clip)] = (drawn, None if free is None else Sampler(free, 2))
        return self._split[id(clip)]

    def _build(self, renderer: Renderer, character: Character) -> _GpuCharacter:
        """One crowd per clip group, each writing its members' rows of every mesh."""
        crowds = self._building = []
        for group in character.groups:
            crowd = GpuCrowd(
                self._clip(group.clip, character.skeleton),
                len(group.members),
                placement=character.placement[group.members],
                tints=character.tints[group.members],
                slots=group.members,
                slot_count=character.count,
            )
            crowds.append(crowd)
            for mesh, nodes in character.mesh_nodes:
                crowd.add_mesh(renderer.gpu_mesh(self.stage, mesh), nodes, character.mesh_skins.get(mesh))
            crowd.prepare()  # compiled now, so a refused shader fails here rather than mid-playback
        self._building = []
        batches = []
        center = tuple(float(x) for x in character.positions.mean(axis=0))  # for blended draw order
        for mesh, nodes in character.mesh_nodes:
            skin = character.mesh_skins.get(mesh)
            joints = skin.joint_count + 1 if skin is not None else 0  # and the mesh node's matrix
            morph = character.morph_weights(nodes)  # static: node-given defaults, if any
            winding = character.mesh_windings.get(mesh, FRONT)
            batches.append(PreparedBatch(mesh, character.count * len(nodes), joints, morph, winding, center))
        free = [self._parts(group.clip)[1] for group in character.groups]
        blended = any(
            getattr(renderer.gpu_mesh(self.stage, mesh).mesh, "alpha_mode", "OPAQUE") == "BLEND"
            for mesh, _ in character.mesh_nodes
        )
        return _GpuCharacter(character, crowds, batches, free, blended)

    def batches(self, t: float, camera: Camera | None = None) -> list[MeshBatch | PreparedBatch]:
        """Every draw of the frame at time ``t``: GPU-animated characters dispatched, the rest
        sampled. As ``Stage.batches``: ``t`` is one finite number, and a ``TimeRangeError``
        names ``t`` itself, not the clip times it maps to, and the character's source. With the
        frame's ``camera``, blended characters' instances are drawn farthest first (without, in
        the order last drawn)."""
        t = frame_time(t)
        try:
            return self._batches(t, camera)
        except TimeRangeError as failure:
            raise failure.at(t) from None

    def _batches(self, t: float, camera: Camera | None) -> list[MeshBatch | PreparedBatch]:
        """``batches`` at a checked time."""
        out: list[MeshBatch | PreparedBatch] = []
        animated = False
        for entry in self.characters:
            if not isinstance(entry, _GpuCharacter):
                out += entry.batches(t, self.stage.loop)
                continue
            if entry.blended and camera is not None:
                entry.order_for(camera)
            character = entry.character
            try:
                for group, crowd, free in zip(character.groups, entry.crowds, entry.free, strict=True):
                    members = group.members
                    playheads = character.playheads(members, t)
                    clip = group.clip
                    times = wrap_playhead(playheads, clip.start, clip.end, self.stage.loop)
                    if free is not None and len(times):  # refuse what the CPU path refuses
                        free.sample(np.array([times.min(), times.max()]), "random")
                    crowd.update(times, barrier=False)
                    animated = True
            except TimeRangeError as failure:  # which character, as the CPU path says
                raise failure.of(character.source or character.name) from None
            out += entry.batches
        if animated:
            self.ctx.memory_barrier(draw_barriers(self.ctx))
        return out

    def release(self) -> None:
        """Free the crowds' and clips' GL objects (the renderer keeps its meshes); again: nothing."""
        for entry in self.characters:
            if isinstance(entry, _GpuCharacter):
                for crowd in entry.crowds:
                    crowd.release()
        for crowd in self._building:
            crowd.release()
        self._building = []
        for clip in self.clips.values():
            clip.release()
        self.clips.clear()
