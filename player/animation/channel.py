"""A keyframe channel: keys with tangent rules, cubic Hermite spans and extrapolation modes.

Keys live as structure-of-arrays (times, values, tangents, rules); the resolved tangents and
each span's coefficients and 1/(t1-t0) are recomputed whenever keys change, so evaluation is
the seed's ``Channel::Evaluate``: find the span, ``u = (t - t0) * inv_dt``, Horner.
"""

from __future__ import annotations

from functools import cached_property

import numpy as np

from player.animation.curve_data import CurveData
from player.animation.keyed import KeyedChannel, read_only
from player.animation.packed_curves import PackedCurves
from player.animation.rules import Extrapolation, TangentRule, parse_rule
from player.animation.tangents import resolve_tangents, span_coefficients
from player.animation.validation import (
    as_float_array,
    as_key_times,
    as_key_values,
    per_key_codes,
    per_key_rows,
)
from player.errors import InvalidArgumentError

RuleSpec = str | TangentRule | list[str] | tuple[str, ...] | None


def side_rules(
    rules: RuleSpec, tangents: object, count: int, dimension: int, side: str
) -> tuple[np.ndarray, np.ndarray]:
    """Rule codes (K,) and given tangents (K, D) for one side of the keys.

    No rule means ``fixed`` where tangents are given and ``smooth`` otherwise. Given tangents
    are kept per key (NaN where none was given) and used where the rule is ``fixed``; a
    ``fixed`` key without a finite tangent is an error.
    """
    field = f"tangent_{side}"
    if rules is None:
        rules = "fixed" if tangents is not None else "smooth"
    codes = per_key_codes(rules, count, lambda name: parse_rule(name, side), side)
    if tangents is None:
        given = np.full((count, dimension), np.nan)
    else:
        given = as_key_values(tangents, count, field, dimension, allow_nan=True)
    check_fixed_tangents(codes, given, side)
    return codes, given


def check_fixed_tangents(codes: np.ndarray, given: np.ndarray, side: str) -> None:
    """Every key whose rule is ``fixed`` must have a tangent (no NaN "not given" entries)."""
    missing = (codes == TangentRule.FIXED) & np.isnan(given).any(axis=1)
    if missing.any():
        key = int(np.argmax(missing))
        raise InvalidArgumentError(
            f"key {key} has the fixed {side} rule but no tangent_{side}", field=f"tangent_{side}", key=key
        )


