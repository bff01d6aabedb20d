"""glTF animations as clips: one ``Clip`` per animation, one ``Track`` per channel.

Samplers map to channels as the glTF 2.0 spec (Appendix C) defines them, clamped outside the
keys (``pre``/``post`` ``constant``):

- ``STEP``: a ``Channel`` whose keys hold (``rule_out`` ``step``); rotations interpolate ``step``.
- ``LINEAR``: ``linear`` tangent rules on both sides, so every span is the straight line
  between its keys; rotations ``slerp`` (shortest path).
- ``CUBICSPLINE``: the output holds (in-tangent, value, out-tangent) per key; they become
  ``fixed`` tangents (units per second; the channel scales them by the span duration), for
  rotations ``cubic`` interpolation (component-wise Hermite, then normalized).

Rotation keys must be unit quaternions to within the glTF validator's 0.00769; ``slerp`` and
``step`` channels normalize them, and a CUBICSPLINE spline runs over them as stored, as the
spec's formula does (normalizing them first moved the curve by up to 0.8°).

Morph target ``weights`` become a vector channel (path ``weights``) with one component per
morph target. Channels without ``target.node`` (extension targets) are skipped, as the spec
says. Clip names are the animation's name, ``animation{i}`` when unnamed, made unique with
``#{i}`` like node names.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from player.animation.channel import Channel
from player.animation.clip import ROTATION, Clip, Track
from player.animation.rotation_channel import UNIT_LENGTH_TOLERANCE, RotationChannel
from player.errors import InvalidArgumentError
from player.loaders.gltf.accessors import (
    FLOAT_ONLY,
    NORMALIZED_SIGNED,
    NORMALIZED_UNSIGNED,
    accessor_info,
    read_accessor,
)
from player.loaders.gltf.container import GltfDocument, JsonObject
from player.loaders.gltf.nodes import unique_names

#: Keys all of a file's animation channels may have together: each costs its channel about
#: 250 bytes of evaluation data, so about 1 GiB (17 000 channels sharing one 1 000-key sampler,
#: 1.5 MB of JSON, took 4 GB and 74 s at 2**24).
MAX_ANIMATION_KEYS = 1 << 22
LINEAR, STEP, CUBICSPLINE = "LINEAR", "STEP", "CUBICSPLINE"
INTERPOLATIONS = (LINEAR, STEP, CUBICSPLINE)
WEIGHTS = "weights"
_NORMALIZED = FLOAT_ONLY + NORMALIZED_SIGNED + NORMALIZED_UNSIGNED
#: Accessor type and formats a sampler output must have for each target path.
OUTPUT_FORMATS = {
    "translation": ("VEC3", FLOAT_ONLY),
    "rotation": ("VEC4", _NORMALIZED),
    "scale": ("VEC3", FLOAT_ONLY),
    WEIGHTS: ("SCALAR", _NORMALIZED),
}


@dataclass(frozen=True)
class LoadedAnimation:
    """A clip read from one glTF animation, and the sampler interpolations its channels use."""

    clip: Clip
    interpolations: tuple[str, ...]


@dataclass(frozen=True)
class ChannelTarget:
    """Where one animation channel points: node index and name, path, and its error label."""

    node: int
    name: str
    path: str
    label: str


def animation_names(document: GltfDocument) -> list[str]:
    """Each animation's unique clip name (``animation{i}`` when unnamed)."""
    bases = [
        item.string("name", "") or f"animation{index}"
        for index, item in enumerate(document.items("animations"))
    ]
    return unique_names(bases)


def load_animations(document: GltfDocument, node_names: list[str]) -> list[LoadedAnimation]:
    """Every animation of the file as a clip, in file order."""
    return [
        load_animation(document, index, name, node_names)
        for index, name in enumerate(animation_names(document))
    ]


