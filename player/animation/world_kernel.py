"""Compiled hierarchy kernel: local TRS to world matrices for every instance and node in one pass.

A crowd frame composes and chains hundreds of thousands of 4×4 matrices; in numpy that is
dozens of passes over memory (about 35 ms for 10 000 characters of 20 joints here), so
this one loop is compiled with numba. It does what ``compose_matrices`` and
``Skeleton.world_matrices`` do, entry for entry, and can also apply a per-instance base
matrix (the instance's placement) and write each matrix's top three rows in float32 for the
GPU (the instance rows ``GpuMesh`` draws from) in the same pass, so a crowd's upload data needs
no further copies.
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np

from player.errors import InvalidArgumentError

#: From this many instances the kernel runs on every core.
PARALLEL_FROM = 2048
#: Instances per unit of parallel work (each allocates its scratch once).
CHUNK = 64


@numba.njit(cache=True, nogil=True)
def _world_chunk(chunk, arrays):  # pragma: no cover - compiled by numba
    """Fill ``world`` (N, J, 4, 4) and/or ``gl`` (N, J, 3, 4: the top rows, float32) for the
    instances of one chunk (``CHUNK`` of them).

    ``arrays`` = (translation, rotation, scale, base, order, parents, fixed, fixed_matrices,
    projective, world, gl, bad). ``bad[chunk]`` is set to 1 + the first instance of the chunk
    whose inputs (its base included) are not finite or hold a zero-length quaternion (its
    matrices are then not finite either; the caller raises). Per-node inputs are (N, J, ·)
    or (1, J, ·) (the same for every instance); ``base`` is (N, 4, 4), (1, 4, 4) or (0, 4, 4)
    for none; an output with 0 rows is not written.
    Nodes run in ``order`` (parents first). Unless ``projective`` (a base or fixed matrix
    whose last row is not 0 0 0 1), every matrix is affine: only its top three rows are
    chained (the same sums, term for term, as full 4x4 products).
    """
    translation, rotation, scale, base, order, parents, fixed, fixed_matrices, projective, world, gl, bad = (
        arrays
    )
    count, nodes = max(translation.shape[0], rotation.shape[0], scale.shape[0], base.shape[0]), order.shape[0]
    t_all, r_all, s_all = translation.shape[0] > 1, rotation.shape[0] > 1, scale.shape[0] > 1
    has_base, b_all = base.shape[0] > 0, base.shape[0] > 1
    write_world, write_gl = world.shape[0] > 0, gl.shape[0] > 0
    # Scratch allocated once per chunk of instances, not once per instance: one instance's
    # world matrices (float64), and in the extra last slot the matrix above its roots.
    chain = np.zeros((nodes + 1, 4, 4))
    chain[:, 3, 3] = 1.0  # the last row of affine matrices, never written over
    if not has_base:
        chain[nodes] = np.eye(4)
    for i in range(chunk * CHUNK, min(count, chunk * CHUNK + CHUNK)):
        ti, ri, si, bi = i if t_all else 0, i if r_all else 0, i if s_all else 0, i if b_all else 0
        # 0 while every input is finite: v * 0 is NaN for v = ±inf or NaN, term by term (a sum
        # of large finite values could overflow); a quaternion of zero, NaN or overflowing
        # length makes s inf.
        check = 0.0
        if has_base:
            chain[nodes] = base[bi]
            for r in range(4):
                for c in range(4):
                    check += base[bi, r, c] * 0.0
        for k in range(nodes):
            node = order[k]
            # The local matrix as scalars (registers, not memory).
            if fixed[node]:
                m = fixed_matrices[node]
                l00, l01, l02, l03 = m[0, 0], m[0, 1], m[0, 2], m[0, 3]
                l10, l11, l12, l13 = m[1, 0], m[1, 1], m[1, 2], m[1, 3]
                l20, l21, l22, l23 = m[2, 0], m[2, 1], m[2, 2], m[2, 3]
                l30, l31, l32, l33 = m[3, 0], m[3, 1], m[3, 2], m[3, 3]
            else:
                x, y = rotation[ri, node, 0], rotation[ri, node, 1]
                z, w = rotation[ri, node, 2], rotation[ri, node, 3]
                length2 = x * x + y * y + z * z + w * w
                s = 2.0 / length2 if 0.0 < length2 < np.inf else np.inf  # zero, NaN or overflowing
                xx, yy, zz = x * x * s, y * y * s, z * z * s
                xy, xz, yz = x * y * s, x * z * s, y * z * s
                wx, wy, wz = w * x * s, w * y * s, w * z * s
                sx, sy, sz = scale[si, node, 0], scale[si, node, 1], scale[si, node, 2]
                l00, l01, l02 = (1.0 - (yy + zz)) * sx, (xy - wz) * sy, (xz + wy) * sz
                l10, l11, l12 = (xy + wz) * sx, (1.0 - (xx + zz)) * sy, (yz - wx) * sz
                l20, l21, l22 = (xz - wy) * sx, (yz + wx) * sy, (1.0 - (xx + yy)) * sz
                l03, l13, l23 = translation[ti, node, 0], translation[ti, node, 1], translation[ti, node, 2]
                l30, l31, l32, l33 = 0.0, 0.0, 0.0, 1.0
                check += s * 0.0 + sx * 0.0 + sy * 0.0 + sz * 0.0 + l03 * 0.0 + l13 * 0.0 + l23 * 0.0
            above = parents[node] if parents[node] >= 0 else nodes
            for r in range(4 if projective else 3):
                a0, a1 = chain[above, r, 0], chain[above, r, 1]
                a2, a3 = chain[above, r, 2], chain[above, r, 3]
                chain[node, r, 0] = a0 * l00 + a1 * l10 + a2 * l20 + a3 * l30
                chain[node, r, 1] = a0 * l01 + a1 * l11 + a2 * l21 + a3 * l31
                chain[node, r, 2] = a0 * l02 + a1 * l12 + a2 * l22 + a3 * l32
                chain[node, r, 3] = a0 * l03 + a1 * l13 + a2 * l23 + a3 * l33
            if write_world:
                world[i, node] = chain[node]
            if write_gl:
                for r in range(3):
                    for c in range(4):
                        gl[i, node, r, c] = chain[node, r, c]
        if not np.isfinite(check) and bad[chunk] == 0:
            bad[chunk] = i + 1


# Two kernels with their own names: numba's cache keys a function by name and argument types,
# not by its options, so one function compiled both serial and parallel shares one entry.
@numba.njit(cache=True, nogil=True)
def _world_serial(chunks, arrays):  # pragma: no cover - compiled by numba
    """Every chunk, one after another on this thread."""
    for chunk in range(chunks):
        _world_chunk(chunk, arrays)


@numba.njit(parallel=True, cache=True, nogil=True)
def _world_parallel(chunks, arrays):  # pragma: no cover - compiled by numba
    """Every chunk, spread over all cores."""
    for chunk in numba.prange(chunks):
        _world_chunk(chunk, arrays)


def _not_affine(matrices: np.ndarray) -> bool:
    """True when some (…, 4, 4) matrix's last row is not 0 0 0 1."""
    return bool(matrices.size) and not np.array_equal(
        matrices[..., 3, :], np.broadcast_to([0.0, 0.0, 0.0, 1.0], matrices[..., 3, :].shape)
    )


