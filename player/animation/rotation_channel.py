"""A rotation channel: unit-quaternion keys with step, slerp, squad or cubic interpolation.

For ``step``/``slerp``/``squad`` keys are normalized and sign-aligned (q and -q are the same
rotation) so every span turns the short way. Squad's inner control points are weighted by the
key spacing, so the curve is C1 in time even with uneven keys. ``cubic`` is glTF's CUBICSPLINE:
component-wise Hermite on the keys as given and explicit 4-vector tangents (scaled by the span
duration), then normalized, as the glTF spec evaluates it (normalizing the keys first moved the
curve by up to 0.8° for keys as far off unit length as glTF allows).
"""

from __future__ import annotations

from functools import cached_property

import numpy as np

from player.animation.keyed import KeyedChannel, WordedRefusal, read_only, too_close
from player.animation.packed_rotations import PackedRotations
from player.animation.rotation_data import RotationData
from player.animation.rules import Extrapolation, RotationInterpolation, TangentRule
from player.animation.tangents import span_coefficients
from player.animation.validation import as_float_array, as_key_times, as_key_values
from player.errors import InvalidArgumentError
from player.maths import quaternion as quat

#: Keys whose length is within this of 1 are kept as they are, so normalizing is idempotent.
UNIT_EPSILON = 1e-14
#: How far a rotation key's length may stray from 1 (the glTF validator's tolerance, which
#: signed 8-bit quantization needs): the files refuse keys further off, and so do ``cubic``
#: channels, whose spline runs over the keys as given.
UNIT_LENGTH_TOLERANCE = 0.00769
#: Largest cubic coefficient (x, y, z or w per second powers) a span may have: its value's
#: squared length stays finite (4 terms of up to 4 x 1e150 squared).
CUBIC_LIMIT = 1e150


def unit_keys(values: np.ndarray, field: str = "value") -> np.ndarray:
    """Key quaternions (K, 4) scaled to unit length; a zero-length key is an error naming its index.

    Keys already unit to within ``UNIT_EPSILON`` are left bit-for-bit unchanged, so loading a
    saved clip gives back exactly the keys that were saved.
    """
    lengths = quat.norm(values)
    if np.any(lengths == 0.0):
        key = int(np.argmax(lengths == 0.0))
        raise InvalidArgumentError(f"key {key} has a zero-length quaternion", field=field, key=key)
    off = np.abs(lengths - 1.0) > UNIT_EPSILON
    # Times 1.0 (every key unit already, as from_euler's nearly always are) is a copy, bit for bit.
    unit = values * np.where(off, 1.0 / lengths, 1.0)[:, None] if off.any() else values.copy()
    extreme = (lengths > 1e150) | (lengths < 1e-150)  # 1 / length or the product would not hold
    if np.any(extreme):
        unit[extreme] = quat.normalize(values[extreme])
    return unit


def span_logs(keys: np.ndarray) -> np.ndarray:
    """Per span k, log(q_k⁻¹ q_{k+1}): the body-frame half-angle turn of the span (pure quat)."""
    return quat.log(quat.multiply(quat.conjugate(keys[:-1]), keys[1:]))


