"""4×4 transforms in the column-vector convention (``v' = M @ v``), as float64 numpy arrays.

pyrr builds row-vector matrices (``v' = v @ M``, and ``Matrix44 * Matrix44`` applies the right
operand first), so its perspective and look-at matrices are used transposed here; the tests
pin both conventions down.
"""

from __future__ import annotations

import math

import numpy as np
from pyrr import matrix44

from player.errors import InvalidArgumentError
from player.maths.numbers import one_number


def perspective(fov_y_degrees: float, aspect: float, near: float, far: float) -> np.ndarray:
    """OpenGL perspective projection (camera looks down -Z; depth -near..-far maps to -1..1).

    ``far`` may be ``math.inf``: the limit of the matrix as far grows (nothing is cut off behind;
    depth precision barely changes when far/near is large anyway, as it is for any real view).
    """
    fov_y_degrees = one_number(fov_y_degrees, "fov_y_degrees")
    aspect, near, far = one_number(aspect, "aspect"), one_number(near, "near"), one_number(far, "far")
    for good, field, value, rule in (
        (0.0 < fov_y_degrees < 180.0, "fov_y_degrees", fov_y_degrees, "between 0 and 180 degrees"),
        (0.0 < aspect < math.inf, "aspect", aspect, "finite and > 0"),
        (0.0 < near < math.inf, "near", near, "finite and > 0"),
        (near < far, "far", far, f"beyond near ({near})"),
    ):
        if not good:
            raise InvalidArgumentError(f"perspective: {field} must be {rule}, got {value}", field=field)
    if math.isinf(far):
        focal = 1.0 / math.tan(math.radians(fov_y_degrees) / 2.0)
        return np.array(
            [
                [focal / aspect, 0.0, 0.0, 0.0],
                [0.0, focal, 0.0, 0.0],
                [0.0, 0.0, -1.0, -2.0 * near],
                [0.0, 0.0, -1.0, 0.0],
            ]
        )
    return matrix44.create_perspective_projection(fov_y_degrees, aspect, near, far, dtype=np.float64).T


def unit_vector(vector: object) -> np.ndarray:
    """``vector`` scaled to length 1, first by its largest component, so that vectors whose
    length under- or overflows float64 (1e-200, 1e308) keep their direction; zero stays zero."""
    values = np.asarray(vector, dtype=np.float64)
    largest = np.abs(values).max()
    if not largest > 0.0:
        return np.zeros_like(values)
    scaled = values / largest
    return scaled / np.linalg.norm(scaled)


def look_at(eye: np.ndarray, target: np.ndarray, up: np.ndarray) -> np.ndarray:
    """View matrix putting ``eye`` at the origin and ``target`` on the -Z axis, ``up`` towards +Y."""
    eye, target, up = (np.asarray(v, dtype=np.float64) for v in (eye, target, up))
    forward = target - eye
    if np.linalg.norm(forward) == 0.0 or np.linalg.norm(np.cross(forward, up)) == 0.0:
        raise InvalidArgumentError(
            "look_at needs a target away from the eye and an up not along the view", field="target"
        )
    return matrix44.create_look_at(eye, target, up, dtype=np.float64).T


def translation(offsets: np.ndarray) -> np.ndarray:
    """Translation matrices (..., 4, 4) for offsets (..., 3)."""
    offsets = np.asarray(offsets, dtype=np.float64)
    matrices = np.broadcast_to(np.eye(4), (*offsets.shape[:-1], 4, 4)).copy()
    matrices[..., :3, 3] = offsets
    return matrices


def to_gl(matrices: np.ndarray) -> np.ndarray:
    """float32 column-major data (what GLSL ``mat4`` expects) of (..., 4, 4) matrices."""
    return np.ascontiguousarray(np.swapaxes(matrices, -1, -2), dtype=np.float32)


def decompose(matrices: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Translation (..., 3), rotation (..., 4) x, y, z, w and scale (..., 3) of affine matrices
    (..., 4, 4) with ``M = T · R · S``: exact for such matrices (a negative determinant gives a
    negative x scale); for a sheared one, the nearest rotation (polar decomposition) and the
    scales along it. A zero scale leaves its axis's rotation to the other two."""
    from player.maths import quaternion as quat

    matrices = np.asarray(matrices, dtype=np.float64)
    linear = matrices[..., :3, :3].copy()
    mirrored = np.linalg.det(linear) < 0.0
    linear[..., :, 0] = np.where(mirrored[..., None], -linear[..., :, 0], linear[..., :, 0])
    left, _, right = np.linalg.svd(linear)
    improper = np.linalg.det(left @ right) < 0.0  # only with a zero scale: choose the proper one
    left[..., :, 2] = np.where(improper[..., None], -left[..., :, 2], left[..., :, 2])
    rotation = left @ right
    scale = np.einsum("...ji,...ji->...i", rotation, linear)  # the diagonal of Rᵀ · linear
    scale[..., 0] = np.where(mirrored, -scale[..., 0], scale[..., 0])
    return matrices[..., :3, 3].copy(), quat.from_matrix3(rotation), scale