def _per_instance(array: np.ndarray | None, count: int, tail: tuple[int, ...], field: str) -> np.ndarray:
    """``array`` as a read-only (count, *tail) or (1, *tail) float64 C view, copied only if it
    is not float64 C data already.

    The kernel only reads its inputs; passing every one read-only keeps one compiled
    signature whether the caller's array is writable (a pose) or not (a rest pose).
    """
    if array is None:  # no base: an empty (0, *tail) array says so
        return _per_instance(np.zeros((0, *tail)), 0, tail, field)
    array = np.asarray(array, dtype=np.float64)
    if array.shape == tail:
        array = array[None]
    if array.shape not in ((count, *tail), (1, *tail)):
        raise ValueError(f"{field} has shape {array.shape}, expected {(count, *tail)} or {tail}")
    view = np.ascontiguousarray(array).view()
    view.setflags(write=False)
    return view


class KernelTree(NamedTuple):
    """A node tree as the kernel takes it, made once per skeleton."""

    order: np.ndarray  # int64, parents first
    parents: np.ndarray  # int64, -1 for roots
    fixed: np.ndarray  # bool: the node keeps a fixed matrix
    fixed_matrices: np.ndarray  # float64 (J, 4, 4)
    projective: bool  # some fixed matrix's last row is not 0 0 0 1