def squad_inner_points(times: np.ndarray, keys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Squad control points after each key (a_k) and before each next key (b_{k+1}), per span.

    The turn rate at key i is the time-weighted Catmull-Rom of the neighbouring span logs,
    W_i = (L_{i-1} + L_i) / (t_{i+1} - t_{i-1}) (one-sided at the ends); choosing
    a_k = q_k exp((dt_k W_k - L_k)/2) and b_{k+1} = q_{k+1} exp((L_k - dt_k W_{k+1})/2) makes
    both spans meeting at a key leave it with velocity q_i W_i. With even spacing this is
    Shoemake's q_i exp(-(log(q_i⁻¹q_{i+1}) + log(q_i⁻¹q_{i-1}))/4).
    """
    logs = span_logs(keys)
    durations = np.diff(times)[:, None]
    rates = np.concatenate([logs[:1] / durations[:1], logs / durations], axis=0)
    rates[-1] = logs[-1] / durations[-1]
    if len(keys) >= 3:
        rates[1:-1] = (logs[:-1] + logs[1:]) / (durations[:-1] + durations[1:])
    inner_a = quat.multiply(keys[:-1], quat.exp((durations * rates[:-1] - logs) / 2.0))
    inner_b = quat.multiply(keys[1:], quat.exp((logs - durations * rates[1:]) / 2.0))
    return inner_a, inner_b


def _angular_velocity(velocity: object, field: str) -> np.ndarray | None:
    """A given end angular velocity: 3 finite numbers (radians per second), or ``None``."""
    if velocity is None:
        return None
    array = as_float_array(velocity, field)
    if array.shape != (3,):
        raise InvalidArgumentError(
            f"{field} must be an angular velocity of 3 numbers (x, y, z, radians per second), "
            f"got shape {array.shape}",
            field=field,
        )
    return array.copy()


def _same_velocity(a: np.ndarray | None, b: np.ndarray | None) -> bool:
    """Both end velocities not given, or both given and equal."""
    return a is b or (a is not None and b is not None and np.array_equal(a, b))


class RotationChannel(KeyedChannel):
    """Orientation keyframe channel; evaluation always returns unit quaternions (x, y, z, w).

    Extrapolation modes are those of ``Channel``: ``cycle_offset`` composes the per-cycle
    delta q_last · q_first⁻¹ on the left, ``linear`` keeps turning at the end span's angular
    velocity (0 for ``step``; for ``cubic``, as for a vector ``Channel``, the one of the tangent
    no span uses: the first key's in tangent, the last key's out tangent), or at
    ``velocity_pre``/``velocity_post`` where they are given:
    angular velocities (x, y, z, radians per second) in the end key's frame, so that
    ``q(t) = q_end · exp(ω (t - t_end) / 2)``. Baked and fitted channels carry their source's
    there, as vector channels carry its end tangents. A one-key channel holds its key in every
    mode, given velocities included (as a one-key ``Channel`` is constant).
    """

    _per_key = ("_times", "_values", "_tangent_in", "_tangent_out")

    def __init__(
        self,
        times: object,
        values: object,
        *,
        interpolation: str | RotationInterpolation = "slerp",
        tangent_in: object = None,
        tangent_out: object = None,
        pre: str | Extrapolation = "constant",
        post: str | Extrapolation = "constant",
        velocity_pre: object = None,
        velocity_post: object = None,
    ) -> None:
        self._velocity_pre = _angular_velocity(velocity_pre, "velocity_pre")
        self._velocity_post = _angular_velocity(velocity_post, "velocity_post")
        self._times = as_key_times(times)
        count = len(self._times)
        self._interpolation = RotationInterpolation.parse(
            interpolation, "rotation interpolation", "interpolation"
        )
        cubic = self._interpolation == RotationInterpolation.CUBIC
        self._values = self._stored(as_key_values(values, count, "value", 4))
        tangents = []
        for tangent, side in ((tangent_in, "tangent_in"), (tangent_out, "tangent_out")):
            if cubic and tangent is None:
                raise InvalidArgumentError(f"cubic interpolation needs {side} (K, 4)", field=side)
            if not cubic and tangent is not None:
                raise InvalidArgumentError(
                    f"{side} is only used by cubic interpolation, not {self._interpolation.label}",
                    field=side,
                )
            tangents.append(
                np.zeros((count, 4)) if tangent is None else as_key_values(tangent, count, side, 4)
            )
        self._tangent_in, self._tangent_out = tangents
        self._init_modes(pre, post)
        self._rebuild()

    def _derive(self) -> None:
        """Sign-align the keys (except for cubic) so every span turns the short way, and refuse
        keys whose arithmetic overflows: times so close that ``1/dt`` does (1e-310 apart), or
        cubic tangents so large that the span coefficients do. The rest of the evaluation data
        is built when first used (``data``), so editing a long channel stays cheap."""
        cubic = self._interpolation == RotationInterpolation.CUBIC
        self._unit = unit_keys(self._values) if cubic else quat.align_hemisphere(self._values)
        # Keys too close for the angular velocities are refused on the edit, not when the data
        # is first built.
        finite = not too_close(self._times).any()
        if finite and cubic and self.key_count >= 2:
            fixed = np.full(self.key_count, TangentRule.FIXED, dtype=np.int8)
            coefficients, _ = span_coefficients(
                self._times, self._values, self._tangent_in, self._tangent_out, fixed
            )
            finite = bool(np.all(np.isfinite(coefficients)))
            # The spline is normalized: its squared length must not overflow either (tangents of
            # 1e200 evaluated to zero quaternions). The keys are unit, so the tangents are at fault.
            large = np.abs(coefficients).max(axis=(1, 2)) > CUBIC_LIMIT if finite else ()
            if np.any(large):
                span = int(np.argmax(large))
                scale = np.abs(self._tangent_out[span]).max() >= np.abs(self._tangent_in[span + 1]).max()
                side, key = ("tangent_out", span) if scale else ("tangent_in", span + 1)
                raise WordedRefusal(
                    f"key {key}: {side} is too large (the cubic reaches beyond {CUBIC_LIMIT:g}, "
                    "where its length cannot be normalized)",
                    field=side,
                    key=key,
                )
        if not finite:
            raise InvalidArgumentError("non-finite rotation evaluation data")  # _rebuild words it

    # -- read access ----------------------------------------------------------------------
    @property
    def interpolation(self) -> str:
        """``step``, ``slerp``, ``squad`` or ``cubic``."""
        return self._interpolation.label

    @property
    def values(self) -> np.ndarray:
        """Key quaternions (K, 4): unit length (keys given with another length are normalized),
        except for ``cubic``, whose spline runs over the keys as given."""
        return read_only(self._values)

    @property
    def aligned_values(self) -> np.ndarray:
        """Unit key quaternions as evaluated at the keys: sign-aligned so consecutive dots are
        >= 0 (not for cubic)."""
        return read_only(self._unit)

    @property
    def tangent_in(self) -> np.ndarray:
        """Cubic in tangents (K, 4), per second (zeros for other interpolations)."""
        return read_only(self._tangent_in)

    @property
    def tangent_out(self) -> np.ndarray:
        """Cubic out tangents (K, 4), per second (zeros for other interpolations)."""
        return read_only(self._tangent_out)

    @property
    def velocity_pre(self) -> np.ndarray | None:
        """The angular velocity (3,) ``linear`` extrapolation turns at before the first key, in
        radians per second in that key's frame; ``None``: the first span's, or the first key's in
        tangent's for ``cubic`` (``end_velocities``)."""
        return None if self._velocity_pre is None else read_only(self._velocity_pre)

    @velocity_pre.setter
    def velocity_pre(self, velocity: object) -> None:
        self._velocity_pre = _angular_velocity(velocity, "velocity_pre")
        self._rebuild()

    @property
    def velocity_post(self) -> np.ndarray | None:
        """As ``velocity_pre``, after the last key (``None``: the last span's, or the last key's out
        tangent's for ``cubic``)."""
        return None if self._velocity_post is None else read_only(self._velocity_post)

    @velocity_post.setter
    def velocity_post(self, velocity: object) -> None:
        self._velocity_post = _angular_velocity(velocity, "velocity_post")
        self._rebuild()

    @property
    def end_velocities(self) -> tuple[np.ndarray, np.ndarray]:
        """The angular velocities (3,) that ``linear`` extrapolation turns at before the first
        and after the last key (given, or from the end spans; for ``cubic`` from the first key's
        in tangent and the last key's out tangent), radians per second in the end keys' frames."""
        data = self.data
        return 2.0 * data.velocity_pre[:3], 2.0 * data.velocity_post[:3]

    @cached_property
    def data(self) -> RotationData:
        """Immutable evaluation data of the current keys (built on first use after each edit)."""
        data = self._evaluation_data()
        arrays = [value for value in vars(data).values() if isinstance(value, np.ndarray)]
        if not all(np.all(np.isfinite(array)) for array in arrays):  # past the checks of _derive
            raise InvalidArgumentError(
                "key values or times too large: the rotation arithmetic overflows", field="value"
            )
        return data

    def _evaluation_data(self) -> RotationData:
        """``data`` of the current keys, modes and interpolation."""
        keys, times, count = self._unit, self._times, self.key_count
        kind = self._interpolation
        spans = max(count - 1, 0)
        inner_a = inner_b = np.zeros((spans, 4))
        cubic = np.zeros((spans, 4, 4))
        inv_dt = 1.0 / np.diff(times)
        velocity_pre = velocity_post = np.zeros(4)
        if count >= 2 and kind == RotationInterpolation.CUBIC:
            fixed = np.full(count, TangentRule.FIXED, dtype=np.int8)
            cubic, inv_dt = span_coefficients(times, self._values, self._tangent_in, self._tangent_out, fixed)
            # As for vector channels (and Maya's and Blender's curves), linear extrapolation
            # follows the tangents no span uses, the first key's in tangent and the last key's
            # out tangent, as angular velocities of the normalized curve (q̂⁻¹ q' / |q| at a
            # key q of any length); a smooth key's two tangents agree.
            lengths = quat.norm(self._values[[0, -1]])
            velocity_pre = quat.multiply(quat.conjugate(keys[0]), self._tangent_in[0]) / lengths[0]
            velocity_post = quat.multiply(quat.conjugate(keys[-1]), self._tangent_out[-1]) / lengths[1]
            velocity_pre[3] = velocity_post[3] = 0.0
        elif count >= 2:
            if kind == RotationInterpolation.SQUAD:
                inner_a, inner_b = squad_inner_points(times, keys)
            if kind != RotationInterpolation.STEP:
                logs = span_logs(keys)
                velocity_pre, velocity_post = logs[0] * inv_dt[0], logs[-1] * inv_dt[-1]
        if self._velocity_pre is not None:  # given: ω / 2 as a pure quaternion
            velocity_pre = np.append(self._velocity_pre / 2.0, 0.0)
        if self._velocity_post is not None:
            velocity_post = np.append(self._velocity_post / 2.0, 0.0)
        delta = quat.multiply(keys[-1], quat.conjugate(keys[0]))
        return RotationData(
            times.copy(),
            keys.copy(),
            int(kind),
            inner_a,
            inner_b,
            cubic,
            inv_dt,
            int(self._pre),
            int(self._post),
            velocity_pre,
            velocity_post,
            delta,
        )

    def _packed(self) -> PackedRotations:
        return PackedRotations([self.data])

    def evaluate(self, t: object) -> np.ndarray:
        """Unit quaternion(s) at time(s) ``t``, shape ``t.shape + (4,)``; exact on keys (the
        sign-aligned key, ``aligned_values``: the same rotation, possibly negated)."""
        return self._evaluate_with(self._pack.evaluate, t, (4,))

    # -- editing --------------------------------------------------------------------------
    def _stored(self, values: np.ndarray) -> np.ndarray:
        """Keys (K, 4) as kept: normalized, or for ``cubic`` as given, within
        ``UNIT_LENGTH_TOLERANCE`` of unit length (``unit_keys`` refuses a zero-length key)."""
        unit = unit_keys(values)
        if self._interpolation != RotationInterpolation.CUBIC:
            return unit
        off = np.abs(quat.norm(values) - 1.0) > UNIT_LENGTH_TOLERANCE
        if off.any():
            key = int(np.argmax(off))
            raise InvalidArgumentError(
                f"key {key}: a cubic rotation key must be a unit quaternion (within "
                f"{UNIT_LENGTH_TOLERANCE}: the spline runs over the keys as given), length is "
                f"{float(quat.norm(values[key])):.6g}",
                field="value",
                key=key,
            )
        return values.copy()

    def _quaternion(self, value: object, field: str) -> np.ndarray:
        """One 4-component entry, finite."""
        array = as_float_array(value, field)
        if array.shape != (4,):
            raise InvalidArgumentError(
                f"{field} must be 4 numbers (x, y, z, w), got shape {array.shape}", field=field
            )
        return array

    def insert_key(
        self, time: float, value: object, *, tangent_in: object = None, tangent_out: object = None
    ) -> int:
        """Insert a key in time order and return its index (cubic channels need both tangents)."""
        row = {"_values": self._stored(self._quaternion(value, "value")[None])[0]}
        for tangent, side in ((tangent_in, "tangent_in"), (tangent_out, "tangent_out")):
            if (tangent is None) == (self.interpolation == "cubic"):
                raise InvalidArgumentError(f"{side} must be given exactly for cubic channels", field=side)
            row[f"_{side}"] = np.zeros(4) if tangent is None else self._quaternion(tangent, side)
        return self._insert_row(time, row)

    def set_value(self, index: int, value: object) -> None:
        """Change key ``index``'s quaternion."""
        value = self._stored(self._quaternion(value, "value")[None])[0]
        self._set_entry("_values", self._check_index(index), value)
        self._rebuild()

    # -- comparison -----------------------------------------------------------------------
    def __eq__(self, other: object) -> bool:
        if not isinstance(other, RotationChannel):
            return NotImplemented
        return (
            self._interpolation == other._interpolation
            and self._same_keys(other)
            and _same_velocity(self._velocity_pre, other._velocity_pre)
            and _same_velocity(self._velocity_post, other._velocity_post)
        )

    def __repr__(self) -> str:
        return (
            f"RotationChannel({self.key_count} keys, {self.interpolation}, "
            f"t=[{self.start:g}, {self.end:g}], pre={self.pre}, post={self.post})"
        )
