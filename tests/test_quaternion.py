"""Tests for player.maths.quaternion, with scipy's Rotation (also x, y, z, w) as the oracle."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from scipy.spatial.transform import Rotation, Slerp

from player.errors import InvalidArgumentError
from player.maths import quaternion as quat

TAIT_BRYAN = ["XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"]
PROPER_EULER = ["XYX", "XZX", "YXY", "YZY", "ZXZ", "ZYZ"]


def random_quats(n: int, seed: int) -> np.ndarray:
    """Return n random unit quaternions (uniform on rotations), reproducible."""
    rng = np.random.default_rng(seed)
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def assert_same_rotation(q: np.ndarray, r: np.ndarray, atol: float = 1e-12) -> None:
    """Assert q and r are equal up to sign (q and -q are the same rotation), per quaternion."""
    q, r = np.asarray(q), np.asarray(r)
    err = np.minimum(np.abs(q - r).max(axis=-1), np.abs(q + r).max(axis=-1))
    assert np.all(err <= atol), f"max error {err.max()}"


unit_quat = (
    hnp.arrays(np.float64, 4, elements=st.floats(-1.0, 1.0, allow_nan=False))
    .filter(lambda q: np.linalg.norm(q) > 1e-3)
    .map(lambda q: q / np.linalg.norm(q))
)


# --------------------------------------------------------------------------- algebra


def test_identity_is_read_only() -> None:
    assert np.array_equal(quat.IDENTITY, [0.0, 0.0, 0.0, 1.0])
    with pytest.raises(ValueError):
        quat.IDENTITY[0] = 1.0


def test_multiply_matches_scipy_composition() -> None:
    a, b = random_quats(200, 1), random_quats(200, 2)
    expected = (Rotation.from_quat(a) * Rotation.from_quat(b)).as_quat()
    assert_same_rotation(quat.multiply(a, b), expected)


def test_multiply_composes_rotations_and_broadcasts() -> None:
    a, b = random_quats(50, 3), random_quats(50, 4)
    v = np.random.default_rng(5).normal(size=(50, 3))
    np.testing.assert_allclose(
        quat.rotate(quat.multiply(a, b), v),
        quat.rotate(a, quat.rotate(b, v)),
        atol=1e-12,
    )
    # (4,) against (50, 4) and (5, 1, 4) against (1, 10, 4)
    assert quat.multiply(a[0], b).shape == (50, 4)
    assert quat.multiply(a[:5, None], b[None, :10]).shape == (5, 10, 4)
    np.testing.assert_allclose(quat.multiply(quat.IDENTITY, a), a, atol=0)
    # lists are accepted
    np.testing.assert_allclose(quat.multiply([0, 0, 0, 1], [1, 0, 0, 0]), [1, 0, 0, 0])


def test_multiply_is_associative() -> None:
    a, b, c = random_quats(100, 6), random_quats(100, 7), random_quats(100, 8) * 2.5
    np.testing.assert_allclose(
        quat.multiply(quat.multiply(a, b), c),
        quat.multiply(a, quat.multiply(b, c)),
        atol=1e-14,
    )


def test_inverse_and_conjugate_identities() -> None:
    q = random_quats(100, 9)
    np.testing.assert_allclose(quat.conjugate(q), q * [-1, -1, -1, 1], atol=0)
    np.testing.assert_allclose(quat.inverse(q), quat.conjugate(q), atol=1e-15)
    np.testing.assert_allclose(
        quat.multiply(q, quat.inverse(q)),
        np.broadcast_to(quat.IDENTITY, q.shape),
        atol=1e-15,
    )
    p = q * np.random.default_rng(10).uniform(0.1, 10.0, size=(100, 1))  # non-unit
    np.testing.assert_allclose(
        quat.multiply(quat.inverse(p), p),
        np.broadcast_to(quat.IDENTITY, p.shape),
        atol=1e-14,
    )
    np.testing.assert_allclose(quat.norm(quat.normalize(p)), 1.0, atol=1e-15)
    # conj(a b) = conj(b) conj(a)
    a, b = random_quats(100, 11), random_quats(100, 12)
    np.testing.assert_allclose(
        quat.conjugate(quat.multiply(a, b)),
        quat.multiply(quat.conjugate(b), quat.conjugate(a)),
        atol=1e-15,
    )
    np.testing.assert_allclose(quat.dot(q, q), 1.0, atol=1e-15)
    np.testing.assert_allclose(quat.norm(p), np.linalg.norm(p, axis=-1), rtol=1e-15)


def test_rotate_matches_scipy_apply_and_matrix() -> None:
    q = random_quats(300, 13)
    v = np.random.default_rng(14).normal(size=(300, 3))
    out = quat.rotate(q, v)
    np.testing.assert_allclose(out, Rotation.from_quat(q).apply(v), atol=1e-13)
    np.testing.assert_allclose(out, np.einsum("...ij,...j->...i", quat.to_matrix3(q), v), atol=1e-13)
    # one quaternion, many vectors
    np.testing.assert_allclose(quat.rotate(q[0], v), Rotation.from_quat(q[0]).apply(v), atol=1e-13)


@given(unit_quat, hnp.arrays(np.float64, 3, elements=st.floats(-10, 10)))
def test_rotate_preserves_length(q: np.ndarray, v: np.ndarray) -> None:
    np.testing.assert_allclose(np.linalg.norm(quat.rotate(q, v)), np.linalg.norm(v), atol=1e-12)


# --------------------------------------------------------------------------- axis-angle, Euler


def test_from_axis_angle_matches_scipy_rotvec() -> None:
    rng = np.random.default_rng(15)
    axis = rng.normal(size=(200, 3))
    angle = rng.uniform(-2 * np.pi, 2 * np.pi, size=200)
    unit = axis / np.linalg.norm(axis, axis=-1, keepdims=True)
    expected = Rotation.from_rotvec(unit * angle[:, None]).as_quat()
    assert_same_rotation(quat.from_axis_angle(axis * 3.7, angle), expected)  # axis normalized
    np.testing.assert_allclose(quat.from_axis_angle([0, 0, 1], np.pi / 2), [0, 0, np.sqrt(0.5), np.sqrt(0.5)])
    assert quat.from_axis_angle([1, 0, 0], np.zeros(7)).shape == (7, 4)


def test_to_axis_angle_round_trip() -> None:
    q = random_quats(300, 16)
    axis, angle = quat.to_axis_angle(q)
    assert np.all((angle >= 0) & (angle <= np.pi))
    np.testing.assert_allclose(np.linalg.norm(axis, axis=-1), 1.0, atol=1e-15)
    assert_same_rotation(quat.from_axis_angle(axis, angle), q, atol=1e-14)
    # sign invariance and shortest representation
    axis2, angle2 = quat.to_axis_angle(-q)
    np.testing.assert_allclose(angle2, angle, atol=0)
    np.testing.assert_allclose(axis2, axis, atol=0)
    # rotation vector agrees with scipy (which also picks angle in [0, pi])
    np.testing.assert_allclose(axis * angle[:, None], Rotation.from_quat(q).as_rotvec(), atol=1e-12)
    # identity and tiny angles
    axis0, angle0 = quat.to_axis_angle(quat.IDENTITY)
    np.testing.assert_array_equal(axis0, [1.0, 0.0, 0.0])
    assert angle0 == 0.0
    axis_t, angle_t = quat.to_axis_angle(quat.from_axis_angle([0, 1, 0], 1e-9))
    np.testing.assert_allclose(angle_t, 1e-9, rtol=1e-12)
    np.testing.assert_allclose(axis_t, [0, 1, 0], atol=1e-15)
    # an angle larger than pi is reported as the shorter one about the opposite axis
    axis_l, angle_l = quat.to_axis_angle(quat.from_axis_angle([0, 0, 1], 1.5 * np.pi))
    np.testing.assert_allclose(angle_l, 0.5 * np.pi, atol=1e-15)
    np.testing.assert_allclose(axis_l, [0, 0, -1], atol=1e-15)


@pytest.mark.parametrize("degrees", [False, True])
@pytest.mark.parametrize("order", TAIT_BRYAN + [o.lower() for o in TAIT_BRYAN])
def test_from_euler_matches_scipy(order: str, degrees: bool) -> None:
    rng = np.random.default_rng(17)
    angles = rng.uniform(-np.pi, np.pi, size=(100, 3))
    if degrees:
        angles = np.rad2deg(angles)
    expected = Rotation.from_euler(order, angles, degrees=degrees).as_quat()
    assert_same_rotation(quat.from_euler(angles, order, degrees=degrees), expected, atol=1e-13)


@pytest.mark.parametrize("order", PROPER_EULER + [o.lower() for o in PROPER_EULER])
def test_from_euler_proper_orders_match_scipy(order: str) -> None:
    angles = np.random.default_rng(18).uniform(-np.pi, np.pi, size=(50, 3))
    assert_same_rotation(
        quat.from_euler(angles, order),
        Rotation.from_euler(order, angles).as_quat(),
        atol=1e-13,
    )


def test_from_euler_intrinsic_is_product_in_order() -> None:
    angles = np.array([0.3, -1.1, 2.0])
    qx = quat.from_axis_angle([1, 0, 0], angles[0])
    qy = quat.from_axis_angle([0, 1, 0], angles[1])
    qz = quat.from_axis_angle([0, 0, 1], angles[2])
    np.testing.assert_allclose(
        quat.from_euler(angles, "XYZ"),
        quat.multiply(quat.multiply(qx, qy), qz),
        atol=1e-15,
    )
    np.testing.assert_allclose(
        quat.from_euler(angles, "xyz"),
        quat.multiply(quat.multiply(qz, qy), qx),
        atol=1e-15,
    )
    assert quat.from_euler(np.zeros((2, 5, 3))).shape == (2, 5, 4)


def _elementary_product(angles: np.ndarray, order: str) -> np.ndarray:
    """``from_euler`` as numpy wrote it before its compiled product: three zero-filled
    elementary quaternions multiplied with ``quat.multiply`` (the reference for its bits)."""
    half = 0.5 * angles
    sin_h, cos_h = np.sin(half), np.cos(half)
    elementary = []
    for k, letter in enumerate(order.lower()):
        q = np.zeros((*angles.shape[:-1], 4))
        q[..., "xyz".index(letter)] = sin_h[..., k]
        q[..., 3] = cos_h[..., k]
        elementary.append(q)
    first, middle, last = elementary if order.isupper() else elementary[::-1]
    return quat.multiply(quat.multiply(first, middle), last)


@pytest.mark.parametrize("order", TAIT_BRYAN + PROPER_EULER + [o.lower() for o in TAIT_BRYAN + PROPER_EULER])
def test_from_euler_is_the_elementary_product_bit_for_bit(order: str) -> None:
    """The compiled product gives ``multiply``'s bits, signed zeros included: angles of 0, -0,
    ±π, ±2π (cosines of -1, sines of -0) and tiny ones, in any leading shape."""
    rng = np.random.default_rng(23)
    special = np.array([0.0, -0.0, np.pi, -np.pi, 2 * np.pi, -2 * np.pi, np.pi / 2, 1e-300, -1e-300, 40.0])
    angles = rng.uniform(-7.0, 7.0, size=(4, 300, 3))
    picked = rng.random(angles.shape) < 0.4
    angles[picked] = rng.choice(special, int(picked.sum()))
    got = quat.from_euler(angles, order)
    assert got.shape == (4, 300, 4)
    assert got.tobytes() == _elementary_product(angles, order).tobytes()
    fortran = np.asfortranarray(angles[0])
    assert quat.from_euler(fortran, order).tobytes() == _elementary_product(fortran, order).tobytes()
    one = angles[1, 7]
    assert quat.from_euler(one, order).tobytes() == _elementary_product(one, order).tobytes()
    assert quat.from_euler(np.zeros((0, 3)), order).shape == (0, 4)


@pytest.mark.parametrize("order", ["XYx", "XXY", "XYY", "XY", "XYZW", "abc", "", 123])
def test_from_euler_rejects_invalid_order(order: object) -> None:
    with pytest.raises(InvalidArgumentError):
        quat.from_euler([0.1, 0.2, 0.3], order)  # type: ignore[arg-type]


# --------------------------------------------------------------------------- matrices


def test_to_matrix3_and_4_match_scipy() -> None:
    q = random_quats(200, 19)
    m3 = quat.to_matrix3(q)
    np.testing.assert_allclose(m3, Rotation.from_quat(q).as_matrix(), atol=1e-14)
    np.testing.assert_allclose(m3 @ np.swapaxes(m3, -1, -2), np.broadcast_to(np.eye(3), m3.shape), atol=1e-14)
    np.testing.assert_allclose(np.linalg.det(m3), 1.0, atol=1e-14)
    m4 = quat.to_matrix4(q)
    assert m4.shape == (200, 4, 4)
    np.testing.assert_array_equal(m4[:, :3, :3], m3)
    np.testing.assert_array_equal(m4[:, 3], np.broadcast_to([0, 0, 0, 1.0], (200, 4)))
    np.testing.assert_array_equal(m4[:, :3, 3], 0.0)
    # non-unit input gives the same rotation matrix
    np.testing.assert_allclose(quat.to_matrix3(q * 3.0), m3, atol=1e-14)


def test_from_matrix3_round_trip() -> None:
    q = random_quats(500, 20)
    back = quat.from_matrix3(quat.to_matrix3(q))
    assert_same_rotation(back, q, atol=1e-14)
    assert np.all(back[:, 3] >= 0)
    assert_same_rotation(quat.from_matrix3(Rotation.from_quat(q).as_matrix()), q, atol=1e-14)


@pytest.mark.parametrize("axis", [[1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 0], [1, -1, 1]])
def test_from_matrix3_half_turns(axis: list[float]) -> None:
    q = quat.from_axis_angle(axis, np.pi)
    assert_same_rotation(quat.from_matrix3(quat.to_matrix3(q)), q, atol=1e-15)
    near = quat.from_axis_angle(axis, np.pi - 1e-7)
    assert_same_rotation(quat.from_matrix3(quat.to_matrix3(near)), near, atol=1e-14)


def test_from_matrix3_batched_shapes_and_identity() -> None:
    np.testing.assert_array_equal(quat.from_matrix3(np.eye(3)), [0, 0, 0, 1.0])
    q = random_quats(24, 21).reshape(2, 3, 4, 4)
    assert_same_rotation(quat.from_matrix3(quat.to_matrix3(q)), q, atol=1e-14)
    with pytest.raises(InvalidArgumentError):
        quat.from_matrix3(np.eye(4))


# --------------------------------------------------------------------------- exp, log, power


def test_log_exp_round_trip() -> None:
    q = random_quats(300, 22)
    lq = quat.log(q)
    np.testing.assert_allclose(lq[:, 3], 0.0, atol=1e-15)
    np.testing.assert_allclose(quat.exp(lq), q, atol=1e-14)
    # log of a unit quaternion is axis * theta / 2
    axis, angle = quat.to_axis_angle(q)
    sign = np.where(q[:, 3] < 0, -1.0, 1.0)
    positive = q * sign[:, None]
    np.testing.assert_allclose(quat.log(positive)[:, :3], axis * angle[:, None] / 2, atol=1e-14)
    # general quaternions
    p = q * np.random.default_rng(23).uniform(0.1, 5.0, size=(300, 1))
    np.testing.assert_allclose(quat.exp(quat.log(p)), p, rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(quat.log(p)[:, 3], np.log(np.linalg.norm(p, axis=-1)), atol=1e-15)


@pytest.mark.parametrize(
    "angle",
    [0.0, 1e-15, 1e-12, 1e-9, 1e-6, 1e-4, 0.5, np.pi - 1e-6, np.pi - 1e-9, np.pi],
)
def test_log_exp_round_trip_extreme_angles(angle: float) -> None:
    axis = np.array([0.3, -0.5, 0.8])
    q = quat.from_axis_angle(axis, angle)
    np.testing.assert_allclose(quat.exp(quat.log(q)), q, atol=1e-12, rtol=0)
    np.testing.assert_allclose(quat.exp(quat.log(-q)), -q, atol=1e-12, rtol=0)
    lq = quat.log(q)
    np.testing.assert_allclose(np.linalg.norm(lq[:3]), angle / 2, rtol=1e-12, atol=1e-300)


def test_exp_of_pure_quaternion() -> None:
    v = np.array([[0.0, 0.0, 0.0], [1e-10, 0.0, 0.0], [0.3, 0.4, 0.0]])
    p = np.concatenate([v, np.zeros((3, 1))], axis=-1)
    out = quat.exp(p)
    n = np.linalg.norm(v, axis=-1)
    expected_w = np.cos(n)
    np.testing.assert_allclose(out[:, 3], expected_w, atol=1e-16)
    np.testing.assert_allclose(out[1, :3], [1e-10, 0, 0], rtol=1e-15)
    np.testing.assert_allclose(out[2, :3], np.sin(0.5) * v[2] / 0.5, atol=1e-16)
    np.testing.assert_allclose(quat.exp([0, 0, 0, 1.0]), [0, 0, 0, np.e], rtol=1e-15)


def test_log_of_negative_real_and_zero() -> None:
    out = quat.log([0.0, 0.0, 0.0, -1.0])
    np.testing.assert_allclose(quat.exp(out), [0, 0, 0, -1.0], atol=1e-15)
    with pytest.raises(InvalidArgumentError):
        quat.log([0.0, 0.0, 0.0, 0.0])


def test_power() -> None:
    q = random_quats(100, 24)
    qqq = quat.multiply(quat.multiply(q, q), q)
    np.testing.assert_allclose(quat.power(q, 3), qqq, atol=1e-14)
    np.testing.assert_allclose(quat.power(q, 2), quat.multiply(q, q), atol=1e-14)
    np.testing.assert_allclose(quat.power(q, 1), q, atol=1e-15)
    np.testing.assert_allclose(quat.power(q, 0), np.broadcast_to(quat.IDENTITY, q.shape), atol=1e-15)
    np.testing.assert_allclose(quat.power(q, -1), quat.inverse(q), atol=1e-14)
    half = quat.power(q, 0.5)
    np.testing.assert_allclose(quat.multiply(half, half), q, atol=1e-14)
    # s as an array broadcasting against the leading dims
    s = np.linspace(0, 1, 7)
    assert quat.power(q[0], s).shape == (7, 4)
    assert quat.power(q, np.full(100, 2.0)).shape == (100, 4)


# --------------------------------------------------------------------------- slerp, nlerp


def test_slerp_endpoints_exact() -> None:
    q0, q1 = random_quats(200, 25), random_quats(200, 26)
    aligned = np.where(np.sum(q0 * q1, axis=-1, keepdims=True) < 0, -q1, q1)
    np.testing.assert_allclose(quat.slerp(q0, q1, 0.0), q0, atol=1e-15, rtol=0)
    np.testing.assert_allclose(quat.slerp(q0, q1, 1.0), aligned, atol=1e-15, rtol=0)
    np.testing.assert_allclose(quat.slerp(q0, q1, 1.0, shortest=False), q1, atol=1e-15, rtol=0)


def test_slerp_constant_angular_velocity() -> None:
    q0, q1 = random_quats(50, 27), random_quats(50, 28)
    total = quat.angle_between(q0, q1)
    for t in np.linspace(0.0, 1.0, 41):
        out = quat.slerp(q0, q1, t)
        np.testing.assert_allclose(quat.angle_between(out, q0), t * total, atol=1e-12)
        np.testing.assert_allclose(quat.angle_between(out, q1), (1 - t) * total, atol=1e-12)


def test_slerp_t_array_broadcasting() -> None:
    q0, q1 = random_quats(1, 29)[0], random_quats(1, 30)[0]
    t = np.linspace(0, 1, 11)
    out = quat.slerp(q0, q1, t)
    assert out.shape == (11, 4)
    for i, ti in enumerate(t):
        np.testing.assert_allclose(out[i], quat.slerp(q0, q1, ti), atol=1e-15)
    q0s, q1s = random_quats(6, 31), random_quats(6, 32)
    ts = np.random.default_rng(33).uniform(size=6)
    out = quat.slerp(q0s, q1s, ts)
    for i in range(6):
        np.testing.assert_allclose(out[i], quat.slerp(q0s[i], q1s[i], ts[i]), atol=1e-15)
    assert quat.slerp(q0s[:, None], q1s[:, None], np.zeros((6, 3))).shape == (6, 3, 4)


def test_slerp_matches_scipy() -> None:
    q0, q1 = random_quats(40, 34), random_quats(40, 35)
    t = np.linspace(0, 1, 17)
    for a, b in zip(q0, q1, strict=True):
        expected = Slerp([0.0, 1.0], Rotation.from_quat(np.stack([a, b])))(t).as_quat()
        assert_same_rotation(quat.slerp(a, b, t), expected, atol=1e-12)


def test_slerp_shortest_path_on_sign_flipped_keys() -> None:
    q0, q1 = random_quats(100, 36), random_quats(100, 37)
    total = quat.angle_between(q0, q1)
    for t in np.linspace(0, 1, 21):
        a = quat.slerp(q0, q1, t)
        b = quat.slerp(q0, -q1, t)
        assert_same_rotation(a, b, atol=1e-14)
        assert np.all(quat.angle_between(b, q0) <= total + 1e-12)
    # the long way round is available with shortest=False
    key0 = quat.from_axis_angle([0, 0, 1], 0.0)
    key1 = -quat.from_axis_angle([0, 0, 1], np.deg2rad(30))
    long_mid = quat.slerp(key0, key1, 0.5, shortest=False)
    np.testing.assert_allclose(quat.angle_between(long_mid, key0), np.deg2rad(165), atol=1e-12)
    short_mid = quat.slerp(key0, key1, 0.5)
    np.testing.assert_allclose(quat.angle_between(short_mid, key0), np.deg2rad(15), atol=1e-12)


def test_slerp_is_not_nlerp() -> None:
    q0 = quat.from_axis_angle([0, 0, 1], 0.0)
    q1 = quat.from_axis_angle([0, 0, 1], np.deg2rad(20))
    t = 0.25
    s = quat.slerp(q0, q1, t)
    n = quat.nlerp(q0, q1, t)
    np.testing.assert_allclose(quat.angle_between(s, q0), np.deg2rad(5), atol=1e-14)
    # nlerp lags behind at t = 0.25 by a measurable (~0.0025 degrees) amount
    lag = np.rad2deg(np.deg2rad(5) - quat.angle_between(n, q0))
    assert lag > 1e-3
    assert np.abs(s - n).max() > 1e-6


def test_slerp_tiny_angles_and_unit_norm() -> None:
    q0 = random_quats(20, 38)
    for eps in [0.0, 1e-16, 1e-12, 1e-9, 1e-7, 1e-4]:
        axis = np.random.default_rng(39).normal(size=(20, 3))
        q1 = quat.multiply(q0, quat.from_axis_angle(axis, eps))
        for t in [0.0, 0.3, 0.5, 1.0]:
            out = quat.slerp(q0, q1, t)
            assert np.all(np.isfinite(out))
            np.testing.assert_allclose(quat.norm(out), 1.0, atol=1e-15)
            np.testing.assert_allclose(quat.angle_between(out, q0), t * eps, atol=1e-15, rtol=1e-6)
    # identical and antipodal keys
    np.testing.assert_allclose(quat.slerp(q0, q0, 0.7), q0, atol=1e-15)
    out = quat.slerp(q0, -q0, 0.5, shortest=False)
    np.testing.assert_allclose(quat.norm(out), 1.0, atol=1e-15)
    np.testing.assert_allclose(np.abs(quat.dot(out, q0)), 0.0, atol=1e-15)


@settings(max_examples=200)
@given(unit_quat, unit_quat, st.floats(0.0, 1.0))
def test_slerp_unit_and_within_key_angle(q0: np.ndarray, q1: np.ndarray, t: float) -> None:
    out = quat.slerp(q0, q1, t)
    np.testing.assert_allclose(quat.norm(out), 1.0, atol=1e-15)
    total = quat.angle_between(q0, q1)
    np.testing.assert_allclose(quat.angle_between(out, q0), t * total, atol=1e-11)


def test_nlerp_unit_and_on_the_great_arc() -> None:
    q0, q1 = random_quats(100, 40), random_quats(100, 41)
    total = quat.angle_between(q0, q1)
    for t in np.linspace(0, 1, 11):
        n = quat.nlerp(q0, q1, t)
        np.testing.assert_allclose(quat.norm(n), 1.0, atol=1e-15)
        # on the same arc: angle(q0, n) + angle(n, q1) == angle(q0, q1)
        np.testing.assert_allclose(quat.angle_between(q0, n) + quat.angle_between(n, q1), total, atol=1e-12)
        # in the plane of q0 and aligned q1
        aligned = np.where(np.sum(q0 * q1, axis=-1, keepdims=True) < 0, -q1, q1)
        basis = np.stack([q0, aligned], axis=-1)  # (100, 4, 2)
        gram = np.einsum("nki,nkj->nij", basis, basis)
        coef = np.linalg.solve(gram, np.einsum("nki,nk->ni", basis, n)[..., None])[..., 0]
        residual = n - np.einsum("nij,nj->ni", basis, coef)
        np.testing.assert_allclose(residual, 0.0, atol=1e-13)
    assert_same_rotation(quat.nlerp(q0, -q1, 0.4), quat.nlerp(q0, q1, 0.4), atol=1e-15)
    np.testing.assert_allclose(quat.nlerp(q0, q1, 0.0), q0, atol=1e-15)


# --------------------------------------------------------------------------- squad


def test_slerp_far_outside_the_keys() -> None:
    """Past |t| = 2**53, (1 - t) + t lost the 1: equal keys gave NaN (slerp(q, q, -2e16)).
    Far out slerp turns q0 within the keys' plane: q0 itself for equal keys, the angle t times
    the keys' for others, and the same as inside where the two ways meet (|t| = 2)."""
    q = quat.normalize([0.1, -0.2, 0.3, 0.9])
    for t in (-2e16, 5.0, 1e300):
        np.testing.assert_array_equal(quat.slerp(q, q, t), q)
    identity, turn = np.array([0.0, 0.0, 0.0, 1.0]), np.array([0.0, 0.0, np.sin(0.15), np.cos(0.15)])
    for t in (1e10 + 0.5, -3.5, 2.5e7):
        far = quat.slerp(identity, turn, t)
        expected = np.array([0.0, 0.0, np.sin(0.15 * t), np.cos(0.15 * t)])
        assert np.abs(far - expected).max() < 1e-15 * max(1.0, abs(t)), (t, far, expected)
    q1 = quat.normalize([-0.3, 0.5, 0.1, 0.7])
    inside = quat.slerp(q, q1, np.array([2.0, -2.0]))
    outside = quat.slerp(q, q1, np.array([np.nextafter(2.0, 3.0), np.nextafter(-2.0, -3.0)]))
    np.testing.assert_allclose(outside, inside, atol=1e-14)


