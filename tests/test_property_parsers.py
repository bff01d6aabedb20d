"""Property-based tests of the file parsers (hypothesis), with a bounded number of examples.

Random valid clip JSON, glTF/GLB, BVH and scene files built from strategies load to exactly
what they describe (clip files also survive save → load); random byte mutations, truncations
and field replacements of valid files either load or raise a documented ``PlayerError`` naming
the file, never anything else (pytest turns warnings into errors, so a numpy overflow warning
fails too). This is the bounded fuzz run of the normal test suite: fixed ``max_examples``.
"""

from __future__ import annotations

import copy
import json
import os
import struct
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hostile.make_corpus import base_files, clip_document, data_uri, gltf_parts
from hostile.mutations import mutated, mutation
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from player.errors import (
    BvhFormatError,
    ClipFormatError,
    FileReadError,
    GltfFormatError,
    PlayerError,
    SceneFormatError,
)
from player.loaders.bvh import BvhJoint, load_bvh, parse_bvh
from player.loaders.clip_file import clip_document as document_of
from player.loaders.clip_file import load_clip, save_clip
from player.loaders.gltf import load_gltf
from player.loaders.scene_file import load_scene

#: Examples per test: fixed for the normal run (a few seconds in all); PLAYER_FUZZ_EXAMPLES=5000
#: runs a longer fuzz session locally.
EXAMPLES = int(os.environ.get("PLAYER_FUZZ_EXAMPLES", "150"))
FUZZ = settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow])
VALID = settings(
    max_examples=max(1, EXAMPLES // 3), deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
ERRORS = {
    ".gltf": GltfFormatError,
    ".glb": GltfFormatError,
    ".bvh": BvhFormatError,
    ".json": ClipFormatError,
    ".toml": SceneFormatError,
}

small = st.floats(-100.0, 100.0, allow_nan=False, allow_infinity=False)
small32 = small.map(lambda x: float(np.float32(x)))


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder holding the valid base files (scenes refer to valid.glb)."""
    path = tmp_path_factory.mktemp("property")
    for name, data in base_files().items():
        (path / name).write_bytes(data)
    return path


def load_any(path: Path) -> object:
    if path.suffix == ".toml":
        return load_scene(path)
    if path.suffix == ".json":
        return load_clip(path)
    if path.suffix == ".bvh":
        return load_bvh(path)
    return load_gltf(path)


def loads_or_fails_cleanly(path: Path) -> None:
    """Loading ``path`` succeeds or raises its format's error (or FileReadError), naming the file."""
    try:
        load_any(path)
    except PlayerError as failure:
        assert isinstance(failure, ERRORS[path.suffix] | FileReadError), repr(failure)
        message = str(failure)
        assert path.name in message and "\n" not in message, message


# -- random valid clip files ----------------------------------------------------------------------
MODES = ("constant", "linear", "cycle", "cycle_offset", "bounce")
RULES_IN = ("constant", "linear", "smooth", "clamped")
RULES_OUT = (*RULES_IN, "step", "step_next")


@st.composite
def increasing_times(draw: st.DrawFn, count: int, earliest: float = -10.0) -> list[float]:
    start = draw(st.floats(earliest, 10.0))
    gaps = draw(st.lists(st.floats(0.01, 3.0), min_size=count - 1, max_size=count - 1))
    times = [start]
    for gap in gaps:
        times.append(times[-1] + gap)
    return times


@st.composite
def unit_quaternions(draw: st.DrawFn) -> list[float]:
    vector = np.array(draw(st.lists(st.floats(-1.0, 1.0), min_size=4, max_size=4)))
    if np.linalg.norm(vector) < 0.1:
        vector = np.array([0.0, 0.0, 0.0, 1.0])
    return (vector / np.linalg.norm(vector)).tolist()


@st.composite
def clip_channels(draw: st.DrawFn, target: str, path: str) -> dict[str, Any]:
    count = draw(st.integers(1, 5))
    channel: dict[str, Any] = {"target": target, "path": path}
    for mode in ("pre", "post"):
        if draw(st.booleans()):
            channel[mode] = draw(st.sampled_from(MODES))
    times = draw(increasing_times(count))
    if path == "rotation":
        interpolation = draw(st.sampled_from(("step", "slerp", "squad", "cubic")))
        channel["interpolation"] = interpolation
        keys = []
        for time in times:
            key: dict[str, Any] = {"time": time, "value": draw(unit_quaternions())}
            if interpolation == "cubic":
                key["tangent_in"] = draw(st.lists(small, min_size=4, max_size=4))
                key["tangent_out"] = draw(st.lists(small, min_size=4, max_size=4))
            keys.append(key)
        channel["keys"] = keys
        return channel
    width = {"translation": 3, "scale": 3}.get(path) or draw(st.sampled_from((0, 1, 2, 4)))

    def value() -> Any:
        return draw(small) if width == 0 else draw(st.lists(small, min_size=width, max_size=width))

    keys = []
    for time in times:
        key = {"time": time, "value": value()}
        for side, rules in (("in", RULES_IN), ("out", RULES_OUT)):
            choice = draw(st.sampled_from((None, "fixed", *rules)))
            if choice == "fixed":
                key[f"tangent_{side}"] = value()
                if draw(st.booleans()):
                    key[side] = "fixed"
            elif choice is not None:
                key[side] = choice
        keys.append(key)
    channel["keys"] = keys
    return channel


@st.composite
def clip_files(draw: st.DrawFn) -> dict[str, Any]:
    pairs = draw(
        st.lists(
            st.tuples(
                st.sampled_from(("root", "arm", "head")),
                st.sampled_from(("translation", "rotation", "scale", "blink")),
            ),
            min_size=1,
            max_size=5,
            unique=True,
        )
    )
    document: dict[str, Any] = {"format": "player.clip", "version": 1}
    if draw(st.booleans()):
        document["name"] = draw(st.text(min_size=1, max_size=8))
    document["channels"] = [draw(clip_channels(target, path)) for target, path in pairs]
    return document


@VALID
@given(clip_files())
def test_random_valid_clip_files_load_as_written_and_round_trip(
    folder: Path, document: dict[str, Any]
) -> None:
    path = folder / "random.clip.json"
    path.write_text(json.dumps(document))
    clip = load_clip(path)
    assert clip.name == document.get("name", "random")
    for entry in document["channels"]:
        channel = clip.track(entry["target"], entry["path"]).channel
        assert channel.times.tolist() == [key["time"] for key in entry["keys"]]
        assert (channel.pre, channel.post) == (entry.get("pre", "constant"), entry.get("post", "constant"))
        values = np.array([key["value"] for key in entry["keys"]], dtype=np.float64)
        if entry["path"] == "rotation":
            assert channel.interpolation == entry["interpolation"]
            np.testing.assert_allclose(channel.values, values / np.linalg.norm(values, axis=1, keepdims=True))
        else:
            np.testing.assert_array_equal(channel.values, values)
            for side in ("in", "out"):
                expected = [
                    key.get(side, "fixed" if f"tangent_{side}" in key else "smooth") for key in entry["keys"]
                ]
                assert list(getattr(channel, f"rule_{side}")) == expected
    again = folder / "again.clip.json"
    save_clip(clip, again)
    assert document_of(load_clip(again)) == document_of(clip)


# -- random valid glTF / GLB ----------------------------------------------------------------------
@st.composite
def gltf_models(draw: st.DrawFn) -> tuple[dict[str, Any], bytes, dict[str, Any]]:
    """A document, its buffer and what the loader must find (parents, names, rest TRS, clips)."""
    count = draw(st.integers(1, 6))
    parents = [-1] + [draw(st.integers(-1, index - 1)) for index in range(1, count)]
    nodes: list[dict[str, Any]] = []
    for index in range(count):
        node: dict[str, Any] = {}
        if draw(st.booleans()):
            node["name"] = f"n{index}"
        children = [child for child in range(count) if parents[child] == index]
        if children:
            node["children"] = draw(st.permutations(children))
        if draw(st.booleans()):
            node["translation"] = draw(st.lists(small, min_size=3, max_size=3))
        if draw(st.booleans()):
            node["rotation"] = draw(unit_quaternions())
        nodes.append(node)
    data = bytearray()
    views: list[dict[str, Any]] = []
    accessors: list[dict[str, Any]] = []

    def add(values: np.ndarray, kind: str) -> int:
        values = np.asarray(values, dtype="<f4")
        rows = values.reshape(len(values), -1)
        pad = draw(st.sampled_from((0, 0, 4, 8)))  # interleaving slack: a byteStride past the element
        element = rows.shape[1] * 4
        raw = b"".join(row.tobytes() + b"\xab" * pad for row in rows)
        view: dict[str, Any] = {"buffer": 0, "byteOffset": len(data), "byteLength": len(raw)}
        if pad:
            view["byteStride"] = element + pad
        views.append(view)
        data.extend(raw)
        accessors.append(
            {"bufferView": len(views) - 1, "componentType": 5126, "type": kind, "count": len(rows)}
        )
        return len(accessors) - 1

    animations = []
    expected_clips: dict[str, list[tuple[str, str, str, np.ndarray, np.ndarray]]] = {}
    for a in range(draw(st.integers(0, 2))):
        targets = draw(
            st.lists(
                st.tuples(st.integers(0, count - 1), st.sampled_from(("translation", "rotation", "scale"))),
                min_size=1,
                max_size=3,
                unique=True,
            )
        )
        samplers, channels, expected = [], [], []
        for node, path in targets:
            keys = draw(st.integers(1, 5))
            # glTF animation time starts at 0: key times are never negative.
            times = np.array(draw(increasing_times(keys, earliest=0.0)), dtype=np.float32).astype(np.float64)
            if len(np.unique(times)) != keys:
                times = np.arange(keys, dtype=np.float64)
            interpolation = draw(st.sampled_from(("LINEAR", "STEP", "CUBICSPLINE")))
            per_key = 3 if interpolation == "CUBICSPLINE" else 1
            if path == "rotation":
                values = np.array([draw(unit_quaternions()) for _ in range(keys * per_key)])
            else:
                values = np.array(
                    draw(
                        st.lists(
                            st.lists(small32, min_size=3, max_size=3),
                            min_size=keys * per_key,
                            max_size=keys * per_key,
                        )
                    )
                )
            sampler = {
                "input": add(times, "SCALAR"),
                "output": add(values, "VEC4" if path == "rotation" else "VEC3"),
            }
            if interpolation != "LINEAR" or draw(st.booleans()):
                sampler["interpolation"] = interpolation
            samplers.append(sampler)
            channels.append({"sampler": len(samplers) - 1, "target": {"node": node, "path": path}})
            middle = values.astype(np.float32).astype(np.float64)
            if per_key == 3:
                middle = middle.reshape(keys, 3, -1)[:, 1]
            expected.append((nodes[node].get("name", f"node{node}"), path, interpolation, times, middle))
        animation: dict[str, Any] = {"samplers": samplers, "channels": channels}
        name = f"anim{a}" if draw(st.booleans()) else None
        if name:
            animation["name"] = name
        animations.append(animation)
        expected_clips[name or f"animation{a}"] = expected
    document: dict[str, Any] = {"asset": {"version": "2.0"}, "nodes": nodes}
    if animations:
        document.update(animations=animations, bufferViews=views, accessors=accessors)
    expected_model = {"parents": parents, "nodes": nodes, "clips": expected_clips}
    return document, bytes(data), expected_model


def write_model(path: Path, document: dict[str, Any], data: bytes) -> Path:
    document = copy.deepcopy(document)
    if path.suffix == ".gltf":
        if data:
            document["buffers"] = [{"byteLength": len(data), "uri": data_uri(data)}]
        path.write_text(json.dumps(document))
        return path
    if data:
        document["buffers"] = [{"byteLength": len(data)}]
    text = json.dumps(document).encode()
    text += b" " * (-len(text) % 4)
    body = struct.pack("<II", len(text), 0x4E4F534A) + text
    if data:
        padded = data + b"\0" * (-len(data) % 4)
        body += struct.pack("<II", len(padded), 0x004E4942) + padded
    path.write_bytes(struct.pack("<4sII", b"glTF", 2, 12 + len(body)) + body)
    return path


@VALID
@given(gltf_models(), st.sampled_from((".gltf", ".glb")))
def test_random_valid_gltf_loads_as_built(
    folder: Path, model: tuple[dict[str, Any], bytes, dict[str, Any]], suffix: str
) -> None:
    document, data, expected = model
    loaded = load_gltf(write_model(folder / f"random{suffix}", document, data))
    skeleton = loaded.skeleton
    assert skeleton.parents.tolist() == expected["parents"]
    for index, node in enumerate(expected["nodes"]):
        assert skeleton.names[index] == node.get("name", f"node{index}")
        np.testing.assert_array_equal(skeleton.translation[index], node.get("translation", [0.0, 0.0, 0.0]))
        rotation = np.array(node.get("rotation", [0.0, 0.0, 0.0, 1.0]))
        np.testing.assert_allclose(skeleton.rotation[index], rotation / np.linalg.norm(rotation), atol=1e-12)
    assert set(loaded.clips) == set(expected["clips"])
    for name, tracks in expected["clips"].items():
        clip = loaded.clips[name]
        assert sorted(loaded.info.interpolations[name]) == sorted({track[2] for track in tracks})
        for target, path, interpolation, times, values in tracks:
            channel = clip.track(target, path).channel
            np.testing.assert_array_equal(channel.times, times)
            if path == "rotation":
                unit = values / np.linalg.norm(values, axis=1, keepdims=True)
                np.testing.assert_allclose(channel.values, unit, atol=1e-12)
                kind = {"LINEAR": "slerp", "STEP": "step", "CUBICSPLINE": "cubic"}[interpolation]
                assert channel.interpolation == kind
            else:
                np.testing.assert_array_equal(channel.values, values)
                if interpolation == "STEP":
                    assert set(channel.rule_out) == {"step"}


# -- random valid BVH -----------------------------------------------------------------------------
CHANNELS = ("Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation")


@st.composite
def bvh_files(draw: st.DrawFn) -> tuple[str, list[int], list[tuple[str, ...]], np.ndarray]:
    count = draw(st.integers(1, 5))
    parents = [-1] + [draw(st.integers(0, index - 1)) for index in range(1, count)]
    channels = [
        tuple(draw(st.permutations(CHANNELS))[: draw(st.integers(1 if index == 0 else 0, 6))])
        for index in range(count)
    ]
    frames = draw(st.integers(1, 4))
    width = sum(len(c) for c in channels)
    motion = np.array(
        draw(st.lists(st.lists(small, min_size=width, max_size=width), min_size=frames, max_size=frames))
    ).reshape(frames, width)
    newline = draw(st.sampled_from(("\n", "\r\n")))
    lines = ["HIERARCHY"]

    def block(node: int, depth: int) -> None:
        pad = draw(st.sampled_from(("", "\t", "  "))) * depth
        lines.append(f"{pad}{'ROOT' if node == 0 else 'JOINT'} j{node}")
        lines.append(pad + "{")
        lines.append(f"{pad}  OFFSET {node} {-node} 0.5")
        lines.append(f"{pad}  CHANNELS {len(channels[node])} {' '.join(channels[node])}".rstrip())
        children = [child for child in range(count) if parents[child] == node]
        for child in children:
            block(child, depth + 1)
        if not children:
            lines.extend([f"{pad}  End Site", pad + "  {", f"{pad}    OFFSET 0 1 0", pad + "  }"])
        lines.append(pad + "}")

    block(0, 0)
    lines += ["MOTION", f"Frames: {frames}", "Frame Time: 0.25"]
    lines += [" ".join(repr(float(v)) for v in row) for row in motion]
    return newline.join(lines) + newline, parents, channels, motion


@VALID
@given(bvh_files())
def test_random_valid_bvh_parses_exactly(
    folder: Path, bvh: tuple[str, list[int], list[tuple[str, ...]], np.ndarray]
) -> None:
    text, parents, channels, motion = bvh
    parsed = parse_bvh(text, "random.bvh")
    joints = [node for node in parsed.nodes if isinstance(node, BvhJoint)]  # in file (depth-first) order
    assert sorted(joint.name for joint in joints) == sorted(f"j{i}" for i in range(len(parents)))
    for joint in joints:
        index = int(joint.name[1:])
        assert joint.channels == channels[index]
        parent = parsed.nodes[joint.parent].name if joint.parent >= 0 else None  # type: ignore[union-attr]
        assert parent == (None if parents[index] < 0 else f"j{parents[index]}")
    np.testing.assert_array_equal(parsed.motion, motion)
    assert parsed.frame_time == 0.25
    path = folder / "random.bvh"
    path.write_bytes(text.encode())
    model = load_bvh(path)
    assert model.skeleton.count == len(parsed.nodes)
    clip = model.clips["random"]
    assert clip.duration == 0.25 * (len(motion) - 1)


# -- random valid scenes --------------------------------------------------------------------------
@st.composite
def scene_files(draw: st.DrawFn) -> tuple[str, list[int]]:
    lines = ['format = "player.scene"', "version = 1"]
    if draw(st.booleans()):
        lines.append(f"background = [{draw(st.floats(0, 1))}, 0.5, {draw(st.floats(0, 1))}]")
    if draw(st.booleans()):
        lines += ["[camera]", f"fov = {draw(st.floats(2.0, 170.0))}"]
    counts = draw(st.lists(st.integers(1, 60), min_size=1, max_size=3))
    for count in counts:
        lines += ["[[characters]]", 'model = "valid.glb"', f"count = {count}"]
        layout = draw(st.sampled_from(("grid", "ring", "random")))
        if layout == "grid":
            lines.append(f'layout = {{ kind = "grid", spacing = {draw(st.floats(0.1, 10.0))} }}')
        elif layout == "ring":
            lines.append(f'layout = {{ kind = "ring", radius = {draw(st.floats(0.1, 10.0))} }}')
        else:
            lines.append(
                f'layout = {{ kind = "random", radius = 3.0, seed = {draw(st.integers(0, 2**64))} }}'
            )
        if draw(st.booleans()):
            low = draw(st.floats(-5, 5))
            lines.append(f"time_offset = {{ min = {low}, max = {low + draw(st.floats(0, 5))}, seed = 3 }}")
    return "\n".join(lines) + "\n", counts


@VALID
@given(scene_files())
def test_random_valid_scenes_load(folder: Path, scene: tuple[str, list[int]]) -> None:
    text, counts = scene
    path = folder / "random.scene.toml"
    path.write_text(text)
    loaded = load_scene(path)
    assert [character.count for character in loaded.characters] == counts
    for index, count in enumerate(counts):
        instances = loaded.instances(index)
        assert instances.positions.shape == (count, 3) and np.isfinite(instances.positions).all()


# -- mutations of valid files: only documented errors ---------------------------------------------
NOISE = st.binary(max_size=6) | st.sampled_from(
    [
        b"{",
        b"}",
        b"[",
        b"]",
        b'"',
        b"\xff",
        b"\0",
        b"-",
        b"9" * 12,
        b"1e999",
        b"nan",
        b".",
        b"\n",
        b"MOTION\n",
    ]
)
MUTATION = mutation(NOISE)


@FUZZ
@given(st.sampled_from(sorted(base_files())), st.lists(MUTATION, min_size=1, max_size=4))
def test_mutated_files_raise_only_documented_errors(
    folder: Path, name: str, mutations: list[tuple[str, float, bytes]]
) -> None:
    path = folder / f"mutated.{name.split('.', 1)[1]}"
    path.write_bytes(mutated(base_files()[name], mutations))
    loads_or_fails_cleanly(path)


@FUZZ
@given(
    st.sampled_from((".gltf", ".glb")),
    st.lists(st.tuples(st.integers(0, 10**6), st.integers(0, 255)), max_size=6),
)
def test_corrupted_glb_and_buffer_bytes_raise_only_documented_errors(
    folder: Path, suffix: str, patches: list[tuple[int, int]]
) -> None:
    document, binary = gltf_parts()
    data = bytearray(binary)
    for where, value in patches:
        data[where % len(data)] = value
    path = write_model(folder / f"corrupt{suffix}", document, bytes(data))
    if suffix == ".glb":
        whole = bytearray(path.read_bytes())
        for where, value in patches[:2]:
            whole[where % 64] = value  # the header and the start of the JSON chunk too
        path.write_bytes(bytes(whole))
    loads_or_fails_cleanly(path)


ODD_VALUES = [
    None,
    True,
    False,
    0,
    1,
    -1,
    3,
    2**31,
    2**64,
    -(2**63),
    0.5,
    -0.0,
    1e308,
    -1e308,
    5e-324,
    "",
    "x",
    "MAT4",
    "rotation",
    5121,
    5125,
    [],
    [0],
    [0, 0, 0, 0],
    {},
    {"a": 1},
]


def json_paths(value: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    """Every path to a value inside a JSON document (keys and list indices)."""
    found = [prefix] if prefix else []
    if isinstance(value, dict):
        for key, child in value.items():
            found += json_paths(child, (*prefix, key))
    elif isinstance(value, list):
        for index, child in enumerate(value):
            found += json_paths(child, (*prefix, index))
    return found


GLTF_DOCUMENT = gltf_parts()[0]
GLTF_PATHS = json_paths(GLTF_DOCUMENT)
CLIP_DOCUMENT = clip_document()
CLIP_PATHS = json_paths(CLIP_DOCUMENT)


def replaced(document: dict[str, Any], changes: list[tuple[tuple[Any, ...], Any]]) -> dict[str, Any]:
    document = copy.deepcopy(document)
    for where, value in changes:
        parent: Any = document
        for key in where[:-1]:
            parent = parent[key]
        parent[where[-1]] = copy.deepcopy(value)
    return document


@FUZZ
@given(st.lists(st.tuples(st.sampled_from(GLTF_PATHS), st.sampled_from(ODD_VALUES)), min_size=1, max_size=3))
def test_gltf_fields_replaced_raise_only_documented_errors(
    folder: Path, changes: list[tuple[tuple[Any, ...], Any]]
) -> None:
    try:
        document = replaced(GLTF_DOCUMENT, changes)
    except (KeyError, IndexError, TypeError):  # an earlier change removed the place of a later one
        return
    _, binary = gltf_parts()
    loads_or_fails_cleanly(write_model(folder / "fields.gltf", document, binary))


@FUZZ
@given(st.lists(st.tuples(st.sampled_from(CLIP_PATHS), st.sampled_from(ODD_VALUES)), min_size=1, max_size=3))
def test_clip_fields_replaced_raise_only_documented_errors(
    folder: Path, changes: list[tuple[tuple[Any, ...], Any]]
) -> None:
    try:
        document = replaced(CLIP_DOCUMENT, changes)
    except (KeyError, IndexError, TypeError):
        return
    path = folder / "fields.clip.json"
    path.write_text(json.dumps(document))
    loads_or_fails_cleanly(path)


@FUZZ
@given(
    st.lists(
        st.tuples(
            st.integers(0, 10**6), st.sampled_from(["nan", "inf", "1e999", "-0", "1e308", "x", "", "{", "7"])
        ),
        min_size=1,
        max_size=3,
    )
)
def test_bvh_tokens_replaced_raise_only_documented_errors(
    folder: Path, changes: list[tuple[int, str]]
) -> None:
    tokens = base_files()["valid.bvh"].decode().split(" ")
    for where, token in changes:
        tokens[where % len(tokens)] = token
    path = folder / "tokens.bvh"
    path.write_text(" ".join(tokens))
    loads_or_fails_cleanly(path)
