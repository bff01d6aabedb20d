"""Vectorized quaternion maths in numpy (float64), components ordered x, y, z, w (glTF order).

Every function broadcasts over leading dimensions: quaternions are arrays of shape
``(..., 4)`` and vectors ``(..., 3)``; lists are accepted wherever arrays are.
Rotation matrices use the column-vector convention (``v' = M @ v``).  Functions that
need a unit quaternion say so; the ones that cannot work with a zero quaternion
(``normalize``, ``inverse``, ``to_axis_angle``, ``log`` ...) raise
:class:`player.errors.InvalidArgumentError`, as do wrong shapes and NaN/inf inputs.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from player.errors import InvalidArgumentError
from player.maths.euler_product import euler_product
from player.maths.numbers import flag, real_array
from player.maths.polynomial import _not_broadcasting

__all__ = [
    "IDENTITY",
    "SQUAD_T_LIMIT",
    "align_hemisphere",
    "angle_between",
    "conjugate",
    "dot",
    "exp",
    "from_axis_angle",
    "from_euler",
    "from_matrix3",
    "inverse",
    "log",
    "multiply",
    "nlerp",
    "norm",
    "normalize",
    "power",
    "rotate",
    "slerp",
    "squad",
    "squad_control_point",
    "to_axis_angle",
    "to_matrix3",
    "to_matrix4",
]

FloatArray = NDArray[np.float64]

IDENTITY: FloatArray = np.array([0.0, 0.0, 0.0, 1.0])
IDENTITY.flags.writeable = False

# Below this magnitude sin(x)/x is evaluated by its Taylor series (error < x**6/5040).
_SINC_SERIES_BELOW = 1e-4
# Unit quaternions closer than this to antipodal (|q0 + q1|) have no defined great arc.
_ANTIPODAL_BELOW = 1e-12
#: Farthest ``squad`` extrapolates (``|t|``): its outer weight 2t(1-t) grows as t², and the
#: slerp it feeds cancels to NaN from ~1e7 on (the weight itself overflows past ~1e154).
SQUAD_T_LIMIT = 1e6


# --------------------------------------------------------------------------- validation


def _as_float(value: ArrayLike, name: str) -> FloatArray:
    """Convert ``value`` to a finite float64 array or raise InvalidArgumentError."""
    arr = real_array(value, name, copy=False)
    if not np.all(np.isfinite(arr)):
        raise InvalidArgumentError(f"{name} contains NaN or infinite values", field=name)
    return arr


def _as_vectors(value: ArrayLike, name: str, size: int) -> FloatArray:
    """Convert ``value`` to a finite float64 array of shape (..., size) or raise."""
    arr = _as_float(value, name)
    if arr.ndim == 0 or arr.shape[-1] != size:
        raise InvalidArgumentError(f"{name} must have shape (..., {size}), got shape {arr.shape}", field=name)
    return arr


def _as_quat(value: ArrayLike, name: str = "q") -> FloatArray:
    """Convert ``value`` to a finite float64 quaternion array (..., 4) or raise."""
    return _as_vectors(value, name, 4)


def _check_broadcast(*named: tuple[str, tuple[int, ...]]) -> tuple[int, ...]:
    """Return the broadcast of the given leading shapes, or raise InvalidArgumentError."""
    try:
        return np.broadcast_shapes(*(shape for _, shape in named))
    except ValueError:
        desc = ", ".join(f"{name} {shape}" for name, shape in named)
        field = _not_broadcasting(*named)
        raise InvalidArgumentError(f"shapes do not broadcast: {desc}", field=field) from None


#: Below this length (or where the squares overflowed) a norm is taken on the quaternion scaled
#: by its largest component: squares of components under ~1e-154 underflow, over ~1e154 overflow.
_SCALED_NORM_BELOW = 1e-150


def _unscaled(n: FloatArray) -> FloatArray:
    """Where a plain norm ``n`` may have lost its squares to overflow or underflow."""
    return ~np.isfinite(n) | (n < _SCALED_NORM_BELOW)


def _sum_last(values: FloatArray) -> FloatArray:
    """``np.sum(values, axis=-1)`` bit for bit over a last axis of fewer than 8 components, added
    column by column: numpy adds so few terms in turn onto its identity 0.0, so this does the same
    additions (0.0 first, which makes an all -0.0 row +0.0 as numpy does), without the reduction's
    loop per row (1.2 ms of a norm's 1.9 over 70 000 quaternions; the columns take 0.35)."""
    size = values.shape[-1]
    if not 1 <= size < 8:
        return np.sum(values, axis=-1)
    total = values[..., 0] + 0.0
    for column in range(1, size):
        total = total + values[..., column]
    return total


def _norm(q: FloatArray) -> FloatArray:
    """|q| over the last axis, without overflow or underflow for quaternions of any finite size
    (0 for zero)."""
    with np.errstate(over="ignore", under="ignore"):
        n = np.sqrt(_sum_last(q * q))
        odd = _unscaled(n)
        if np.any(odd):  # the same bits as ever for ordinary quaternions; these are rare
            scale = np.max(np.abs(q), axis=-1)
            scaled = q / np.where(scale > 0.0, scale, 1.0)[..., None]
            n = np.where(odd, scale * np.sqrt(np.sum(scaled * scaled, axis=-1)), n)
    return n


def _nonzero_norm(q: FloatArray, name: str, what: str) -> FloatArray:
    """Return |q| over the last axis, raising if any quaternion has zero length."""
    n = _norm(q)
    if np.any(n == 0.0):
        raise InvalidArgumentError(f"{name} contains a zero-length quaternion; cannot {what}", field=name)
    return n


def _sinc(x: FloatArray) -> FloatArray:
    """sin(x)/x, accurate near zero (Taylor series) and equal to 1 at x = 0."""
    x = np.asarray(x, dtype=np.float64)
    small = np.abs(x) < _SINC_SERIES_BELOW
    safe = np.where(small, 1.0, x)
    x2 = x * x
    return np.where(small, 1.0 - x2 / 6.0 + x2 * x2 / 120.0, np.sin(safe) / safe)


def _cross(a: FloatArray, b: FloatArray) -> FloatArray:
    """Cross product over the last axis with broadcasting (no np.cross size checks)."""
    ax, ay, az = a[..., 0], a[..., 1], a[..., 2]
    bx, by, bz = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx], axis=-1)


