"""The ``player.clip`` JSON clip format: strict loading with located errors, and saving.

Every problem is a ``ClipFormatError`` naming the file, the channel (index and target.path),
the key index and the field. Nothing is fixed up silently. See README "Clip files".
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from player.animation.channel import Channel
from player.animation.clip import ROTATION, VECTOR3_PATHS, Clip, Track
from player.animation.rotation_channel import UNIT_LENGTH_TOLERANCE, RotationChannel
from player.animation.rules import Extrapolation, RotationInterpolation
from player.atomic_write import output_path, write_atomically
from player.errors import ClipFormatError, InvalidArgumentError
from player.loaders.text_file import JsonConstant, name_without, read_json, shown_literal
from player.maths.numbers import flag

FORMAT = "player.clip"
VERSION = 1
CLIP_FIELDS = {"format", "version", "name", "start", "channels"}
CHANNEL_FIELDS = {"target", "path", "pre", "post", "interpolation", "velocity_pre", "velocity_post", "keys"}
#: A rotation channel's end angular velocities (for ``linear`` extrapolation).
VELOCITY_FIELDS = ("velocity_pre", "velocity_post")
KEY_FIELDS = {"time", "value", "in", "out", "tangent_in", "tangent_out"}
ROTATION_KEY_FIELDS = {"time", "value", "tangent_in", "tangent_out"}


class _Reader:
    """Walks one parsed clip document, raising errors located at the current field."""

    def __init__(self, path: str) -> None:
        self.path = path

    def fail(self, where: str, reason: str) -> ClipFormatError:
        return ClipFormatError(self.path, where, reason)

    def constant(self, value: Any, where: str) -> None:
        """Refuse a NaN/Infinity literal (which the JSON parser left for us to place) at ``where``."""
        if isinstance(value, JsonConstant):
            raise self.fail(where, value.reason)

    def fields(self, obj: Any, allowed: set[str], required: tuple[str, ...], where: str) -> dict[str, Any]:
        """``obj`` as a JSON object given each field once, with only ``allowed`` fields and all
        ``required`` ones."""
        self.constant(obj, where)
        if not isinstance(obj, dict):
            raise self.fail(where, f"expected an object, got {_kind(obj)}")
        repeated = getattr(obj, "repeated", ())  # a JsonObject's fields given more than once
        if repeated:
            raise self.fail(_join(where, repeated[0]), f"field {repeated[0]!r} appears twice in one object")
        unknown = sorted(set(obj) - allowed)
        if unknown:
            raise self.fail(
                _join(where, unknown[0]), f"unknown field (allowed: {', '.join(sorted(allowed))})"
            )
        for name in required:
            if name not in obj:
                raise self.fail(_join(where, name), "missing required field")
        return obj

    def string(self, obj: dict[str, Any], name: str, where: str) -> str:
        value = obj[name]
        self.constant(value, _join(where, name))
        if not isinstance(value, str):
            raise self.fail(_join(where, name), f"expected a string, got {_kind(value)}")
        return value

    def number(self, value: Any, where: str) -> float:
        """A finite JSON number (booleans are not numbers)."""
        self.constant(value, where)
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.fail(where, f"expected a number, got {_kind(value)}")
        try:
            number = float(value)
        except OverflowError:
            number = math.inf
        if not math.isfinite(number):
            raise self.fail(where, f"number {shown_literal(repr(value))} is not finite")
        return number

    def vector(self, value: Any, size: int | None, where: str) -> list[float] | float:
        """A number (``size`` None means either) or a list of ``size`` numbers."""
        self.constant(value, where)
        if isinstance(value, list):
            if size == 0:  # a scalar channel: its first key gave a number
                raise self.fail(where, "expected a number, as the first key's value, got a list")
            if size is not None and len(value) != size:
                raise self.fail(where, f"expected {size} numbers, got {len(value)}")
            if not value:
                raise self.fail(where, "expected at least one number, got an empty list")
            return [self.number(item, f"{where}[{i}]") for i, item in enumerate(value)]
        if size is not None and size != 0:
            raise self.fail(where, f"expected a list of {size} numbers, got {_kind(value)}")
        return self.number(value, where)


def _kind(value: Any) -> str:
    """JSON type name of a parsed value, for error messages."""
    if isinstance(value, bool):
        return "a boolean"
    if value is None:
        return "null"
    if isinstance(value, JsonConstant):
        return repr(value)
    for kind, name in ((dict, "an object"), (list, "a list"), (str, "a string")):
        if isinstance(value, kind):
            return name
    return "a number"


def _join(where: str, name: str) -> str:
    return f"{where}.{name}" if where else name


def _value_shape(path: str, first: Any) -> int | None:
    """Components a channel's values must have: 3 (TRS vectors), 4 (rotation), or the first key's."""
    if path in VECTOR3_PATHS:
        return 3
    if path == ROTATION:
        return 4
    if isinstance(first, list):
        return len(first) or None  # [] is refused by the first key's own check, not as "a number"
    return 0


def _read_channel(reader: _Reader, index: int, data: Any) -> Track:
    """Parse and build one channel; errors name ``channels[i] (target.path)``."""
    where = f"channels[{index}]"
    if isinstance(data, dict) and isinstance(data.get("target"), str) and isinstance(data.get("path"), str):
        where = f"{where} ({data['target']}.{data['path']})"
    reader.fields(data, CHANNEL_FIELDS, ("target", "path", "keys"), where)
    target = reader.string(data, "target", where)
    path = reader.string(data, "path", where)
    for name in ("target", "path"):
        if not data[name]:
            raise reader.fail(_join(where, name), "must not be empty")
    rotation = path == ROTATION
    if "interpolation" in data and not rotation:
        raise reader.fail(
            _join(where, "interpolation"),
            "only rotation channels have an interpolation; other channels use the per-key 'in'/'out' rules",
        )
    velocities: dict[str, Any] = {}
    for name in VELOCITY_FIELDS:
        if name in data:
            if not rotation:
                raise reader.fail(
                    _join(where, name),
                    "only rotation channels have end angular velocities; other channels extrapolate "
                    "along the first key's tangent_in and the last key's tangent_out",
                )
            velocities[name] = reader.vector(data[name], 3, _join(where, name))
    options = {}
    for name, kind in (
        ("pre", Extrapolation),
        ("post", Extrapolation),
        ("interpolation", RotationInterpolation),
    ):
        if name in data:
            options[name] = reader.string(data, name, where)
            try:
                kind.parse(options[name], name)
            except InvalidArgumentError as failure:
                raise reader.fail(_join(where, name), str(failure)) from None
    keys = data["keys"]
    reader.constant(keys, _join(where, "keys"))
    if not isinstance(keys, list) or not keys:
        raise reader.fail(_join(where, "keys"), "expected a non-empty list of keys")
    key_fields = ROTATION_KEY_FIELDS if rotation else KEY_FIELDS
    first = keys[0].get("value") if isinstance(keys[0], dict) else None
    size = _value_shape(path, first)
    columns: dict[str, list[Any]] = {name: [] for name in key_fields}
    given: dict[str, list[int]] = {name: [] for name in key_fields}
    for k, key in enumerate(keys):
        at = f"{where} keys[{k}]"
        reader.fields(key, key_fields, ("time", "value"), at)
        columns["time"].append(reader.number(key["time"], f"{at}.time"))
        columns["value"].append(reader.vector(key["value"], size, f"{at}.value"))
        for name in ("tangent_in", "tangent_out"):
            if name in key:
                columns[name].append(reader.vector(key[name], size, f"{at}.{name}"))
                given[name].append(k)
        for name in ("in", "out"):
            if name in key:
                columns[name].append(reader.string(key, name, at))
                given[name].append(k)
        if rotation:
            length = math.sqrt(sum(c * c for c in columns["value"][-1]))
            if abs(length - 1.0) > UNIT_LENGTH_TOLERANCE:
                raise reader.fail(
                    f"{at}.value", f"rotation must be a unit quaternion (x, y, z, w), length is {length:g}"
                )
    try:
        # Numbers so large that the span arithmetic overflows are refused, not turned into inf/NaN.
        with np.errstate(over="raise", invalid="raise", divide="raise", under="ignore"):
            channel = _build_channel(rotation, columns, given, len(keys), size, options, velocities)
    except InvalidArgumentError as failure:
        at = where if failure.key is None else f"{where} keys[{failure.key}]"
        raise reader.fail(_join(at, failure.field) if failure.field else at, str(failure)) from None
    except FloatingPointError as failure:
        raise reader.fail(
            where, f"the key times or values are too large: the curve arithmetic overflows ({failure})"
        ) from None
    return Track(target, path, channel)


def _build_channel(
    rotation: bool,
    columns: dict[str, list[Any]],
    given: dict[str, list[int]],
    count: int,
    size: int | None,
    options: dict[str, str],
    velocities: dict[str, Any],
) -> Channel | RotationChannel:
    """Construct the channel from per-key columns; tangents a key omits count as absent."""
    if rotation:
        interpolation = options.get("interpolation", "slerp")
        tangents = {}
        for name in ("tangent_in", "tangent_out"):
            keys = given[name]
            if keys and interpolation != "cubic":  # first: a slerp key with a tangent is the fault
                raise InvalidArgumentError(
                    f"{name} is only used by cubic interpolation", field=name, key=keys[0]
                )
            if interpolation == "cubic" and len(keys) != count:  # none given: key 0 lacks it
                missing = next(k for k in range(count) if k not in keys)
                raise InvalidArgumentError(
                    f"every key of a cubic channel needs {name}", field=name, key=missing
                )
            tangents[name] = columns[name] if keys else None
        return RotationChannel(
            columns["time"],
            columns["value"],
            interpolation=interpolation,
            pre=options.get("pre", "constant"),
            post=options.get("post", "constant"),
            **tangents,
            **velocities,
        )
    missing = math.nan if size == 0 else [math.nan] * size
    arguments: dict[str, Any] = {}
    for side in ("in", "out"):
        rules = ["smooth"] * count
        tangents = [missing] * count
        for k, rule in zip(given[side], columns[side], strict=True):
            rules[k] = rule
        for k, tangent in zip(given[f"tangent_{side}"], columns[f"tangent_{side}"], strict=True):
            tangents[k] = tangent
            if k not in given[side]:
                rules[k] = "fixed"
        for k in given[side]:
            if rules[k] != "fixed" and k in given[f"tangent_{side}"]:
                raise InvalidArgumentError(
                    f"tangent_{side} is only used by the fixed rule, not {rules[k]!r}",
                    field=f"tangent_{side}",
                    key=k,
                )
        arguments[f"rule_{side}"] = rules
        arguments[f"tangent_{side}"] = tangents
    return Channel(
        columns["time"],
        columns["value"],
        pre=options.get("pre", "constant"),
        post=options.get("post", "constant"),
        **arguments,
    )


def load_clip(path: str | os.PathLike[str]) -> Clip:
    """Read a ``player.clip`` JSON file into a ``Clip``; a missing, unreadable or special file
    raises ``FileReadError``, any problem with its content ``ClipFormatError``."""
    try:
        return _load_clip(path)
    except MemoryError:
        raise ClipFormatError(str(path), "", "the file needs more memory than is available") from None


def _load_clip(path: str | os.PathLike[str]) -> Clip:
    name = str(path)
    document = read_json(path, ClipFormatError, marked=True)  # NaN, repeats: refused where they stand
    reader = _Reader(name)
    reader.fields(document, CLIP_FIELDS, ("format", "version", "channels"), "")
    for field in ("format", "version", "channels"):
        reader.constant(document[field], field)
    if document["format"] != FORMAT:
        raise reader.fail("format", f"expected {FORMAT!r}, got {document['format']!r}")
    version = document["version"]
    if isinstance(version, bool) or not isinstance(version, int):
        given = repr(version) if isinstance(version, float) else _kind(version)
        raise reader.fail("version", f"expected the integer {VERSION}, got {given}")
    if version != VERSION:
        raise reader.fail("version", f"unsupported version {version!r} (this player reads version {VERSION})")
    clip_name = name_without(name, (".clip.json", ".json"))
    if "name" in document:
        clip_name = reader.string(document, "name", "")
    channels = document["channels"]
    if not isinstance(channels, list):
        raise reader.fail("channels", f"expected a list, got {_kind(channels)}")
    tracks = [_read_channel(reader, i, data) for i, data in enumerate(channels)]
    seen: dict[tuple[str, str], int] = {}
    for i, track in enumerate(tracks):
        if (track.target, track.path) in seen:
            raise reader.fail(
                f"channels[{i}] ({track.label})",
                f"channel {seen[(track.target, track.path)]} already animates {track.label}",
            )
        seen[(track.target, track.path)] = i
    start = reader.number(document["start"], "start") if "start" in document else None
    clip = Clip(clip_name, tracks, start=start)
    if not math.isfinite(float(clip.end) - float(clip.start)):
        where = "start" if start is not None and start == clip.start else "channels"
        raise reader.fail(
            where, f"the clip spans {clip.start!r} to {clip.end!r} seconds: the duration overflows"
        )
    return clip


def _number_or_list(row: Any, scalar: bool) -> Any:
    """One key entry as the file writes it: a plain number for scalar channels, else a list."""
    return float(row[0]) if scalar else [float(x) for x in row]


def clip_document(clip: Clip) -> dict[str, Any]:
    """The JSON-ready document of ``clip`` (defaults are omitted; fixed tangents are written)."""
    channels = []
    for track in clip.tracks:
        channel = track.channel
        entry: dict[str, Any] = {"target": track.target, "path": track.path}
        for mode in ("pre", "post"):
            if getattr(channel, mode) != "constant":
                entry[mode] = getattr(channel, mode)
        keys = []
        if isinstance(channel, RotationChannel):
            entry["interpolation"] = channel.interpolation
            for name in VELOCITY_FIELDS:
                if getattr(channel, name) is not None:
                    entry[name] = _number_or_list(getattr(channel, name), False)
            cubic = channel.interpolation == "cubic"
            for k in range(channel.key_count):
                key: dict[str, Any] = {
                    "time": float(channel.times[k]),
                    "value": _number_or_list(channel.values[k], False),
                }
                if cubic:
                    key["tangent_in"] = _number_or_list(channel.tangent_in[k], False)
                    key["tangent_out"] = _number_or_list(channel.tangent_out[k], False)
                keys.append(key)
        else:
            scalar = channel.is_scalar
            values = channel.values.reshape(channel.key_count, -1)
            given = dict(zip(("in", "out"), channel.given_tangents(), strict=True))
            rules = {"in": channel.rule_in, "out": channel.rule_out}
            for k in range(channel.key_count):
                key = {"time": float(channel.times[k]), "value": _number_or_list(values[k], scalar)}
                for side in ("in", "out"):
                    if rules[side][k] != "smooth":
                        key[side] = rules[side][k]
                    if rules[side][k] == "fixed":
                        key[f"tangent_{side}"] = _number_or_list(given[side][k], scalar)
                keys.append(key)
        entry["keys"] = keys
        channels.append(entry)
    document: dict[str, Any] = {"format": FORMAT, "version": VERSION, "name": clip.name}
    if clip.given_start is not None:
        document["start"] = clip.given_start
    return {**document, "channels": channels}


def save_clip(clip: Clip, path: str | os.PathLike[str], *, overwrite: bool = True) -> None:
    """Write ``clip`` as a ``player.clip`` file, one key per line, atomically (temp file + rename).

    With ``overwrite=False`` an existing file, one that appeared while the clip was being made
    included, is kept: ``OutputExistsError``.
    """
    if not isinstance(clip, Clip):
        raise InvalidArgumentError(f"save_clip needs a Clip, got {type(clip).__name__}", field="clip")
    overwrite = flag(overwrite, "overwrite")  # "False" is truthy: it would replace the file
    target = output_path(path, "path")
    document = clip_document(clip)
    channels = document.pop("channels")
    lines = [json.dumps(document)[:-1] + ', "channels": [']
    for i, channel in enumerate(channels):
        keys = channel.pop("keys")
        head = json.dumps(channel)[:-1] + ', "keys": ['
        body = ",\n    ".join(json.dumps(key) for key in keys)
        tail = "]}" + ("," if i < len(channels) - 1 else "")
        lines.append(f"  {head}\n    {body}{tail}")
    text = "\n".join(lines) + "]}\n"
    try:
        write_atomically(target, text.encode("utf-8"), replace=overwrite)  # OutputExistsError
    except OSError as failure:
        raise _write_error(target, failure) from None


def _write_error(target: Path, failure: OSError) -> InvalidArgumentError:
    """A one-line error for a clip file that cannot be written (missing folder, permission, full disk)."""
    return InvalidArgumentError(f"cannot write {target}: {failure.strerror or failure}", field="path")
