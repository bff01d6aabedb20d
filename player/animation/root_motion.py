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

#: Playheads posed at once: bounds the scratch (a pose and every node's world matrix for each).
CHUNK = 2048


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
    # Posed at each distinct playhead itself: interpolating between 256 samples across the range
    # cut a one-minute take's once-a-second sway to samples 0.23 s apart (1.2 of 10 units off).
    unique, where = np.unique(np.concatenate([[clip.start], times]), return_inverse=True)
    size = min(len(unique), CHUNK)
    sampler = Sampler(clip, size)
    binding = PoseBinding(skeleton, sampler.compiled)
    ground = np.empty((len(unique), 2))
    for begin in range(0, len(unique), size):  # a loop over chunks of playheads
        chunk = unique[begin : begin + size]
        padded = np.pad(chunk, (0, size - len(chunk)), mode="edge")
        world = binding.world_matrices(sampler.sample(padded, mode="random"))
        ground[begin : begin + len(chunk)] = world[: len(chunk), node][:, [0, 2], 3]
    ground = ground[where.reshape(-1)]
    return ground[1:] - ground[0]