def test_squad_endpoints_unit_and_reduces_to_slerp() -> None:
    keys = quat.align_hemisphere(random_quats(6, 42) * 0.2 + np.array([0, 0, 0, 1.0]))
    keys = quat.normalize(keys)
    q_prev, q0, q1, q_next = keys[0], keys[1], keys[2], keys[3]
    a0 = quat.squad_control_point(q_prev, q0, q1)
    a1 = quat.squad_control_point(q0, q1, q_next)
    np.testing.assert_allclose(quat.squad(q0, q1, a0, a1, 0.0), q0, atol=1e-15)
    np.testing.assert_allclose(quat.squad(q0, q1, a0, a1, 1.0), q1, atol=1e-15)
    t = np.linspace(0, 1, 33)
    out = quat.squad(q0, q1, a0, a1, t)
    assert out.shape == (33, 4)
    np.testing.assert_allclose(quat.norm(out), 1.0, atol=1e-15)
    np.testing.assert_allclose(quat.squad(q0, q1, q0, q1, t), quat.slerp(q0, q1, t), atol=1e-15)


def test_squad_refuses_t_beyond_its_limit_by_name() -> None:
    """t = 1e300 was reported as "t contains NaN or infinite values": 2t(1-t) overflowed."""
    q0, q1 = [0, 0, 0, 1], [0, 0, 1, 0]
    for t in (1e300, [0.5, -1e8]):
        with pytest.raises(InvalidArgumentError, match="within") as caught:
            quat.squad(q0, q1, q0, q1, t)
        assert caught.value.field == "t"
    edge = quat.squad(q0, q1, q0, q1, [-quat.SQUAD_T_LIMIT, quat.SQUAD_T_LIMIT])
    np.testing.assert_allclose(quat.norm(edge), 1.0)


