"""Back-to-front order of blended draws, so that nearer transparent surfaces blend over farther.

Blended meshes draw after the opaque ones without writing depth, so their order decides the
picture: each must come after everything behind it. As three.js does for objects, draws are
ordered by the view depth of their instances (the mean of their origins), farthest first; a
draw's own instances, whose matrices the CPU has, are ordered the same way. Draws whose rows
the GPU wrote (``PreparedBatch``) go by their character's mean position, their instances in
the order they have (without one, first, in their order).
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
    CPU batch's instances too; batches with no known place first, in their order. Ties keep
    their order."""
    eye = np.asarray(eye, dtype=np.float64)
    forward = np.asarray(target, dtype=np.float64) - eye
    forward /= max(float(np.linalg.norm(forward)), 1e-12)
    unplaced, keyed = [], []
    for mesh, batch in draws:
        if isinstance(batch, PreparedBatch):
            if batch.center is None:
                unplaced.append((mesh, batch))
                continue
            depth = np.array([(np.asarray(batch.center) - eye) @ forward])
        elif len(batch.matrices) == 0:
            unplaced.append((mesh, batch))
            continue
        else:
            depth = (batch.matrices[:, :3, 3] - eye) @ forward
            if len(depth) > 1:
                batch = sorted_instances(batch, np.argsort(-depth, kind="stable"))
        keyed.append((-float(depth.mean()), len(keyed), mesh, batch))
    keyed.sort(key=lambda entry: entry[:2])
    return unplaced + [(mesh, batch) for _, _, mesh, batch in keyed]