def load_animation(document: GltfDocument, index: int, name: str, node_names: list[str]) -> LoadedAnimation:
    """Animation ``index`` as a clip called ``name``; two channels on one node+path raise."""
    animation = document.item("animations", index)
    samplers = [
        JsonObject(document, value, animation.at(f"samplers[{s}]"))
        for s, value in enumerate(animation.list("samplers", min_items=1))
    ]
    tracks: list[Track] = []
    used: dict[tuple[int, str], int] = {}
    interpolations: set[str] = set()
    for c, value in enumerate(animation.list("channels", min_items=1)):
        channel = JsonObject(document, value, animation.at(f"channels[{c}]"))
        target = channel_target(document, channel, f"animations[{index}] ({name}) channels[{c}]", node_names)
        if target is None:
            continue
        if (target.node, target.path) in used:
            raise document.error(
                target.label,
                f"channels {used[target.node, target.path]} and {c} both animate {target.name}.{target.path}",
            )
        used[target.node, target.path] = c
        sampler_index = channel.integer("sampler", maximum=len(samplers) - 1)
        track, interpolation = load_track(document, samplers[sampler_index], sampler_index, target)
        tracks.append(track)
        interpolations.add(interpolation)
    # Key times count from the animation's start, t = 0, even where the first key comes later.
    return LoadedAnimation(Clip(name, tracks, start=0.0), tuple(sorted(interpolations)))


def channel_target(
    document: GltfDocument, channel: JsonObject, label: str, node_names: list[str]
) -> ChannelTarget | None:
    """The channel's target node and path (None for a target without ``node``: skipped)."""
    target = channel.object("target")
    path = target.string("path")
    if not target.has("node"):
        return None
    if path not in OUTPUT_FORMATS:
        raise document.error(target.at("path"), f"unknown target path {path!r} ({', '.join(OUTPUT_FORMATS)})")
    node = target.reference("node", "nodes")
    if document.item("nodes", node).has("matrix"):
        raise document.error(target.at("node"), f"node {node} has a matrix; animated nodes must use TRS")
    return ChannelTarget(node, node_names[node], path, f"{label} ({node_names[node]}.{path})")


def morph_target_count(document: GltfDocument, node: int) -> int:
    """Morph targets of the node's mesh (from its first primitive); 0 without a mesh."""
    mesh_index = document.item("nodes", node).reference("mesh", "meshes", None)
    if mesh_index is None:
        return 0
    primitives = document.item("meshes", mesh_index).list("primitives", min_items=1)
    first = JsonObject(document, primitives[0], f"meshes[{mesh_index}].primitives[0]")
    return len(first.list("targets", []))


def load_track(
    document: GltfDocument, sampler: JsonObject, sampler_index: int, target: ChannelTarget
) -> tuple[Track, str]:
    """One channel as a ``Track`` and the glTF interpolation of its sampler."""
    interpolation = sampler.string("interpolation", LINEAR)
    if interpolation not in INTERPOLATIONS:
        raise document.error(
            sampler.at("interpolation"),
            f"unknown interpolation {interpolation!r} ({', '.join(INTERPOLATIONS)})",
        )
    input_index = sampler.integer("input")
    output_index = sampler.integer("output")
    where = f"{target.label} sampler {sampler_index}"
    # Counts first: a sampler whose input and output disagree is refused before either is decoded.
    document.check_index("accessors", input_index, sampler.at("input"))
    document.check_index("accessors", output_index, sampler.at("output"))
    keys = accessor_info(document, input_index).count
    expected_rows(document, accessor_info(document, output_index).count, keys, interpolation, target, where)
    times = read_accessor(document, input_index, sampler.at("input"), ("SCALAR",), FLOAT_ONLY)[:, 0]
    document.spend(  # channels can share one sampler's keys any number of times
        "animation keys",
        len(times),
        MAX_ANIMATION_KEYS,
        where,
        f"the file's animation channels add up to more than {MAX_ANIMATION_KEYS} keys",
    )
    if np.any(times < 0.0):  # glTF 2.0: an animation's time starts at 0 (input[0] >= 0)
        key = int(np.argmax(times < 0.0))
        raise document.error(
            f"{where} key {key}", f"key time {float(times[key])!r} is negative: animation time starts at 0"
        )
    kind, formats = OUTPUT_FORMATS[target.path]
    output = read_accessor(document, output_index, sampler.at("output"), (kind,), formats)
    values = key_values(document, output, len(times), interpolation, target, where)
    if target.path == ROTATION:
        check_unit_keys(document, values[:, 1] if interpolation == CUBICSPLINE else values, where)
    try:
        # Numbers so large that the span arithmetic overflows are refused, not turned into inf/NaN.
        with np.errstate(over="raise", invalid="raise", divide="raise", under="ignore"):
            channel = build_channel(target.path, interpolation, times, values)
    except InvalidArgumentError as failure:
        key = f" key {failure.key}" if failure.key is not None else ""
        raise document.error(f"{where}{key}", str(failure)) from None
    except FloatingPointError as failure:
        raise document.error(
            where, f"the key values are too large: the curve arithmetic overflows ({failure})"
        ) from None
    return Track(target.name, target.path, channel), interpolation


