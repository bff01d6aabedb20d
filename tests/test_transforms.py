"""The matrix conventions the renderer relies on, pinned against matrices written out by hand.

``transforms`` is column-vector (``v' = M @ v``); pyrr, which builds the perspective and
look-at matrices, is row-vector (``v' = v @ M``), and ``Matrix44 * Matrix44`` applies its
right operand first. These tests hold each of those facts, so a change on either side shows.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pyrr import Matrix44, Vector4, matrix44

from player.maths.transforms import look_at, perspective, to_gl, translation


def _gl_perspective(fov_y_degrees: float, aspect: float, near: float, far: float) -> np.ndarray:
    """gluPerspective's matrix as its manual writes it (column vectors)."""
    f = 1.0 / math.tan(math.radians(fov_y_degrees) / 2.0)
    return np.array(
        [
            [f / aspect, 0.0, 0.0, 0.0],
            [0.0, f, 0.0, 0.0],
            [0.0, 0.0, (far + near) / (near - far), 2.0 * far * near / (near - far)],
            [0.0, 0.0, -1.0, 0.0],
        ]
    )


def _projected(matrix: np.ndarray, point: list[float]) -> np.ndarray:
    clip = matrix @ np.array([*point, 1.0])
    return clip[:3] / clip[3]


@pytest.mark.parametrize(
    ("fov", "aspect", "near", "far"), [(60.0, 16 / 9, 0.1, 100.0), (20.0, 0.5, 2.0, 7.0)]
)
def test_perspective_is_opengls(fov: float, aspect: float, near: float, far: float) -> None:
    """The camera looks down -z; depth -near..-far maps to -1..1; the top of the view is y = 1."""
    matrix = perspective(fov, aspect, near, far)
    np.testing.assert_allclose(matrix, _gl_perspective(fov, aspect, near, far), rtol=1e-15, atol=1e-15)
    assert _projected(matrix, [0.0, 0.0, -near])[2] == pytest.approx(-1.0)
    assert _projected(matrix, [0.0, 0.0, -far])[2] == pytest.approx(1.0)
    top = near * math.tan(math.radians(fov) / 2.0)
    np.testing.assert_allclose(_projected(matrix, [top * aspect, top, -near]), [1.0, 1.0, -1.0])


def test_perspective_with_no_far_plane_is_the_limit() -> None:
    """Depth of a point 1e12 away is 1 within float64; the near plane is still -1."""
    matrix = perspective(50.0, 1.5, 0.1, math.inf)
    np.testing.assert_allclose(matrix, _gl_perspective(50.0, 1.5, 0.1, 1e15), rtol=1e-12, atol=1e-12)
    assert _projected(matrix, [0.0, 0.0, -0.1])[2] == pytest.approx(-1.0)


def test_look_at_puts_the_eye_at_the_origin_and_the_target_down_minus_z() -> None:
    eye, target, up = np.array([4.0, 3.0, 5.0]), np.array([1.0, 1.0, -1.0]), np.array([0.0, 1.0, 0.0])
    view = look_at(eye, target, up)
    np.testing.assert_allclose(view @ [*eye, 1.0], [0.0, 0.0, 0.0, 1.0], atol=1e-14)
    distance = np.linalg.norm(target - eye)
    np.testing.assert_allclose(view @ [*target, 1.0], [0.0, 0.0, -distance, 1.0], atol=1e-14)
    rotation = view[:3, :3]
    np.testing.assert_allclose(rotation @ rotation.T, np.eye(3), atol=1e-15)
    assert np.linalg.det(rotation) == pytest.approx(1.0)  # a rotation: right-handed, not mirrored
    assert (rotation @ up)[1] > 0.0 and (rotation @ up)[0] == pytest.approx(0.0, abs=1e-15)
    # Hand-built: rows are the camera's right, up and backward axes.
    backward = (eye - target) / distance
    right = np.cross(up, backward) / np.linalg.norm(np.cross(up, backward))
    np.testing.assert_allclose(rotation, np.stack([right, np.cross(backward, right), backward]), atol=1e-15)


def test_pyrr_is_row_vector_and_multiplies_its_right_operand_first() -> None:
    """What ``transforms`` assumes of pyrr: its matrices act on row vectors (so they are
    transposed here), a translation sits in the last row, and ``A * B`` applies B first."""
    np.testing.assert_array_equal(
        matrix44.create_perspective_projection(60.0, 1.5, 0.1, 100.0, dtype=np.float64).T,
        perspective(60.0, 1.5, 0.1, 100.0),
    )
    moved = matrix44.create_from_translation([1.0, 2.0, 3.0], dtype=np.float64)
    np.testing.assert_array_equal(moved[3, :3], [1.0, 2.0, 3.0])
    np.testing.assert_array_equal(moved.T, translation([1.0, 2.0, 3.0]))
    scale = Matrix44.from_scale([2.0, 2.0, 2.0])
    shift = Matrix44.from_translation([1.0, 0.0, 0.0])
    point = Vector4([1.0, 0.0, 0.0, 1.0])
    # shift * scale: the scale applies first (1 -> 2), then the shift (-> 3)
    np.testing.assert_allclose(np.asarray(point) @ np.asarray(shift * scale), [3.0, 0.0, 0.0, 1.0])
    np.testing.assert_allclose(np.asarray(point) @ np.asarray(scale * shift), [4.0, 0.0, 0.0, 1.0])


def test_to_gl_is_column_major_float32() -> None:
    """GLSL reads a mat4 column by column: the translation's floats come 13th to 15th."""
    data = to_gl(translation(np.array([[1.0, 2.0, 3.0]])))
    assert data.dtype == np.float32 and data.flags.c_contiguous
    np.testing.assert_array_equal(data.reshape(-1)[12:15], [1.0, 2.0, 3.0])