def test_squad_control_point_on_uniform_motion_is_the_key() -> None:
    # Keys at a constant angular velocity: the tangent terms cancel, so a == q.
    axis = np.array([0.2, 1.0, -0.4])
    keys = quat.from_axis_angle(axis, np.array([0.1, 0.4, 0.7]))
    np.testing.assert_allclose(quat.squad_control_point(keys[0], keys[1], keys[2]), keys[1], atol=1e-15)
    # then squad equals slerp between those keys
    a = quat.squad_control_point(keys[0], keys[1], keys[2])
    t = np.linspace(0, 1, 9)
    np.testing.assert_allclose(
        quat.squad(keys[1], keys[1], a, a, t),
        np.broadcast_to(keys[1], (9, 4)),
        atol=1e-15,
    )


# --------------------------------------------------------------------------- utilities


def test_angle_between_symmetric_sign_invariant_and_accurate() -> None:
    a, b = random_quats(200, 43), random_quats(200, 44)
    ang = quat.angle_between(a, b)
    assert np.all((ang >= 0) & (ang <= np.pi))
    np.testing.assert_array_equal(ang, quat.angle_between(b, a))
    np.testing.assert_array_equal(ang, quat.angle_between(-a, b))
    np.testing.assert_array_equal(ang, quat.angle_between(a, -b))
    expected = (Rotation.from_quat(a).inv() * Rotation.from_quat(b)).magnitude()
    np.testing.assert_allclose(ang, expected, atol=1e-12)
    for eps in [1e-12, 1e-9, 1e-6]:
        np.testing.assert_allclose(
            quat.angle_between(quat.IDENTITY, quat.from_axis_angle([1, 2, 3], eps)),
            eps,
            rtol=1e-9,
        )
    np.testing.assert_allclose(
        quat.angle_between(quat.IDENTITY, quat.from_axis_angle([1, 0, 0], np.pi)), np.pi
    )
    assert quat.angle_between(a[0], a[0]) == 0.0