def kernel_tree(
    order: np.ndarray, parents: np.ndarray, fixed: np.ndarray, matrices: np.ndarray
) -> KernelTree:
    """The tree's arrays as private copies, with whether its fixed matrices need full 4x4 products."""
    fixed = np.array(fixed, dtype=np.bool_)
    matrices = np.array(matrices, dtype=np.float64)
    return KernelTree(
        np.array(order, dtype=np.int64),
        np.array(parents, dtype=np.int64),
        fixed,
        matrices,
        _not_affine(matrices[fixed]),
    )


def world_from_trs(
    translation: np.ndarray,
    rotation: np.ndarray,
    scale: np.ndarray,
    tree: KernelTree,
    *,
    count: int,
    base: np.ndarray | None = None,
    world: np.ndarray | None = None,
    gl: np.ndarray | None = None,
) -> None:
    """Chain local TRS over a node tree for ``count`` instances into ``world`` and/or ``gl``.

    ``translation`` (count or 1, J, 3), ``rotation`` (…, J, 4), ``scale`` (…, J, 3); ``tree``
    from ``kernel_tree``; ``base`` (count or 1, 4, 4) multiplies the roots. ``world`` receives
    float64 (count, J, 4, 4), ``gl`` float32 (count, J, 3, 4) each matrix's top three rows
    (the instance rows the vertex shaders read; they hold affine matrices only, so a projective
    tree or base raises ``InvalidArgumentError``); either may be None.
    """
    nodes = len(tree.order)
    arrays = [
        _per_instance(translation, count, (nodes, 3), "translation"),
        _per_instance(rotation, count, (nodes, 4), "rotation"),
        _per_instance(scale, count, (nodes, 3), "scale"),
        _per_instance(base, count, (4, 4), "base"),
    ]
    if count > 1 and max(len(a) for a in arrays) == 1:  # every input shared: still `count` rows
        shared = np.broadcast_to(arrays[0], (count, nodes, 3))
        arrays[0] = _per_instance(shared, count, (nodes, 3), "translation")
    kernel = _world_parallel if count >= PARALLEL_FROM else _world_serial
    projective = tree.projective or _not_affine(arrays[3])
    if projective and gl is not None:
        raise InvalidArgumentError(
            "instance rows hold affine matrices; this skeleton or base matrix is projective", field="base"
        )
    outputs = (
        np.zeros((0, nodes, 4, 4)) if world is None else world,
        np.zeros((0, nodes, 3, 4), dtype=np.float32) if gl is None else gl,
    )
    chunks = -(-count // CHUNK)
    bad = np.zeros(chunks, dtype=np.int64)
    kernel(chunks, (*arrays, *tree[:4], projective, *outputs, bad))
    if bad.any():
        raise _bad_input(int(bad[bad > 0][0]) - 1, arrays, tree.fixed)


def _bad_input(instance: int, inputs: list[np.ndarray], fixed: np.ndarray) -> InvalidArgumentError:
    """The error for an instance whose inputs the kernel found not finite."""
    translation, rotation, scale, base = inputs
    if len(base) and not np.isfinite(base[min(instance, len(base) - 1)]).all():
        return InvalidArgumentError(f"instance {instance}: base must be finite", field="base")
    for array, name in ((translation, "translation"), (rotation, "rotation"), (scale, "scale")):
        rows = array[min(instance, len(array) - 1)][~fixed]
        if not np.isfinite(rows).all():
            return InvalidArgumentError(f"instance {instance}: {name} must be finite", field=name)
    return InvalidArgumentError(
        f"instance {instance}: a rotation quaternion has zero length (or one too large to square)",
        field="rotation",
    )
