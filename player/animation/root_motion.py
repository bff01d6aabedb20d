"""Root motion: how far a clip carries its character over the ground, so crowds can be laid out
with walkers that start on their spots and keep their distance.

A clip's *body node* is its shallowest node with a translation track (a BVH's root, the
robot's ``root``); its ground displacement at a playhead is that node's world x, z there, less
where it stands at the clip's start. A clip that translates no node has none.
"""

from __future__ import annotations

import numpy as np

from player.animation.binding import PoseBinding
from player.animation.clip import Clip
from player.animation.looping import wrap_playhead
from player.animation.sampler import Sampler
from player.animation.skeleton import Skeleton

#: Playheads sampled across the range asked for; the displacement between them is interpolated
#: (smooth root motion: at 256 samples over seconds, well under a millimetre off).
MOTION_SAMPLES = 256


def translated_nodes(skeleton: Skeleton, clip: Clip) -> list[int]:
    """The skeleton's nodes that ``clip`` has a translation track for."""
    return [
        skeleton.index(track.target)
        for track in clip.tracks
        if track.path == "translation" and skeleton.has(track.target)
    ]


def body_node(skeleton: Skeleton, clip: Clip) -> int | None:
    """The shallowest node ``clip`` translates (ties: the lowest index); None when it moves none."""
    depth = np.empty(skeleton.count, dtype=np.int64)
    for level, nodes in enumerate(skeleton.levels):
        depth[nodes] = level
    moved = translated_nodes(skeleton, clip)
    return min(moved, key=lambda node: (depth[node], node)) if moved else None


def ground_displacement(skeleton: Skeleton, clip: Clip, playheads: np.ndarray, loop: str) -> np.ndarray:
    """The body node's ground displacement (N, 2): world x and z at ``playheads`` (looped as
    ``loop``, as the stage plays them) less at the clip's start; zeros without a body node."""
    playheads = np.asarray(playheads, dtype=np.float64)
    node = body_node(skeleton, clip)
    if node is None or not len(playheads):
        return np.zeros((len(playheads), 2))
    times = wrap_playhead(playheads, clip.start, clip.end, loop)
    grid = np.union1d(np.linspace(times.min(), times.max(), MOTION_SAMPLES), [clip.start])
    sampler = Sampler(clip, len(grid))
    world = PoseBinding(skeleton, sampler.compiled).world_matrices(sampler.sample(grid, mode="random"))
    ground = world[:, node, :, 3][:, [0, 2]]
    ground -= ground[np.searchsorted(grid, clip.start)]
    return np.stack([np.interp(times, grid, ground[:, axis]) for axis in (0, 1)], axis=1)