# --------------------------------------------------------------------------- algebra


def multiply(a: ArrayLike, b: ArrayLike) -> FloatArray:
    """Hamilton product ``a * b``: b then a: rotate(a*b, v) == rotate(a, rotate(b, v))."""
    a = _as_quat(a, "a")
    b = _as_quat(b, "b")
    _check_broadcast(("a", a.shape[:-1]), ("b", b.shape[:-1]))
    ax, ay, az, aw = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bx, by, bz, bw = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    return np.stack(
        [
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ],
        axis=-1,
    )


def conjugate(q: ArrayLike) -> FloatArray:
    """Quaternion conjugate (-x, -y, -z, w); the inverse rotation for unit quaternions."""
    q = _as_quat(q)
    return q * np.array([-1.0, -1.0, -1.0, 1.0])


def norm(q: ArrayLike) -> FloatArray:
    """Euclidean length of each quaternion (shape ``(...)``), without overflow or underflow."""
    return _norm(_as_quat(q))


def dot(a: ArrayLike, b: ArrayLike) -> FloatArray:
    """4D dot product of quaternions (cosine of the half rotation angle between unit ones)."""
    a = _as_quat(a, "a")
    b = _as_quat(b, "b")
    _check_broadcast(("a", a.shape[:-1]), ("b", b.shape[:-1]))
    return np.sum(a * b, axis=-1)


def normalize(q: ArrayLike) -> FloatArray:
    """Scale quaternions to unit length; raises InvalidArgumentError on zero-length input."""
    q = _as_quat(q)
    return _unit(q, _nonzero_norm(q, "q", "normalize"))


