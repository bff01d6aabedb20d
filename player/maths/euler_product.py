"""The product of the three axis rotations of ``from_euler``, in one compiled pass.

``from_euler`` builds, per set of angles, three elementary quaternions (one axis component
``sin(a/2)``, ``w = cos(a/2)``, zeros elsewhere) and multiplies them. In numpy that was two
``multiply`` calls on strided columns plus three zero-filled arrays, about 10 ms for 70 000
angle sets (a BVH joint of a long capture). This loop does the very same floating-point
operations in the same order, zeros included (numba contracts no multiply-add unless told
to, and LLVM folds only what is exact), so it gives ``multiply``'s results bit for bit.
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, nogil=True, inline="always")
def _elementary(axis, s, c):  # pragma: no cover - compiled by numba
    """The quaternion (x, y, z, w) turning by the half-angle sine ``s``, cosine ``c`` about ``axis``."""
    return (s if axis == 0 else 0.0, s if axis == 1 else 0.0, s if axis == 2 else 0.0, c)


@numba.njit(cache=True, nogil=True, inline="always")
def _product(a, b):  # pragma: no cover - compiled by numba
    """Hamilton product ``a * b``, term for term as ``quaternion.multiply`` writes it."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    )


@numba.njit(cache=True, nogil=True, boundscheck=False)
def euler_product(sin_h, cos_h, axes, intrinsic):  # pragma: no cover - compiled by numba
    """Quaternions (N, 4) from half-angle sines and cosines (N, 3) about ``axes`` (3 indices
    0..2): e0 · e1 · e2 when ``intrinsic``, else e2 · e1 · e0, as ``from_euler`` composes."""
    count = sin_h.shape[0]
    out = np.empty((count, 4))
    for i in range(count):
        e0 = _elementary(axes[0], sin_h[i, 0], cos_h[i, 0])
        e1 = _elementary(axes[1], sin_h[i, 1], cos_h[i, 1])
        e2 = _elementary(axes[2], sin_h[i, 2], cos_h[i, 2])
        q = _product(_product(e0, e1), e2) if intrinsic else _product(_product(e2, e1), e0)
        out[i, 0], out[i, 1], out[i, 2], out[i, 3] = q
    return out
