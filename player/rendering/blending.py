"""Back-to-front order of blended draws, so that nearer transparent surfaces blend over farther.

Blended meshes draw after the opaque ones without writing depth, so their order decides the
picture: each must come after everything behind it. As three.js does for objects, draws are
ordered by the view depth of their instances (the mean of their origins), farthest first; a
draw's own instances, whose matrices the CPU has, are ordered the same way. Draws whose rows
the GPU wrote (``PreparedBatch``) cannot be looked into: they keep their place, first.
"""

from __future__ import annotations

from dataclasses import replace
from typing import TypeVar

import numpy as np

from player.rendering.gpu_mesh import PreparedBatch
from player.rendering.stage import MeshBatch

Mesh = TypeVar("Mesh")


def sorted_instances(batch: MeshBatch, order: np.ndarray) -> MeshBatch:
    """``batch`` with its instances (matrices, tints, palettes, morph weights) in ``order``."""
    return replace(
        batch,
        matrices=batch.matrices[order],
        tints=batch.tints[order],
        palette=None if batch.palette is None else batch.palette[order],
        morph_weights=None if batch.morph_weights is None else batch.morph_weights[order],
    )


def back_to_front(
    draws: list[tuple[Mesh, MeshBatch | PreparedBatch]], eye: np.ndarray, target: np.ndarray
) -> list[tuple[Mesh, MeshBatch | PreparedBatch]]:
    """``draws`` (mesh, batch) farthest first along the view from ``eye`` to ``target``, each
    CPU batch's instances too; GPU-written batches first, in their order. Ties keep their order."""
    forward = np.asarray(target, dtype=np.float64) - np.asarray(eye, dtype=np.float64)
    forward /= max(float(np.linalg.norm(forward)), 1e-12)
    prepared, keyed = [], []
    for mesh, batch in draws:
        if isinstance(batch, PreparedBatch) or len(batch.matrices) == 0:
            prepared.append((mesh, batch))
            continue
        depth = (batch.matrices[:, :3, 3] - eye) @ forward
        order = np.argsort(-depth, kind="stable")
        if len(order) > 1:
            batch = sorted_instances(batch, order)
        keyed.append((-float(depth.mean()), len(keyed), mesh, batch))
    keyed.sort(key=lambda entry: entry[:2])
    return prepared + [(mesh, batch) for _, _, mesh, batch in keyed]
