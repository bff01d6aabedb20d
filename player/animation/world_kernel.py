"""Compiled hierarchy kernel: local TRS to world matrices for every instance and node in one pass.

A crowd frame composes and chains hundreds of thousands of 4×4 matrices; in numpy that is
dozens of passes over memory (about 35 ms for 10 000 characters of 20 joints here), so
this one loop is compiled with numba and runs the instances in parallel. It does what
``compose_matrices`` and ``Skeleton.world_matrices`` do, entry for entry.
"""

from __future__ import annotations

import numba
import numpy as np

#: Below this many instances the kernel runs on one thread (waking the others costs more).
PARALLEL_FROM = 2048


def _world_loop(translation, rotation, scale, order, parents, fixed, fixed_matrices, world):
    """Fill ``world`` (N, J, 4, 4); nodes run in ``order`` (parents first)."""
    for i in numba.prange(translation.shape[0]):
        local = np.empty((4, 4))
        for k in range(order.shape[0]):
            node = order[k]
            if fixed[node]:
                local[:, :] = fixed_matrices[node]
            else:
                x, y, z, w = rotation[i, node]
                s = 2.0 / (x * x + y * y + z * z + w * w)
                xx, yy, zz = x * x * s, y * y * s, z * z * s
                xy, xz, yz = x * y * s, x * z * s, y * z * s
                wx, wy, wz = w * x * s, w * y * s, w * z * s
                sx, sy, sz = scale[i, node]
                local[0, 0], local[0, 1], local[0, 2] = (1.0 - (yy + zz)) * sx, (xy - wz) * sy, (xz + wy) * sz
                local[1, 0], local[1, 1], local[1, 2] = (xy + wz) * sx, (1.0 - (xx + zz)) * sy, (yz - wx) * sz
                local[2, 0], local[2, 1], local[2, 2] = (xz - wy) * sx, (yz + wx) * sy, (1.0 - (xx + yy)) * sz
                local[0, 3], local[1, 3], local[2, 3] = translation[i, node]
                local[3, 0], local[3, 1], local[3, 2], local[3, 3] = 0.0, 0.0, 0.0, 1.0
            parent = parents[node]
            if parent < 0:
                world[i, node] = local
                continue
            for r in range(4):
                a0, a1, a2, a3 = world[i, parent, r]
                for c in range(4):
                    world[i, node, r, c] = (
                        a0 * local[0, c] + a1 * local[1, c] + a2 * local[2, c] + a3 * local[3, c]
                    )


_world_serial = numba.njit(cache=True, nogil=True)(_world_loop)
_world_parallel = numba.njit(parallel=True, cache=True, nogil=True)(_world_loop)


def world_from_trs(
    translation: np.ndarray,
    rotation: np.ndarray,
    scale: np.ndarray,
    order: np.ndarray,
    parents: np.ndarray,
    fixed: np.ndarray,
    fixed_matrices: np.ndarray,
) -> np.ndarray:
    """World matrices (N, J, 4, 4) from local TRS (N, J, 3/4/3) over a node tree.

    ``order`` lists every node after its parent; ``fixed`` marks nodes whose local matrix is
    ``fixed_matrices[node]`` instead of their TRS.
    """
    world = np.empty((*translation.shape[:2], 4, 4))
    kernel = _world_parallel if len(world) >= PARALLEL_FROM else _world_serial
    # Writable C arrays only: each mix of read-only flags is a separate compiled variant, and
    # some variants dispatch far slower; copies are made only where a flag differs.
    arrays = [
        np.require(array, dtype=dtype, requirements=("C", "W"))
        for array, dtype in (
            (translation, np.float64),
            (rotation, np.float64),
            (scale, np.float64),
            (order, np.int64),
            (parents, np.int64),
            (fixed, np.bool_),
            (fixed_matrices, np.float64),
        )
    ]
    kernel(*arrays, world)
    return world