def _unit(v: FloatArray, n: FloatArray) -> FloatArray:
    """``v / n`` over the last axis for ``n = _norm(v)`` (nonzero): unit vectors or quaternions;
    huge or tiny ones are divided by their largest component first (``n`` may be inf)."""
    unit = v / n[..., None]
    odd = _unscaled(n)
    if np.any(odd):
        big = v[odd] / np.max(np.abs(v[odd]), axis=-1)[..., None]
        unit[odd] = big / np.sqrt(np.sum(big * big, axis=-1))[..., None]
    return unit


def inverse(q: ArrayLike) -> FloatArray:
    """Multiplicative inverse conj(q) / |q|^2 (valid for non-unit quaternions too)."""
    q = _as_quat(q)
    n = _nonzero_norm(q, "q", "invert")
    with np.errstate(all="ignore"):
        squared = n * n
        # |q|^2 under- or overflows (|q| beyond ~1e-154 .. 1e154) though conj(q) / |q|^2 may
        # not: divide by |q| twice there (the same bits as ever for ordinary quaternions).
        odd = ~(np.isfinite(squared) & (squared >= np.finfo(np.float64).tiny))
        if not np.any(odd):
            return conjugate(q) / squared[..., None]
        inverse = np.where(
            odd[..., None], conjugate(q) / n[..., None] / n[..., None], conjugate(q) / squared[..., None]
        )
    if not np.all(np.isfinite(inverse)):
        raise InvalidArgumentError("q is so short that its inverse overflows float64", field="q")
    return inverse


# --------------------------------------------------------------------------- conversions


def from_axis_angle(axis: ArrayLike, angle: ArrayLike) -> FloatArray:
    """Build unit quaternions turning ``angle`` radians about ``axis`` (normalized internally)."""
    axis = _as_vectors(axis, "axis", 3)
    angle = _as_float(angle, "angle")
    _check_broadcast(("axis", axis.shape[:-1]), ("angle", angle.shape))
    length = _norm(axis)  # plain squares made a 1e-200 axis zero-length and a 1e200 one inf
    if np.any(length == 0.0):
        raise InvalidArgumentError("axis contains a zero-length vector; cannot normalize it", field="axis")
    half = 0.5 * angle
    vec = _unit(axis, length) * np.sin(half)[..., None]
    w = np.broadcast_to(np.cos(half), vec.shape[:-1])
    return np.concatenate([vec, w[..., None]], axis=-1)