def expected_rows(
    document: GltfDocument, rows: int, keys: int, interpolation: str, target: ChannelTarget, where: str
) -> int:
    """Raise unless the output has ``rows`` elements for ``keys`` keys; returns the components per
    key (morph targets for ``weights``, else 0: the accessor type's width)."""
    per_key = 3 if interpolation == CUBICSPLINE else 1
    if target.path == WEIGHTS:
        morphs = morph_target_count(document, target.node)
        if morphs == 0:
            raise document.error(where, f"node {target.node} has no mesh with morph targets to weight")
        if rows != keys * per_key * morphs:
            raise document.error(
                where,
                f"output has {rows} values, expected {keys} keys × {per_key} × {morphs} morph targets "
                f"= {keys * per_key * morphs}",
            )
        return morphs
    if rows != keys * per_key:
        extra = " (in-tangent, value, out-tangent per key)" if per_key == 3 else ""
        raise document.error(
            where, f"output has {rows} elements, expected {keys * per_key}{extra} for {keys} keys"
        )
    return 0


def key_values(
    document: GltfDocument,
    output: np.ndarray,
    keys: int,
    interpolation: str,
    target: ChannelTarget,
    where: str,
) -> np.ndarray:
    """Output values per key: (K, n), or (K, 3, n) as (in-tangent, value, out-tangent) for CUBICSPLINE."""
    width = expected_rows(document, output.shape[0], keys, interpolation, target, where) or output.shape[1]
    shape = (keys, 3, width) if interpolation == CUBICSPLINE else (keys, width)
    return output.reshape(shape)


def check_unit_keys(document: GltfDocument, keys: np.ndarray, where: str) -> None:
    """Refuse rotation keys (K, 4) whose length is off 1 by more than the validator allows
    (``UNIT_LENGTH_TOLERANCE``; further off is its error
    ACCESSOR_ANIMATION_SAMPLER_OUTPUT_NON_NORMALIZED_QUATERNION): the spec requires unit
    quaternions."""
    off = np.abs(np.linalg.norm(keys, axis=1) - 1.0) > UNIT_LENGTH_TOLERANCE
    if off.any():
        key = int(np.argmax(off))
        length = float(np.linalg.norm(keys[key]))
        raise document.error(
            f"{where} key {key}", f"rotation of length {length:.6g} is not a unit quaternion (x, y, z, w)"
        )


def build_channel(
    path: str, interpolation: str, times: np.ndarray, values: np.ndarray
) -> Channel | RotationChannel:
    """The channel evaluating a sampler as glTF specifies (see the module docstring)."""
    if interpolation == CUBICSPLINE:
        tangents = {"tangent_in": values[:, 0], "tangent_out": values[:, 2]}
        if path == ROTATION:
            return RotationChannel(times, values[:, 1], interpolation="cubic", **tangents)
        return Channel(times, values[:, 1], **tangents)
    if path == ROTATION:
        return RotationChannel(times, values, interpolation="step" if interpolation == STEP else "slerp")
    if interpolation == STEP:
        return Channel(times, values, rule_in="constant", rule_out="step")
    return Channel(times, values, rule_in="linear", rule_out="linear")
