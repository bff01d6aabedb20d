"""Names and codes of tangent rules, extrapolation modes and rotation interpolations.

Codes are small integers so packed clips can store one per key or channel in numpy arrays;
the names are the spellings used by the clip file and the Python API.
"""

from __future__ import annotations

from enum import IntEnum

from player.errors import InvalidArgumentError


class _NamedCode(IntEnum):
    """An integer code with a lowercase name, parsed from user input with a clear error."""

    @classmethod
    def parse(cls, name: object, what: str | None = None, field: str | None = None) -> _NamedCode:
        """The member spelled ``name`` (a member passes through); raise naming the valid spellings
        (``InvalidArgumentError`` with ``field``)."""
        if isinstance(name, cls):
            return name
        if isinstance(name, str):
            for member in cls:
                if member.label == name:
                    return member
        valid = ", ".join(member.label for member in cls)
        raise InvalidArgumentError(
            f"unknown {what or cls.__name__} {name!r} (expected one of: {valid})", field=field
        )

    @property
    def label(self) -> str:
        """The name used in files and the API (``cycle_offset``, ``step_next`` ...)."""
        return self.name.lower()


class TangentRule(_NamedCode):
    """Tangent rule: how a key's in or out tangent is derived (seed: "Tangentes")."""

    CONSTANT = 0
    LINEAR = 1
    SMOOTH = 2
    FIXED = 3
    CLAMPED = 4
    STEP = 5
    STEP_NEXT = 6


#: Rules that only make sense on the out side of a key (they define the whole following span).
OUT_ONLY_RULES = frozenset({TangentRule.STEP, TangentRule.STEP_NEXT})


class Extrapolation(_NamedCode):
    """Extrapolation mode: how a channel continues before its first and after its last key."""

    CONSTANT = 0
    LINEAR = 1
    CYCLE = 2
    CYCLE_OFFSET = 3
    BOUNCE = 4


class RotationInterpolation(_NamedCode):
    """Rotation interpolation: how a rotation channel moves between unit-quaternion keys."""

    STEP = 0
    SLERP = 1
    SQUAD = 2
    CUBIC = 3


def parse_rule(name: object, side: str) -> TangentRule:
    """Parse a tangent rule for ``side`` ("in" or "out"); step rules are refused on the in side."""
    rule = TangentRule.parse(name, f"{side} tangent rule", side)
    if side == "in" and rule in OUT_ONLY_RULES:
        raise InvalidArgumentError(
            f"tangent rule {rule.label!r} is only valid on the out side of a key", field="in"
        )
    return rule