class Channel(KeyedChannel):
    """Scalar or vector keyframe channel (rules and extrapolation apply per component).

    ``values`` of shape (K,) make a scalar channel (evaluation returns ``t``'s shape); (K, D)
    a vector channel (``t.shape + (D,)``). Default rules are ``smooth`` on both sides; giving
    ``tangent_in``/``tangent_out`` without a rule makes that side ``fixed``. Default
    extrapolation is ``constant`` before and after.
    """

    _per_key = ("_times", "_values", "_rule_in", "_rule_out", "_given_in", "_given_out")
    _derived = ("_tangent_in", "_tangent_out", "_coefficients", "_inv_dt")

    def __init__(
        self,
        times: object,
        values: object,
        *,
        rule_in: RuleSpec = None,
        rule_out: RuleSpec = None,
        tangent_in: object = None,
        tangent_out: object = None,
        pre: str | Extrapolation = "constant",
        post: str | Extrapolation = "constant",
    ) -> None:
        self._times = as_key_times(times)
        given = as_float_array(values, "value")  # np.ndim alone fails inside numpy on ragged lists
        self._scalar = given.ndim == 1
        self._values = per_key_rows(given, len(self._times), "value")
        count, dimension = self._values.shape
        self._rule_in, self._given_in = side_rules(rule_in, tangent_in, count, dimension, "in")
        self._rule_out, self._given_out = side_rules(rule_out, tangent_out, count, dimension, "out")
        self._init_modes(pre, post)
        self._rebuild()

    def _derive(self) -> None:
        """Resolve the tangents by rule, then each span's coefficients and 1/(t1-t0)."""
        self._tangent_in, self._tangent_out = resolve_tangents(
            self._times, self._values, self._rule_in, self._rule_out, self._given_in, self._given_out
        )
        if self.key_count >= 2:
            self._coefficients, self._inv_dt = span_coefficients(
                self._times, self._values, self._tangent_in, self._tangent_out, self._rule_out
            )
        else:
            self._coefficients, self._inv_dt = np.zeros((0, 4, self.dimension)), np.zeros(0)

    # -- read access ----------------------------------------------------------------------
    @property
    def dimension(self) -> int:
        """Components per value (1 for a scalar channel)."""
        return self._values.shape[1]

    @property
    def is_scalar(self) -> bool:
        """True when values are plain numbers rather than vectors."""
        return self._scalar

    def _shaped(self, per_key: np.ndarray) -> np.ndarray:
        """A read-only view of a (K, D) array, (K,) for scalar channels."""
        return read_only(per_key[:, 0] if self._scalar else per_key)

    @property
    def values(self) -> np.ndarray:
        """Key values, (K,) or (K, D)."""
        return self._shaped(self._values)

    @property
    def tangent_in(self) -> np.ndarray:
        """In tangents in effect (as the rules resolve them), value per second."""
        return self._shaped(self._tangent_in)

    @property
    def tangent_out(self) -> np.ndarray:
        """Out tangents in effect; 0 after ``step``/``step_next`` keys."""
        return self._shaped(self._tangent_out)

    @property
    def rule_in(self) -> tuple[str, ...]:
        """In-tangent rule name of each key."""
        return tuple(TangentRule(code).label for code in self._rule_in)

    @property
    def rule_out(self) -> tuple[str, ...]:
        """Out-tangent rule name of each key."""
        return tuple(TangentRule(code).label for code in self._rule_out)

    @property
    def coefficients(self) -> np.ndarray:
        """Per-span cubic coefficients (K-1, 4, D) in the order [A, B, C, D]."""
        return read_only(self._coefficients)

    @property
    def inv_dt(self) -> np.ndarray:
        """Per-span 1/(t1 - t0), precomputed as the seed suggests."""
        return read_only(self._inv_dt)

    @cached_property
    def data(self) -> CurveData:
        """Immutable evaluation data of the current keys (rebuilt after edits)."""
        single = self.key_count == 1
        zero = np.zeros(self.dimension)
        arrays = [
            self._times,
            self._values,
            self._coefficients,
            self._inv_dt,
            zero if single else self._tangent_in[0],
            zero if single else self._tangent_out[-1],
        ]
        frozen = [np.array(array, dtype=np.float64) for array in arrays]
        for array in frozen:
            array.setflags(write=False)
        times, values, coefficients, inv_dt, slope_pre, slope_post = frozen
        return CurveData(
            times, values, coefficients, inv_dt, int(self._pre), int(self._post), slope_pre, slope_post
        )

    def _packed(self) -> PackedCurves:
        return PackedCurves([self.data], self.dimension)

    # -- evaluation -----------------------------------------------------------------------
    def _value_shape(self) -> tuple[int, ...]:
        return () if self._scalar else (self.dimension,)

    def evaluate(self, t: object) -> np.ndarray:
        """Value at time(s) ``t``: extrapolated outside the keys, exact on keys, cubic between."""
        return self._evaluate_with(self._pack.evaluate, t, self._value_shape())

    def evaluate_derivative(self, t: object) -> np.ndarray:
        """First derivative (value per second) at time(s) ``t``."""
        return self._evaluate_with(self._pack.evaluate_derivative, t, self._value_shape())

    # -- editing --------------------------------------------------------------------------
    def _key_value(self, value: object, field: str = "value") -> np.ndarray:
        """One key's value (or tangent) as a (D,) array of this channel's dimension."""
        array = as_float_array(value, field)
        if array.size != self.dimension or array.ndim > 1:
            raise InvalidArgumentError(
                f"{field} must have {self.dimension} component(s), got shape {array.shape}", field=field
            )
        return array.reshape(self.dimension)

    def insert_key(
        self,
        time: float,
        value: object,
        *,
        rule_in: str | None = None,
        rule_out: str | None = None,
        tangent_in: object = None,
        tangent_out: object = None,
    ) -> int:
        """Insert a key in time order and return its index; a key already at ``time`` is an error.

        Rules default as in the constructor: ``fixed`` where a tangent is given, else ``smooth``.
        """
        row = {"_values": self._key_value(value)}
        for rule, tangent, side in ((rule_in, tangent_in, "in"), (rule_out, tangent_out, "out")):
            given = None if tangent is None else [self._key_value(tangent, f"tangent_{side}")]
            codes, tangents = side_rules(rule, given, 1, self.dimension, side)
            row[f"_rule_{side}"], row[f"_given_{side}"] = codes[0], tangents[0]
        return self._insert_row(time, row)

    def set_value(self, index: int, value: object) -> None:
        """Change key ``index``'s value."""
        self._set_entry("_values", self._check_index(index), self._key_value(value))
        self._rebuild()

    def set_rules(self, index: int, *, rule_in: str | None = None, rule_out: str | None = None) -> None:
        """Change key ``index``'s tangent rules (``fixed`` uses the tangent last given)."""
        index = self._check_index(index)
        changes = {
            side: parse_rule(rule, side)
            for rule, side in ((rule_in, "in"), (rule_out, "out"))
            if rule is not None
        }
        for side, code in changes.items():
            codes = getattr(self, f"_rule_{side}").copy()
            codes[index] = code
            check_fixed_tangents(codes, getattr(self, f"_given_{side}"), side)
        for side, code in changes.items():
            self._set_entry(f"_rule_{side}", index, code)
        self._rebuild()

    def set_tangents(self, index: int, *, tangent_in: object = None, tangent_out: object = None) -> None:
        """Give key ``index`` explicit tangents; each side given becomes ``fixed``."""
        index = self._check_index(index)
        for tangent, side in ((tangent_in, "in"), (tangent_out, "out")):
            if tangent is not None:
                self._set_entry(f"_given_{side}", index, self._key_value(tangent, f"tangent_{side}"))
                self._set_entry(f"_rule_{side}", index, TangentRule.FIXED)
        self._rebuild()

    def given_tangents(self) -> tuple[np.ndarray, np.ndarray]:
        """The tangents given per side (K, D), NaN where none was given; used by ``fixed`` keys."""
        return self._given_in.copy(), self._given_out.copy()

    # -- comparison -----------------------------------------------------------------------
    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Channel):
            return NotImplemented
        if self._scalar != other._scalar or not self._same_keys(other, exclude=("_given_in", "_given_out")):
            return False
        return all(
            np.array_equal(self._effective_given(side), other._effective_given(side))
            for side in ("in", "out")
        )

    def _effective_given(self, side: str) -> np.ndarray:
        """Given tangents where the rule is ``fixed`` (zero elsewhere): what shapes the curve."""
        fixed = getattr(self, f"_rule_{side}") == TangentRule.FIXED
        return np.where(fixed[:, None], getattr(self, f"_given_{side}"), 0.0)

    def __repr__(self) -> str:
        kind = "scalar" if self._scalar else f"{self.dimension}-vector"
        return (
            f"Channel({self.key_count} keys, {kind}, t=[{self.start:g}, {self.end:g}], "
            f"pre={self.pre}, post={self.post})"
        )
