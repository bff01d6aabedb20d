"""Back-to-front order of blended draws, so that nearer transparent surfaces blend over farther.

Blended meshes draw after the opaque ones without writing depth, so their order decides the
picture: each must come after everything behind it. As three.js does for objects, draws are
ordered by the view depth of their instances (the mean of their origins), farthest first; a
draw's own instances, whose matrices the CPU has, are ordered the same way. Draws whose rows
the GPU wrote (``PreparedBatch``) go by their character's mean position (without one, first, in
their order); the GPU writes their instances' rows farthest first by where each instance stands
(``farthest_first`` of its position, in ``GpuStageAnimator``), as the CPU does not have their
animated matrices.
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


def view_depths(points: np.ndarray, eye: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Distances (n,) of ``points`` (n, 3) along the view from ``eye`` towards ``target``."""
    eye = np.asarray(eye, dtype=np.float64)
    forward = np.asarray(target, dtype=np.float64) - eye
    forward /= max(float(np.linalg.norm(forward)), 1e-12)
    return (np.asarray(points, dtype=np.float64).reshape(-1, 3) - eye) @ forward


def farthest_first(points: np.ndarray, eye: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Indices of ``points`` (n, 3) farthest first along the view; ties keep their order (the
    order ``back_to_front`` gives a CPU batch's instances)."""
    return np.argsort(-view_depths(points, eye, target), kind="stable")


def back_to_front(
    draws: list[tuple[Mesh, MeshBatch | PreparedBatch]], eye: np.ndarray, target: np.ndarray
) -> list[tuple[Mesh, MeshBatch | PreparedBatch]]:
    """``draws`` (mesh, batch) farthest first along the view from ``eye`` to ``target``, each
    CPU batch's instances too; batches with no known place first, in their order. Ties keep
    their order."""
    unplaced, keyed = [], []
    for mesh, batch in draws:
        if isinstance(batch, PreparedBatch):
            if batch.center is None:
                unplaced.append((mesh, batch))
                continue
            depth = view_depths(np.asarray(batch.center), eye, target)
        elif len(batch.matrices) == 0:
            unplaced.append((mesh, batch))
            continue
        else:
            depth = view_depths(batch.matrices[:, :3, 3], eye, target)
            if len(depth) > 1:
                batch = sorted_instances(batch, np.argsort(-depth, kind="stable"))
        keyed.append((-float(depth.mean()), len(keyed), mesh, batch))
    keyed.sort(key=lambda entry: entry[:2])
    return unplaced + [(mesh, batch) for _, _, mesh, batch in keyed]