def test_align_hemisphere() -> None:
    q = random_quats(200, 45)
    out = quat.align_hemisphere(q)
    assert out is not q
    assert np.all(np.sum(out[1:] * out[:-1], axis=-1) >= 0)
    assert np.all(np.all(out == q, axis=-1) | np.all(out == -q, axis=-1))
    np.testing.assert_array_equal(out[0], q[0])
    # input unchanged
    np.testing.assert_array_equal(q, random_quats(200, 45))
    # along another axis of a batch
    batch = random_quats(5 * 30, 46).reshape(5, 30, 4)
    out_b = quat.align_hemisphere(batch, axis=1)
    assert np.all(np.sum(out_b[:, 1:] * out_b[:, :-1], axis=-1) >= 0)
    for i in range(5):
        np.testing.assert_array_equal(out_b[i], quat.align_hemisphere(batch[i]))
    np.testing.assert_array_equal(quat.align_hemisphere(batch, axis=-2), out_b)
    # a dot of exactly zero counts as positive (no flip)
    ortho = np.array([[0, 0, 0, 1.0], [1, 0, 0, 0.0], [-1, 0, 0, 0.0]])
    np.testing.assert_array_equal(quat.align_hemisphere(ortho), [[0, 0, 0, 1.0], [1, 0, 0, 0], [1, 0, 0, 0]])
    with pytest.raises(InvalidArgumentError):
        quat.align_hemisphere(batch, axis=2)
    with pytest.raises(InvalidArgumentError):
        quat.align_hemisphere(q[0])