def to_axis_angle(q: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Axis (..., 3) and angle (...) in [0, pi] of the shortest rotation q represents.

    q need not be unit; q and -q give the same result; the identity gives axis (1, 0, 0).
    """
    q = _as_quat(q)
    q = q / _nonzero_norm(q, "q", "compute an axis-angle")[..., None]
    q = np.where(q[..., 3:4] < 0.0, -q, q)
    vec = q[..., :3]
    vn = np.sqrt(np.sum(vec * vec, axis=-1))
    angle = 2.0 * np.arctan2(vn, q[..., 3])
    zero = vn == 0.0
    axis = np.where(
        zero[..., None],
        np.array([1.0, 0.0, 0.0]),
        vec / np.where(zero, 1.0, vn)[..., None],
    )
    return axis, angle


_AXIS_INDEX = {"x": 0, "y": 1, "z": 2}


def _validate_euler_order(order: object) -> str:
    """Return ``order`` if it is a valid 3-axis Euler sequence, else raise."""
    if not isinstance(order, str) or len(order) != 3:
        raise InvalidArgumentError(
            f"Euler order must be a 3-letter string like 'XYZ' or 'xyz', got {order!r}", field="order"
        )
    if not (set(order) <= set("xyz") or set(order) <= set("XYZ")):
        raise InvalidArgumentError(
            "Euler order must use only x/y/z, all uppercase (intrinsic) or all lowercase"
            f" (extrinsic), got {order!r}",
            field="order",
        )
    if order[0] == order[1] or order[1] == order[2]:
        raise InvalidArgumentError(
            f"Euler order must not repeat an axis consecutively, got {order!r}", field="order"
        )
    return order


def from_euler(angles: ArrayLike, order: str = "XYZ", degrees: bool = False) -> FloatArray:
    """Quaternion from Euler angles; angles[..., k] rotates about axis order[k].

    Uppercase order is intrinsic (q = q0 * q1 * q2, the BVH convention), lowercase extrinsic,
    as in scipy's Rotation.from_euler; Tait-Bryan and proper Euler orders are accepted.
    """
    flag(degrees, "degrees")
    order = _validate_euler_order(order)
    angles = _as_vectors(angles, "angles", 3)
    if degrees:
        angles = np.deg2rad(angles)
    half = 0.5 * angles
    sin_h, cos_h = np.sin(half), np.cos(half)
    # The elementary quaternions' product, compiled: the same bits as multiplying them with
    # ``multiply`` (tests/test_quaternion.py pins it), without three zero-filled arrays and
    # strided column arithmetic (10 ms of a BVH joint's 13 ms over 70 000 frames).
    axes = np.array([_AXIS_INDEX[letter] for letter in order.lower()], dtype=np.int64)
    rows = [np.ascontiguousarray(part.reshape(-1, 3)) for part in (sin_h, cos_h)]
    flat = euler_product(*rows, axes, order.isupper())
    return flat.reshape(*angles.shape[:-1], 4)


def to_matrix3(q: ArrayLike) -> FloatArray:
    """Rotation matrices (..., 3, 3), column-vector convention (v' = M @ v); q need not be unit."""
    q = _as_quat(q)
    n = _nonzero_norm(q, "q", "build a rotation matrix")
    with np.errstate(over="ignore", under="ignore"):
        squared = n * n
    # |q|^2 under- or overflows (|q| beyond ~1e-154 .. 1e154; s = 2 / |q|^2 then made 0 * inf):
    # those quaternions are normalized first (the same bits as ever for ordinary ones).
    odd = ~(np.isfinite(squared) & (squared >= np.finfo(np.float64).tiny))
    if np.any(odd):
        q = q.copy()
        q[odd] = normalize(q[odd])  # |q| itself may be inf ([1e308] * 4 gave the identity)
        squared = np.where(odd, 1.0, squared)
    s = 2.0 / squared
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    xx, yy, zz = x * x * s, y * y * s, z * z * s
    xy, xz, yz = x * y * s, x * z * s, y * z * s
    wx, wy, wz = w * x * s, w * y * s, w * z * s
    rows = [
        [1.0 - (yy + zz), xy - wz, xz + wy],
        [xy + wz, 1.0 - (xx + zz), yz - wx],
        [xz - wy, yz + wx, 1.0 - (xx + yy)],
    ]
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)


def to_matrix4(q: ArrayLike) -> FloatArray:
    """Homogeneous rotation matrices (..., 4, 4): to_matrix3(q) in the upper-left block."""
    m3 = to_matrix3(q)
    m4 = np.zeros((*m3.shape[:-2], 4, 4))
    m4[..., :3, :3] = m3
    m4[..., 3, 3] = 1.0
    return m4


def from_matrix3(m: ArrayLike) -> FloatArray:
    """Convert rotation matrices (..., 3, 3), column-vector convention, to unit quaternions.

    The result has w >= 0. Shepperd's method: each matrix takes the branch of its largest of
    (m00, m11, m22, trace), so it never divides by a small number; orthonormality is not
    checked (the result is normalized).
    """
    m = _as_float(m, "m")
    if m.ndim < 2 or m.shape[-2:] != (3, 3):
        raise InvalidArgumentError(f"m must have shape (..., 3, 3), got shape {m.shape}", field="m")
    m00, m01, m02 = m[..., 0, 0], m[..., 0, 1], m[..., 0, 2]
    m10, m11, m12 = m[..., 1, 0], m[..., 1, 1], m[..., 1, 2]
    m20, m21, m22 = m[..., 2, 0], m[..., 2, 1], m[..., 2, 2]
    with np.errstate(over="ignore", invalid="ignore"):  # entries near float64's limit: refused below
        trace = m00 + m11 + m22
        # Each candidate is 4 * c * q where c is the component that branch solves from the diagonal.
        candidates = np.stack(
            [
                np.stack([1.0 + m00 - m11 - m22, m01 + m10, m02 + m20, m21 - m12], axis=-1),
                np.stack([m01 + m10, 1.0 - m00 + m11 - m22, m12 + m21, m02 - m20], axis=-1),
                np.stack([m02 + m20, m12 + m21, 1.0 - m00 - m11 + m22, m10 - m01], axis=-1),
                np.stack([m21 - m12, m02 - m20, m10 - m01, 1.0 + trace], axis=-1),
            ],
            axis=-2,
        )
        branch = np.argmax(np.stack([m00, m11, m22, trace], axis=-1), axis=-1)
        q = np.take_along_axis(candidates, branch[..., None, None], axis=-2)[..., 0, :]
        n = np.sqrt(np.sum(q * q, axis=-1))
    if np.any(n == 0.0):
        raise InvalidArgumentError("m contains a matrix that is not a rotation (zero quaternion)", field="m")
    if not np.isfinite(n).all():  # entries of 1e154 or more: far from a rotation's, and q·q overflows
        raise InvalidArgumentError("m contains a matrix that is not a rotation (too large)", field="m")
    q = q / n[..., None]
    return np.where(q[..., 3:4] < 0.0, -q, q)


# --------------------------------------------------------------------------- exp / log


def log(q: ArrayLike) -> FloatArray:
    """Quaternion logarithm: (v/|v| * atan2(|v|, w), log|q|); for unit q, (axis * theta/2, 0).

    The scalar -|q| (no defined axis) maps to the x axis: (pi, 0, 0, log|q|).
    """
    q = _as_quat(q)
    n = _nonzero_norm(q, "q", "take its logarithm")
    vec = q[..., :3]
    w = q[..., 3]
    vn = _norm(vec)  # |v| from plain squares was 0 below ~1e-154 (no axis) and inf above ~1e154
    half_angle = np.arctan2(vn, w)
    zero = vn == 0.0
    # atan2 and |v| are both relatively accurate, so their ratio is too for any |v| > 0.
    scale = half_angle / np.where(zero, 1.0, vn)
    vec_log = np.where(zero[..., None], 0.0, vec * scale[..., None])
    negative_real = zero & (w < 0.0)
    vec_log = np.where(negative_real[..., None], np.array([np.pi, 0.0, 0.0]), vec_log)
    return np.concatenate([vec_log, np.log(n)[..., None]], axis=-1)


def exp(p: ArrayLike) -> FloatArray:
    """Quaternion exponential e^w (sin|v| v/|v|, cos|v|) of p = (v, w), accurate near |v| = 0."""
    p = _as_quat(p, "p")
    vec = p[..., :3]
    vn = _norm(vec)  # |v| past ~1e154 (power(q, 1e300)): its squares overflowed, giving NaN
    with np.errstate(all="ignore"):  # an overflow is refused below
        scale = np.exp(p[..., 3])
        out_vec = vec * (_sinc(vn) * scale)[..., None]
        out_w = np.cos(vn) * scale
    result = np.concatenate([out_vec, out_w[..., None]], axis=-1)
    if not np.all(np.isfinite(result)):
        raise InvalidArgumentError("p is so large that its exponential overflows float64", field="p")
    return result


def power(q: ArrayLike, s: ArrayLike) -> FloatArray:
    """q**s = exp(s * log(q)); for unit q with w >= 0, the rotation scaled to s times its angle.

    ``s`` broadcasts against q's leading dimensions; integer s gives the repeated product.
    """
    q = _as_quat(q)
    s = _as_float(s, "s")
    _check_broadcast(("q", q.shape[:-1]), ("s", s.shape))
    return exp(log(q) * s[..., None])


def rotate(q: ArrayLike, v: ArrayLike) -> FloatArray:
    """Rotate vectors (..., 3) by unit quaternions (..., 4): q v q^-1 (q is not renormalized)."""
    q = _as_quat(q)
    v = _as_vectors(v, "v", 3)
    _check_broadcast(("q", q.shape[:-1]), ("v", v.shape[:-1]))
    u = q[..., :3]
    w = q[..., 3:4]
    t = 2.0 * _cross(u, v)
    return v + w * t + _cross(u, t)


# --------------------------------------------------------------------------- interpolation


def _interp_inputs(
    q0: ArrayLike, q1: ArrayLike, t: ArrayLike, shortest: bool
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Normalize the keys, sign-align q1 when ``shortest``, and validate/broadcast t."""
    flag(shortest, "shortest")
    q0 = normalize(_as_quat(q0, "q0"))
    q1 = normalize(_as_quat(q1, "q1"))
    t = _as_float(t, "t")
    _check_broadcast(("q0", q0.shape[:-1]), ("q1", q1.shape[:-1]), ("t", t.shape))
    if shortest:
        q1 = np.where((np.sum(q0 * q1, axis=-1) < 0.0)[..., None], -q1, q1)
    return q0, q1, t


def slerp(q0: ArrayLike, q1: ArrayLike, t: ArrayLike, shortest: bool = True) -> FloatArray:
    """Spherical linear interpolation at constant angular velocity; t=0 gives q0, t=1 gives q1.

    With ``shortest`` q1 is negated where dot(q0, q1) < 0 (never the long way round);
    t (scalar or (...)) broadcasts against the quaternions' leading dimensions.
    """
    q0, q1, t = _interp_inputs(q0, q1, t, shortest)
    diff = np.sqrt(np.sum((q0 - q1) ** 2, axis=-1))
    summ = np.sqrt(np.sum((q0 + q1) ** 2, axis=-1))
    theta = 2.0 * np.arctan2(diff, summ)  # 4D angle between the keys, accurate when tiny
    # sin((1-t)theta)/sin(theta) written with sinc so it stays exact as theta -> 0.
    sinc_theta = _sinc(theta)
    antipodal = summ < _ANTIPODAL_BELOW
    sinc_theta = np.where(antipodal, 1.0, sinc_theta)
    a = (1.0 - t) * _sinc((1.0 - t) * theta) / sinc_theta
    b = t * _sinc(t * theta) / sinc_theta
    out = a[..., None] * q0 + b[..., None] * q1
    far = np.abs(t) > 2.0
    if np.any(far):
        # Far outside the keys a and b grow as t and cancel: (1 - t) + t lost the 1 past 2**53,
        # so equal keys gave 0/0 = NaN and nearly equal ones the wrong axis. There, turn q0
        # towards the unit quaternion perpendicular to it in the keys' plane instead.
        perp = q1 - np.cos(theta)[..., None] * q0
        length = np.sqrt(np.sum(perp * perp, axis=-1))[..., None]
        perp = np.divide(perp, length, out=np.zeros_like(perp), where=length > 0.0)
        turn = (t * theta)[..., None]
        out = np.where(far[..., None], np.cos(turn) * q0 + np.sin(turn) * perp, out)
    if np.any(antipodal):
        # q1 = -q0 (only possible with shortest=False): take the arc through a perpendicular key.
        x, y, z, w = q0[..., 0], q0[..., 1], q0[..., 2], q0[..., 3]
        perp = np.stack([-y, x, -w, z], axis=-1)
        angle = (t * np.pi)[..., None]
        arc = np.cos(angle) * q0 + np.sin(angle) * perp
        out = np.where(antipodal[..., None], arc, out)
    return out / np.sqrt(np.sum(out * out, axis=-1))[..., None]


def nlerp(q0: ArrayLike, q1: ArrayLike, t: ArrayLike, shortest: bool = True) -> FloatArray:
    """Lerp then normalize: cheap, not constant velocity, on the same great arc as slerp."""
    q0, q1, t = _interp_inputs(q0, q1, t, shortest)
    out = (1.0 - t)[..., None] * q0 + t[..., None] * q1
    n = np.sqrt(np.sum(out * out, axis=-1))
    if np.any(n == 0.0):
        raise InvalidArgumentError(
            "nlerp of antipodal keys passes through zero; use shortest=True", field="q1"
        )
    return out / n[..., None]


def squad(q0: ArrayLike, q1: ArrayLike, a0: ArrayLike, a1: ArrayLike, t: ArrayLike) -> FloatArray:
    """Shoemake's squad: slerp(slerp(q0, q1, t), slerp(a0, a1, t), 2t(1-t)), no sign flips.

    Requires hemisphere-aligned inputs (see align_hemisphere); a0, a1 from squad_control_point.
    ``|t|`` beyond ``SQUAD_T_LIMIT`` is refused (field ``t``).
    """
    t = _as_float(t, "t")
    if np.any(np.abs(t) > SQUAD_T_LIMIT):
        far = float(t.flat[np.argmax(np.abs(t))])
        raise InvalidArgumentError(
            f"squad: t must be within ±{SQUAD_T_LIMIT:g} (its weight 2t(1-t) grows as t²), got {far:g}",
            field="t",
        )
    outer = slerp(q0, q1, t, shortest=False)
    inner = slerp(a0, a1, t, shortest=False)
    return slerp(outer, inner, 2.0 * t * (1.0 - t), shortest=False)


def squad_control_point(q_prev: ArrayLike, q: ArrayLike, q_next: ArrayLike) -> FloatArray:
    """Squad inner control point q * exp(-(log(q^-1 q_next) + log(q^-1 q_prev)) / 4).

    Shoemake's formula for uniformly spaced keys; q_prev, q, q_next should be hemisphere-aligned.
    """
    q = _as_quat(q, "q")
    q_inv = inverse(q)
    tangent = log(multiply(q_inv, _as_quat(q_next, "q_next"))) + log(
        multiply(q_inv, _as_quat(q_prev, "q_prev"))
    )
    return multiply(q, exp(-0.25 * tangent))


# --------------------------------------------------------------------------- utilities


def angle_between(a: ArrayLike, b: ArrayLike) -> FloatArray:
    """Angle in [0, pi] of the rotation taking a to b (a^-1 b); q and -q count as the same.

    Computed as 4 * atan2(|a - b|, |a + b|) on the normalized keys, accurate for tiny angles.
    """
    a = normalize(_as_quat(a, "a"))
    b = normalize(_as_quat(b, "b"))
    _check_broadcast(("a", a.shape[:-1]), ("b", b.shape[:-1]))
    diff = np.sqrt(np.sum((a - b) ** 2, axis=-1))
    summ = np.sqrt(np.sum((a + b) ** 2, axis=-1))
    return 4.0 * np.arctan2(np.minimum(diff, summ), np.maximum(diff, summ))


def align_hemisphere(qs: ArrayLike, axis: int = 0) -> FloatArray:
    """Copy of a key sequence with signs flipped so consecutive keys along ``axis`` have dot >= 0.

    Flipping never changes the rotations; it stops slerp/squad between keys going the long way.
    """
    qs = _as_quat(qs, "qs")
    if qs.ndim < 2:
        raise InvalidArgumentError(
            f"qs must have shape (..., n, 4) with a sequence axis, got {qs.shape}", field="qs"
        )
    if not isinstance(axis, (int, np.integer)) or isinstance(axis, bool):
        raise InvalidArgumentError(f"axis must be an integer, got {axis!r}", field="axis")
    ax = int(axis) + qs.ndim if axis < 0 else int(axis)
    if not 0 <= ax < qs.ndim - 1:
        raise InvalidArgumentError(
            f"axis {axis} is out of range for qs of shape {qs.shape} (the last axis holds the components)",
            field="axis",
        )
    seq = np.moveaxis(qs, ax, 0)
    flips = _sum_last(seq[1:] * seq[:-1]) < 0.0
    if not flips.any():  # nothing to flip: times 1.0 everywhere is a copy, bit for bit
        return qs.copy(order="K")
    steps = np.where(flips, -1.0, 1.0)
    signs = np.concatenate([np.ones((1, *seq.shape[1:-1])), np.cumprod(steps, axis=0)], axis=0)
    return np.moveaxis(seq * signs[..., None], 0, ax)