def _hostile_terms(shape: tuple[int, ...], seed: int) -> np.ndarray:
    """Terms to add up whose sums cancel, round, over- and underflow: magnitudes from 1e-300 to
    1e300, each term's sign at random, with exact zeros of either sign among them."""
    rng = np.random.default_rng(seed)
    terms = rng.standard_normal(shape) * 10.0 ** rng.choice([-300, -160, -8, 0, 0, 0, 8, 160, 300], shape)
    terms[rng.random(shape) < 0.1] = 0.0
    terms[rng.random(shape) < 0.1] = -0.0
    terms[: max(1, shape[0] // 8)] = -0.0  # rows of -0.0 alone: numpy's sum is +0.0
    return terms


@pytest.mark.parametrize("size", [1, 2, 3, 4, 7, 8, 9])
def test_sum_over_a_short_last_axis_is_np_sum_bit_for_bit(size: int) -> None:
    """``_sum_last`` (the norm's and the hemisphere alignment's sums, column by column) gives
    numpy's bits, signed zeros included, in any layout; 8 and more components go to np.sum."""
    terms = _hostile_terms((600, size), 71 + size)
    layouts = [terms, np.asfortranarray(terms), terms[::3], terms.reshape(6, 100, size).transpose(1, 0, 2)]
    with np.errstate(over="ignore"):
        for values in [*layouts, terms[0]]:
            expected = np.sum(values, axis=-1)
            got = quat._sum_last(values)
            assert np.shape(got) == np.shape(expected)
            assert np.asarray(got).tobytes() == np.asarray(expected).tobytes()


def _align_by_cumprod(qs: np.ndarray, axis: int = 0) -> np.ndarray:
    """``align_hemisphere`` as it was, every key times its sign (the reference for its bits)."""
    seq = np.moveaxis(qs, axis, 0)
    dots = np.sum(seq[1:] * seq[:-1], axis=-1)
    steps = np.where(dots < 0.0, -1.0, 1.0)
    signs = np.concatenate([np.ones((1, *seq.shape[1:-1])), np.cumprod(steps, axis=0)], axis=0)
    return np.moveaxis(seq * signs[..., None], 0, axis)


def test_align_hemisphere_with_and_without_flips_is_the_signed_product_bit_for_bit() -> None:
    """Keys that need no flip come back as a copy (the shortcut), others each times its sign,
    bit for bit as before; dots of ±0 and of hostile sizes flip exactly where numpy's sum did."""
    smooth = quat.from_euler(np.cumsum(np.full((300, 3), 0.01), axis=0), "ZXY")
    hostile = _hostile_terms((300, 4), 5)
    hostile[hostile == 0.0] = 1e-300  # no zero-length keys
    for keys in (smooth, random_quats(300, 12), hostile, smooth[::-1].copy(), np.asfortranarray(smooth)):
        with np.errstate(over="ignore", under="ignore"):
            expected = _align_by_cumprod(keys)
            got = quat.align_hemisphere(keys)
        assert got is not keys and not np.shares_memory(got, keys)
        assert got.tobytes() == expected.tobytes()
    assert not (np.sum(smooth[1:] * smooth[:-1], axis=-1) < 0.0).any()  # the shortcut was taken
    batch = random_quats(5 * 30, 46).reshape(5, 30, 4)
    assert quat.align_hemisphere(batch, axis=1).tobytes() == _align_by_cumprod(batch, 1).tobytes()


@pytest.mark.parametrize("length", [1e-200, 1e-160, 1e160, 1e200, 1e300])
def test_inverse_of_a_tiny_or_huge_quaternion(length: float) -> None:
    """conj(q) / |q|^2: the square under- or overflowed (1e-200 gave [-inf, nan, nan, nan],
    1e200 gave zeros, 1e-160 a subnormal square 1e-5 off), though the inverse is representable."""
    q = random_quats(20, 31) * length
    inverse = quat.inverse(q)
    np.testing.assert_allclose(inverse * length, quat.conjugate(q) / length, rtol=1e-14, atol=0)
    np.testing.assert_allclose(quat.multiply(inverse, q), np.broadcast_to(quat.IDENTITY, q.shape), atol=1e-14)


def test_inverse_that_float64_cannot_hold_is_refused() -> None:
    with pytest.raises(InvalidArgumentError, match="overflows") as caught:
        quat.inverse([1e-310, 0.0, 0.0, 0.0])
    assert caught.value.field == "q"


@pytest.mark.parametrize("length", [1e155, 1e200, 1e300])
def test_exp_and_power_of_a_long_vector_part(length: float) -> None:
    """|v| came from squares that overflowed past ~1e154: exp and power gave NaN quaternions."""
    axis = np.array([0.0, 0.0, 1.0])  # |v| is exactly length: sin there is sensitive to its last bit
    np.testing.assert_allclose(
        quat.exp(np.append(axis * length, 0.0)),
        np.append(axis * np.sin(length), np.cos(length)),
        rtol=1e-15,
        atol=1e-15,
    )
    turned = quat.power(quat.from_axis_angle([0.6, 0.0, 0.8], 1.0), length)
    assert np.all(np.isfinite(turned))
    np.testing.assert_allclose(quat.norm(turned), 1.0, atol=1e-15)


@pytest.mark.parametrize("length", [1e-200, 1e-160, 1e160, 1e200, 1e300])
def test_log_and_power_of_a_tiny_or_huge_quaternion(length: float) -> None:
    """log(s q) = log(q) + (0, 0, 0, log s): |v| came from squares that under- or overflowed,
    so 1e-200 q lost its axis (log gave a vector part of 0) and 1e200 q too (|v| = inf)."""
    q = random_quats(20, 32)
    expected = quat.log(q) + np.array([0.0, 0.0, 0.0, np.log(length)])
    np.testing.assert_allclose(quat.log(q * length), expected, rtol=1e-13, atol=1e-13)
    half = quat.power(q * length, 0.5)  # sqrt(s) times the unit root: the same rotation
    np.testing.assert_allclose(half / np.sqrt(length), quat.power(q, 0.5), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("length", [1e-200, 1e-160, 1e160, 1e200, 1e300])
def test_rotation_matrix_of_a_tiny_or_huge_quaternion(length: float) -> None:
    """to_matrix3 takes any length, but s = 2 / |q|^2 under- or overflowed: 1e-200 q and
    1e200 q gave NaN matrices (0 * inf), 1e-160 q a subnormal square."""
    q = random_quats(20, 33)
    expected = Rotation.from_quat(q).as_matrix()
    np.testing.assert_allclose(quat.to_matrix3(q * length), expected, rtol=0, atol=1e-14)
    np.testing.assert_allclose(quat.to_matrix4(q * length)[:, :3, :3], expected, rtol=0, atol=1e-14)
    longest = quat.to_matrix3([1e308, 1e308, 1e308, 1e308])  # |q| = 2e308 itself overflows
    np.testing.assert_allclose(longest, quat.to_matrix3([0.5, 0.5, 0.5, 0.5]), rtol=0, atol=1e-15)


@pytest.mark.parametrize("length", [1e-200, 1e-160, 1e160, 1e200, 1e308])
def test_axis_angle_with_a_tiny_or_huge_axis(length: float) -> None:
    """The axis is normalized internally, but by squares that under- or overflowed: a 1e-200
    axis was refused as zero-length and a 1e200 one gave (0, 0, 0, cos(angle / 2)), not unit."""
    axis = np.array([[0.6, 0.0, 0.8], [-0.48, 0.6, 0.64]])
    angle = np.array([1.0, -2.5])
    expected = quat.from_axis_angle(axis, angle)
    np.testing.assert_allclose(quat.from_axis_angle(axis * length, angle), expected, rtol=0, atol=1e-15)


def test_exp_that_float64_cannot_hold_is_refused() -> None:
    with pytest.raises(InvalidArgumentError, match="overflows") as caught:
        quat.exp([0.0, 0.0, 0.0, 1000.0])
    assert caught.value.field == "p"


# --------------------------------------------------------------------------- validation


@pytest.mark.parametrize(
    "func",
    [
        quat.normalize,
        quat.conjugate,
        quat.inverse,
        quat.norm,
        quat.log,
        quat.exp,
        quat.to_matrix3,
        quat.to_axis_angle,
    ],
)
def test_wrong_last_dimension_raises(func: Callable[[np.ndarray], object]) -> None:
    with pytest.raises(InvalidArgumentError, match=r"\(\.\.\., 4\)"):
        func(np.zeros((5, 3)) + 1.0)
    with pytest.raises(InvalidArgumentError):
        func(1.0)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_raises(bad: float) -> None:
    q = [0.0, bad, 0.0, 1.0]
    for func in (quat.normalize, quat.log, quat.exp, quat.to_matrix3, quat.conjugate):
        with pytest.raises(InvalidArgumentError, match="NaN or infinite"):
            func(q)
    with pytest.raises(InvalidArgumentError):
        quat.multiply(q, quat.IDENTITY)
    with pytest.raises(InvalidArgumentError):
        quat.slerp(quat.IDENTITY, quat.IDENTITY, bad)
    with pytest.raises(InvalidArgumentError):
        quat.rotate(quat.IDENTITY, [0.0, bad, 1.0])
    with pytest.raises(InvalidArgumentError):
        quat.from_euler([0.0, bad, 0.0])


def test_zero_quaternion_raises() -> None:
    zero = np.zeros(4)
    for func in (
        quat.normalize,
        quat.inverse,
        quat.to_axis_angle,
        quat.log,
        quat.to_matrix3,
    ):
        with pytest.raises(InvalidArgumentError, match="zero-length"):
            func(zero)
    with pytest.raises(InvalidArgumentError, match="zero-length"):
        quat.normalize(np.stack([quat.IDENTITY, zero]))
    with pytest.raises(InvalidArgumentError):
        quat.slerp(zero, quat.IDENTITY, 0.5)
    with pytest.raises(InvalidArgumentError):
        quat.from_axis_angle([0, 0, 0], 1.0)


def test_other_invalid_inputs_raise() -> None:
    with pytest.raises(InvalidArgumentError):
        quat.rotate(quat.IDENTITY, np.zeros((2, 4)))
    with pytest.raises(InvalidArgumentError):
        quat.multiply(np.zeros((3, 4)), np.zeros((2, 4)))
    with pytest.raises(InvalidArgumentError):
        quat.from_euler(np.zeros((2, 2)))
    with pytest.raises(InvalidArgumentError):
        quat.normalize(["a", "b", "c", "d"])
    with pytest.raises(InvalidArgumentError):
        quat.normalize(np.array([1j, 0, 0, 1]))
    assert issubclass(InvalidArgumentError, ValueError)


def test_quaternion_functions_refuse_text_and_booleans() -> None:
    """slerp(q0, q1, '0.5') worked: numpy read the text as 0.5."""
    q0, q1 = [0.0, 0.0, 0.0, 1.0], [0.0, 0.0, 1.0, 0.0]
    with pytest.raises(InvalidArgumentError, match="t must be real numbers, not text"):
        quat.slerp(q0, q1, "0.5")
    with pytest.raises(InvalidArgumentError, match="must be real numbers, not booleans"):
        quat.normalize([True, 0.0, 0.0, 1.0])


@pytest.mark.filterwarnings("ignore::PendingDeprecationWarning")  # np.matrix is on its way out
def test_array_subclasses_are_read_as_plain_arrays() -> None:
    """``np.matrix`` multiplies as matrices: the formulas must see its values as a plain array."""
    rng = np.random.default_rng(12)
    a, b = quat.normalize(rng.normal(size=(1, 4))), quat.normalize(rng.normal(size=(1, 4)))
    product = quat.multiply(np.matrix(a), np.matrix(b))
    assert type(product) is np.ndarray
    np.testing.assert_array_equal(product, quat.multiply(a, b))
    np.testing.assert_array_equal(quat.normalize(np.matrix(a * 3.0)), quat.normalize(a * 3.0))


@pytest.mark.parametrize("scale", [1e154, 1e200, 1e308])
def test_from_matrix3_refuses_entries_too_large_for_a_rotation(scale: float) -> None:
    """A matrix with entries of 1e154 or more is no rotation, and its quaternion's squares
    overflow: it had come back as (0, 0, 0, 0), although the result is documented as normalized."""
    with pytest.raises(InvalidArgumentError, match="not a rotation") as failure:
        quat.from_matrix3(np.eye(3) * scale)
    assert failure.value.field == "m"
    np.testing.assert_allclose(quat.from_matrix3(np.eye(3) * 1.0), [0, 0, 0, 1])  # a rotation still is
