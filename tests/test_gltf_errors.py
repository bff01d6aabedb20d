"""Malformed glTF input, built in tmp_path from the real samples: located errors, no raw exceptions."""

from __future__ import annotations

import copy
import json
import random
import shutil
import struct
import tracemalloc
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from player.errors import FileReadError, GltfFormatError, MeshFormatError, PlayerError
from player.loaders.gltf import load_gltf
from player.loaders.mesh import load_mesh

SAMPLES = Path(__file__).resolve().parents[1].parent / "shared" / "samples"
BOX_ANIMATED = SAMPLES / "gltf" / "BoxAnimated"
#: BoxAnimated0.bin: accessor 8 (translation times, 4 floats) starts at this byte.
TRANSLATION_TIMES = 7760 + 8
#: ... and accessor 9 (4 translations, VEC3 float) at this one.
TRANSLATIONS = 32


def gltf_copy(tmp_path: Path, change: Callable[[dict[str, Any]], None] | None = None) -> Path:
    """BoxAnimated.gltf and its .bin copied to tmp_path/model, the JSON edited by ``change``."""
    folder = tmp_path / "model"
    folder.mkdir(exist_ok=True)
    shutil.copyfile(BOX_ANIMATED / "glTF" / "BoxAnimated0.bin", folder / "BoxAnimated0.bin")
    document = json.loads((BOX_ANIMATED / "glTF" / "BoxAnimated.gltf").read_text())
    if change is not None:
        change(document)
    path = folder / "BoxAnimated.gltf"
    path.write_text(json.dumps(document))
    return path


def patch_bin(path: Path, offset: int, data: bytes) -> None:
    """Overwrite bytes of the copied buffer file next to ``path``."""
    binary = path.parent / "BoxAnimated0.bin"
    content = bytearray(binary.read_bytes())
    content[offset : offset + len(data)] = data
    binary.write_bytes(bytes(content))


def glb_copy(tmp_path: Path, change: Callable[[bytearray], bytes | bytearray] | None = None) -> Path:
    """BoxAnimated.glb copied to tmp_path, its bytes edited by ``change``."""
    data = bytearray((BOX_ANIMATED / "glTF-Binary" / "BoxAnimated.glb").read_bytes())
    path = tmp_path / "BoxAnimated.glb"
    path.write_bytes(bytes(change(data) if change else data))
    return path


def failure(path: Path, *fragments: str, error: type[Exception] = GltfFormatError) -> str:
    """Load ``path`` expecting ``error``; the message names the file and every fragment."""
    with pytest.raises(error) as caught:
        load_gltf(path)
    message = str(caught.value)
    assert path.name in message
    for fragment in fragments:
        assert fragment in message, message
    assert "\n" not in message
    return message


def set_field(*keys_and_value: Any) -> Callable[[dict[str, Any]], None]:
    """A JSON change setting document[k0][k1]... = value."""
    *keys, value = keys_and_value

    def change(document: dict[str, Any]) -> None:
        target = document
        for key in keys[:-1]:
            target = target[key]
        target[keys[-1]] = value

    return change


def test_the_unmodified_copies_load(tmp_path: Path) -> None:
    assert len(load_gltf(gltf_copy(tmp_path)).clips) == 1
    assert len(load_gltf(glb_copy(tmp_path)).meshes) == 2


# -- the GLB container -------------------------------------------------------------------------
def with_length(data: bytearray) -> bytearray:
    data[8:12] = struct.pack("<I", len(data))
    return data


@pytest.mark.parametrize(
    "change, fragments",
    [
        (lambda data: data[:-100], ("header.length", "11844")),
        (lambda data: data[:7], ("header", "shorter than the 12-byte GLB header")),
        (lambda data: b"gLTF" + data[4:], ("header.magic", "b'gLTF'")),
        (lambda data: data[:4] + struct.pack("<I", 1) + data[8:], ("header.version", "version 1")),
        (
            lambda data: data[:12] + struct.pack("<I", 1 << 30) + data[16:],
            ("chunks[0].length", "past the end"),
        ),
        (lambda data: with_length(data[:-100]), ("chunks[1].length", "past the end")),
        (lambda data: with_length(data + b"\x01\x00"), ("chunks[2]", "past the end")),
        (lambda data: data[:20] + b"{]" + data[22:], ("chunks[0] (JSON) line 1 column 2", "invalid JSON")),
        (lambda data: data[:21] + b"\xff" + data[22:], ("chunks[0] (JSON) byte 1", "UTF-8")),
        (lambda data: data[:16] + struct.pack("<I", 0x004E4942) + data[20:], ("chunks[0]", "JSON chunk")),
    ],
    ids=[
        "truncated",
        "tiny",
        "magic",
        "version",
        "chunk-length",
        "bin-chunk-length",
        "chunk-header",
        "json",
        "utf8",
        "bin-first",
    ],
)
def test_broken_glb(tmp_path: Path, change: Callable[[bytearray], bytes], fragments: tuple[str, ...]) -> None:
    failure(glb_copy(tmp_path, change), *fragments)


def test_glb_bin_chunk_shorter_than_the_buffer(tmp_path: Path) -> None:
    def change(data: bytearray) -> bytearray:
        (json_length,) = struct.unpack_from("<I", data, 12)
        document = json.loads(data[20 : 20 + json_length])
        document["buffers"][0]["byteLength"] = 99999
        text = json.dumps(document).encode()
        text += b" " * (-len(text) % 4)
        chunk = struct.pack("<II", len(text), 0x4E4F534A) + text
        return with_length(data[:12] + chunk + data[20 + json_length :])

    failure(glb_copy(tmp_path, change), "buffers[0].byteLength", "BIN chunk")


# -- JSON and asset ----------------------------------------------------------------------------
def test_nesting_too_deep_for_the_json_reader_is_located(tmp_path: Path) -> None:
    """The RecursionError had no place: now the line and column of the deepest bracket (not
    one inside a string), as a model and as a mesh."""
    path = tmp_path / "deep.gltf"
    path.write_text(
        '{"asset": {"version": "2.0", "generator": "[[[["},\n "extras": ' + "[" * 100000 + "]" * 100000 + "}"
    )
    failure(path, "deep.gltf: line 2 column 100011: invalid JSON: nested too deeply")
    with pytest.raises(MeshFormatError) as caught:
        load_mesh(path)
    assert str(caught.value) == f"{path}: line 2 column 100011: invalid JSON: nested too deeply"


def test_an_integer_past_pythons_digit_limit_is_located(tmp_path: Path) -> None:
    """The parser's int() of a 5000-digit literal gives no place: the reader finds its line and
    column (in a GLB, in the JSON chunk), ignoring digits inside strings."""
    path = tmp_path / "huge.gltf"
    path.write_text(
        '{"asset": {"version": "2.0", "generator": "' + "7" * 5000 + '"},\n "scene": 1' + "0" * 5000 + "}"
    )
    message = failure(
        path, "line 2 column 11", "an integer of 5001 digits is more than the 4300 Python converts"
    )
    assert len(message) < 300, message

    def change(data: bytearray) -> bytes:
        (json_length,) = struct.unpack_from("<I", data, 12)
        text = bytes(data[20 : 20 + json_length]).replace(
            b'"asset"', b'"extras": ' + b"9" * 4301 + b', "asset"', 1
        )
        text += b" " * (-len(text) % 4)
        return with_length(
            data[:12] + struct.pack("<II", len(text), 0x4E4F534A) + text + data[20 + json_length :]
        )

    failure(glb_copy(tmp_path, change), "chunks[0] (JSON) line 1 column 12", "an integer of 4301 digits")


def test_invalid_json_and_utf8(tmp_path: Path) -> None:
    path = tmp_path / "broken.gltf"
    path.write_text('{"asset": {"version": "2.0"},\n "nodes": [}')
    failure(path, "line 2", "invalid JSON")
    path.write_bytes(b'{"asset": {"version": "2.0\xff"}}')
    failure(path, "byte 26", "UTF-8")
    path.write_text('{"asset": {"version": "2.0"}, "asset": {"version": "2.0"}}')
    failure(path, "twice")
    path.write_text("[1, 2]")
    failure(path, "top level", "expected an object")


@pytest.mark.parametrize(
    "change, fragments",
    [
        (lambda d: d.pop("asset"), ("asset: missing required field",)),
        (set_field("asset", "version", "1.0"), ("asset.version", "'1.0'")),
        (set_field("asset", "version", 2.0), ("asset.version", "expected a string")),
        (set_field("asset", "minVersion", "2.1"), ("asset.minVersion", "2.1")),
        (set_field("extensionsRequired", ["KHR_draco_mesh_compression"]), ("extensionsRequired[0]", "draco")),
        (set_field("extensionsRequired", [{"name": "x"}]), ("extensionsRequired[0]", "not dict")),
        (set_field("accessors", 1, "count", "96"), ("accessors[1].count", "expected an integer")),
        (set_field("accessors", 1, "count", True), ("accessors[1].count", "expected an integer")),
        (set_field("accessors", 1, "count", 0), ("accessors[1].count", "at least 1")),
        (set_field("accessors", 1, "componentType", 5130), ("accessors[1].componentType", "5130")),
        (set_field("accessors", 1, "type", "VEC5"), ("accessors[1].type", "VEC5")),
        (set_field("accessors", 1, "normalized", True), ("accessors[1].normalized", "FLOAT")),
        (set_field("nodes", 0, "rotation", [0, 0, 0, 0]), ("nodes[0].rotation", "zero-length")),
        (set_field("nodes", 0, "matrix", [1] * 16), ("nodes[0].matrix", "either a matrix")),
        (set_field("nodes", 1, "matrix", [1] * 15), ("nodes[1].matrix", "expected 16 numbers")),
        (set_field("scene", 3), (": scene: scenes index 3 is out of range",)),
        (set_field("scenes", 0, "nodes", [1]), ("scenes[0].nodes[0]", "not a root")),
    ],
    ids=[
        "no-asset",
        "version",
        "version-type",
        "min-version",
        "required-extension",
        "required-extension-not-a-name",
        "count-string",
        "count-bool",
        "count-zero",
        "component-type",
        "type",
        "normalized-float",
        "zero-rotation",
        "matrix-and-trs",
        "matrix-size",
        "scene-index",
        "scene-not-root",
    ],
)
def test_bad_fields(
    tmp_path: Path, change: Callable[[dict[str, Any]], None], fragments: tuple[str, ...]
) -> None:
    failure(gltf_copy(tmp_path, change), *fragments)


def test_number_overflowing_to_infinity(tmp_path: Path) -> None:
    path = gltf_copy(tmp_path, set_field("nodes", 0, "translation", [0, 12345.5, 0]))
    path.write_text(path.read_text().replace("12345.5", "1e400"))
    failure(path, "nodes[0].translation[1]", "finite")


# -- node hierarchy ----------------------------------------------------------------------------
@pytest.mark.parametrize(
    "change, fragments",
    [
        (set_field("nodes", 2, "children", [0]), ("nodes[0]", "own ancestor")),
        (set_field("nodes", 1, "children", [1]), ("nodes[1].children", "itself")),
        (set_field("nodes", 3, "children", [2]), ("nodes[3].children", "already has parent 1")),
        (set_field("nodes", 1, "children", [9]), ("nodes[1].children[0]", "out of range")),
        (set_field("nodes", 1, "children", [2, 2]), ("nodes[1].children[1]", "twice")),
        (set_field("nodes", 1, "children", "2"), ("nodes[1].children", "expected a list")),
    ],
    ids=["cycle", "self", "two-parents", "out-of-range", "repeated", "type"],
)
def test_bad_hierarchy(
    tmp_path: Path, change: Callable[[dict[str, Any]], None], fragments: tuple[str, ...]
) -> None:
    failure(gltf_copy(tmp_path, change), *fragments)


# -- accessors ---------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "change, fragments",
    [
        (set_field("accessors", 1, "byteOffset", 7000), ("accessors[1] (bufferView 1)", "runs past the end")),
        (
            set_field("bufferViews", 1, "byteLength", 90000),
            ("bufferViews[1] range 80..90080", "buffer 0 (9308"),
        ),
        (
            set_field("bufferViews", 1, "byteStride", 8),
            ("accessors[2] (bufferView 1)", "byteStride 8 is smaller"),
        ),
        (set_field("bufferViews", 1, "byteStride", 13), ("bufferViews[1].byteStride", "multiple of 4")),
        (
            set_field("accessors", 1, "byteOffset", 2),
            ("accessors[1] (bufferView 1)", "multiple of the component"),
        ),
        (set_field("accessors", 1, "bufferView", 7), ("accessors[1].bufferView", "out of range")),
        (set_field("bufferViews", 1, "buffer", 1), ("bufferViews[1].buffer", "out of range")),
        (set_field("meshes", 0, "primitives", 0, "attributes", "POSITION", 42), ("POSITION", "out of range")),
    ],
    ids=[
        "accessor-range",
        "view-range",
        "stride-small",
        "stride-odd",
        "misaligned",
        "view-index",
        "buffer",
        "ref",
    ],
)
def test_bad_accessors(
    tmp_path: Path, change: Callable[[dict[str, Any]], None], fragments: tuple[str, ...]
) -> None:
    failure(gltf_copy(tmp_path, change), *fragments)


def test_huge_count_is_refused_before_allocating(tmp_path: Path) -> None:
    path = gltf_copy(tmp_path, set_field("accessors", 1, "count", 2**31))
    tracemalloc.start()
    try:
        failure(path, "accessors[1] (bufferView 1)", "runs past the end of bufferView 1")
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 8 * 1024 * 1024


def test_huge_count_without_buffer_view_is_refused(tmp_path: Path) -> None:
    def change(document: dict[str, Any]) -> None:
        del document["accessors"][1]["bufferView"]
        document["accessors"][1]["count"] = 2**31

    tracemalloc.start()
    try:
        failure(gltf_copy(tmp_path, change), "accessors[1].count", "without a bufferView")
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 8 * 1024 * 1024


# -- animations --------------------------------------------------------------------------------
CHANNEL_1 = "animations[0] (animation0) channels[1] (node0.translation) sampler 1"


@pytest.mark.parametrize(
    "change, fragments",
    [
        (set_field("accessors", 8, "componentType", 5123), ("samplers[1].input (accessors[8])", "FLOAT")),
        (set_field("accessors", 8, "type", "VEC2"), ("samplers[1].input (accessors[8])", "SCALAR")),
        (set_field("accessors", 9, "type", "VEC4"), ("samplers[1].output (accessors[9])", "VEC3")),
        (set_field("accessors", 9, "count", 3), (CHANNEL_1, "output has 3 elements, expected 4")),
        (
            set_field("animations", 0, "samplers", 1, "interpolation", "CUBICSPLINE"),
            (CHANNEL_1, "expected 12"),
        ),
        (set_field("animations", 0, "samplers", 1, "interpolation", "SMOOTH"), ("interpolation", "'SMOOTH'")),
        (set_field("animations", 0, "channels", 1, "target", "node", 17), ("target.node", "out of range")),
        (
            set_field("animations", 0, "channels", 1, "target", "path", "pointer"),
            ("target.path", "'pointer'"),
        ),
        (set_field("animations", 0, "channels", 1, "sampler", 2), ("channels[1].sampler", "between 0 and 1")),
        (set_field("animations", 0, "channels", []), ("animations[0].channels", "at least 1")),
    ],
    ids=[
        "input-type",
        "input-vec",
        "output-type",
        "count",
        "cubic-count",
        "interpolation",
        "node",
        "path",
        "sampler",
        "empty",
    ],
)
def test_bad_animations(
    tmp_path: Path, change: Callable[[dict[str, Any]], None], fragments: tuple[str, ...]
) -> None:
    failure(gltf_copy(tmp_path, change), *fragments)


def test_duplicate_channel_names_both(tmp_path: Path) -> None:
    def change(document: dict[str, Any]) -> None:
        document["animations"][0]["channels"][1]["target"] = {"node": 2, "path": "rotation"}

    message = failure(gltf_copy(tmp_path, change), "channels 0 and 1 both animate node2.rotation")
    assert "channels[1] (node2.rotation)" in message


def test_animating_a_matrix_node(tmp_path: Path) -> None:
    def change(document: dict[str, Any]) -> None:
        node = document["nodes"][0]
        del node["rotation"]
        node["matrix"] = [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]

    failure(gltf_copy(tmp_path, change), "channels[1].target.node", "matrix")


def test_projective_node_matrix(tmp_path: Path) -> None:
    # glTF node matrices decompose into TRS: the last row must be 0, 0, 0, 1 (instance rows and
    # the GPU path hold affine matrices only).
    def change(document: dict[str, Any]) -> None:
        node = document["nodes"][1]
        for key in ("translation", "rotation", "scale"):
            node.pop(key, None)
        node["matrix"] = [1, 0, 0, 0.5, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]  # column-major

    failure(gltf_copy(tmp_path, change), "nodes[1].matrix", "last row [0.5, 0.0, 0.0, 1.0]")


def test_node_matrix_within_rounding_of_affine_loads_as_exactly_affine(tmp_path: Path) -> None:
    # A last row off by float rounding (here 5e-7, within the 1e-6 allowed) is snapped to
    # 0, 0, 0, 1, so the instance rows of both render paths can hold the node's matrices.
    def change(document: dict[str, Any]) -> None:
        node = document["nodes"][1]
        for key in ("translation", "rotation", "scale"):
            node.pop(key, None)
        node["matrix"] = [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0.5, 0, 0, 1.0000005]

    skeleton = load_gltf(gltf_copy(tmp_path, change)).skeleton
    assert skeleton.matrix_nodes[1]
    assert skeleton.local_rest[1][3].tolist() == [0.0, 0.0, 0.0, 1.0]
    assert skeleton.local_rest[1][0, 3] == 0.5
    rows = skeleton.gl_world_from_trs(skeleton.translation, skeleton.rotation, skeleton.scale)
    assert rows.shape == (skeleton.count, 3, 4)


def test_decreasing_times(tmp_path: Path) -> None:
    path = gltf_copy(tmp_path)
    patch_bin(path, TRANSLATION_TIMES + 4, struct.pack("<f", 10.0))
    failure(path, f"{CHANNEL_1} key 2", "strictly increasing")


def test_repeated_time(tmp_path: Path) -> None:
    path = gltf_copy(tmp_path)
    patch_bin(path, TRANSLATION_TIMES + 4, struct.pack("<f", 0.0))
    failure(path, f"{CHANNEL_1} key 1", "repeats")


def test_nan_time(tmp_path: Path) -> None:
    path = gltf_copy(tmp_path)
    patch_bin(path, TRANSLATION_TIMES + 8, struct.pack("<f", float("nan")))
    failure(path, f"{CHANNEL_1} key 2", "finite")


def test_signaling_nan_values_are_refused_like_quiet_ones(tmp_path: Path) -> None:
    """A float32 signaling NaN (converting it to float64 raises numpy's "invalid" flag; tests
    make that warning an error) is refused as a NaN, naming the key."""
    signaling = struct.pack("<I", 0x7F800001)
    path = gltf_copy(tmp_path)
    patch_bin(path, TRANSLATIONS + 12, signaling)
    failure(path, f"{CHANNEL_1} key 1", "finite")
    path = gltf_copy(tmp_path)
    patch_bin(path, 16 + 8, signaling)
    failure(path, "channels[0] (node2.rotation) sampler 0 key 1", "finite")


def test_infinite_value(tmp_path: Path) -> None:
    path = gltf_copy(tmp_path)
    patch_bin(path, TRANSLATIONS + 12, struct.pack("<f", float("inf")))
    failure(path, f"{CHANNEL_1} key 1", "finite")


def test_zero_length_rotation_key(tmp_path: Path) -> None:
    path = gltf_copy(tmp_path)
    patch_bin(path, 16, struct.pack("<4f", 0, 0, 0, 0))
    failure(
        path,
        "animations[0] (animation0) channels[0] (node2.rotation) sampler 0 key 1",
        "length 0 is not a unit",
    )


@pytest.mark.parametrize("length", [2.0, 0.99, 1.008])
def test_rotation_key_off_unit_length(tmp_path: Path, length: float) -> None:
    """Keys off unit length beyond the glTF validator's 0.00769 are refused (a key of length 2
    loaded without a word, and its CUBICSPLINE curve was not the file's)."""
    path = gltf_copy(tmp_path)
    patch_bin(path, 16, struct.pack("<4f", 0, 0, 0, length))
    failure(
        path, "channels[0] (node2.rotation) sampler 0 key 1", f"length {length:g} is not a unit quaternion"
    )


def test_rotation_key_within_quantization_of_unit_length_loads(tmp_path: Path) -> None:
    path = gltf_copy(tmp_path)
    patch_bin(path, 16, struct.pack("<4f", 0, 0, 0, 1.007))
    clip = next(iter(load_gltf(path).clips.values()))
    np.testing.assert_allclose(clip.tracks[0].channel.values[1], [0, 0, 0, 1])


# -- meshes ------------------------------------------------------------------------------------
def test_index_out_of_range(tmp_path: Path) -> None:
    path = gltf_copy(tmp_path)
    patch_bin(path, 7784 + 2 * 5, struct.pack("<H", 96))
    failure(path, "meshes[0].primitives[0].indices (accessors[0])", "index 5 is 96", "vertex count 96")


@pytest.mark.parametrize(
    "change, fragments",
    [
        (set_field("accessors", 0, "count", 185), ("meshes[0].primitives[0]", "185 is not a multiple of 3")),
        (set_field("accessors", 0, "componentType", 5126), ("indices (accessors[0])", "UNSIGNED")),
        (set_field("accessors", 1, "count", 95), ("attributes.NORMAL", "95 elements, POSITION has 96")),
        (set_field("meshes", 0, "primitives", 0, "mode", 9), ("primitives[0].mode", "between 0 and 6")),
        (lambda d: d["meshes"][0]["primitives"][0]["attributes"].pop("POSITION"), ("attributes.POSITION",)),
        (set_field("meshes", 0, "primitives", 0, "material", 3), ("primitives[0].material", "out of range")),
        (set_field("meshes", 0, "primitives", []), ("meshes[0].primitives", "at least 1")),
    ],
    ids=[
        "not-triangles",
        "index-type",
        "attribute-count",
        "mode",
        "no-position",
        "material",
        "no-primitives",
    ],
)
def test_bad_meshes(
    tmp_path: Path, change: Callable[[dict[str, Any]], None], fragments: tuple[str, ...]
) -> None:
    failure(gltf_copy(tmp_path, change), *fragments)


def test_nan_position(tmp_path: Path) -> None:
    path = gltf_copy(tmp_path)
    patch_bin(path, 80 + 1152 + 12 * 7, struct.pack("<f", float("nan")))
    failure(path, "attributes.POSITION (accessors[2])", "element 7")
    path = gltf_copy(tmp_path)
    patch_bin(path, 80 + 12 * 3 + 4, struct.pack("<f", float("inf")))
    failure(path, "attributes.NORMAL (accessors[1])", "element 3")


# -- buffers and URIs --------------------------------------------------------------------------
@pytest.mark.parametrize(
    "uri, fragments",
    [
        ("../x.bin", ("buffers[0].uri", "escapes the model's folder")),
        ("sub/../../x.bin", ("buffers[0].uri", "escapes")),
        ("..%2Fx.bin", ("buffers[0].uri", "escapes")),
        ("/etc/passwd", ("buffers[0].uri", "absolute")),
        ("%2Fetc%2Fpasswd", ("buffers[0].uri", "absolute")),
        ("http://example.com/x.bin", ("buffers[0].uri", "scheme 'http'")),
        ("https://example.com/x.bin", ("buffers[0].uri", "scheme 'https'")),
        ("file:///etc/passwd", ("buffers[0].uri", "scheme 'file'")),
        ("C:/x.bin", ("buffers[0].uri", "scheme 'C'")),
        ("%ff.bin", ("buffers[0].uri", "UTF-8")),
        ("data:text/plain;base64,AAAA", ("buffers[0].uri", "'text/plain'")),
        ("data:application/octet-stream,AAAA", ("buffers[0].uri", "base64")),
        (
            "data:application/octet-stream;base64,AAAA",
            ("buffers[0].uri", "about 3 bytes but byteLength is 9308"),
        ),
    ],
)
def test_refused_uris(tmp_path: Path, uri: str, fragments: tuple[str, ...]) -> None:
    (tmp_path / "x.bin").write_bytes(b"\0" * 9308)
    failure(gltf_copy(tmp_path, set_field("buffers", 0, "uri", uri)), *fragments)


def test_data_uri_checks(tmp_path: Path) -> None:
    payload = "A" * 12412 + "!!!!"
    uri = "data:application/gltf-buffer;base64," + payload
    failure(gltf_copy(tmp_path, set_field("buffers", 0, "uri", uri)), "buffers[0].uri", "invalid base64")
    huge = "data:application/octet-stream;base64," + "A" * 40000
    failure(gltf_copy(tmp_path, set_field("buffers", 0, "uri", huge)), "about 30000 bytes")


def test_symlink_escape(tmp_path: Path) -> None:
    path = gltf_copy(tmp_path, set_field("buffers", 0, "uri", "link.bin"))
    outside = tmp_path / "outside.bin"
    shutil.copyfile(path.parent / "BoxAnimated0.bin", outside)
    (path.parent / "link.bin").symlink_to(outside)
    failure(path, "buffers[0].uri", "resolves outside the model's folder")


def test_symlink_inside_and_percent_encoding_load(tmp_path: Path) -> None:
    path = gltf_copy(tmp_path, set_field("buffers", 0, "uri", "sub%20dir/link.bin"))
    (path.parent / "sub dir").mkdir()
    (path.parent / "sub dir" / "link.bin").symlink_to(path.parent / "BoxAnimated0.bin")
    assert len(load_gltf(path).meshes) == 2


def test_buffer_file_problems(tmp_path: Path) -> None:
    path = gltf_copy(tmp_path, set_field("buffers", 0, "byteLength", 9309))
    failure(path, "buffers[0].uri", "byteLength 9309 is larger than the file")
    path = gltf_copy(tmp_path, set_field("buffers", 0, "uri", "missing.bin"))
    failure(path, "buffers[0].uri", "missing.bin: no such file", error=FileReadError)
    path = gltf_copy(tmp_path, lambda d: d["buffers"][0].pop("uri"))
    failure(path, "buffers[0].uri", "only buffer 0 of a .glb")


def test_missing_file_and_directory(tmp_path: Path) -> None:
    for name in ("absent.gltf", "absent.glb"):
        with pytest.raises(FileReadError, match=name):
            load_gltf(tmp_path / name)
    folder = tmp_path / "folder.glb"
    folder.mkdir()
    with pytest.raises(FileReadError, match="directory"):
        load_gltf(folder)


# -- random mutations: only documented errors ----------------------------------------------------
ODD_VALUES = [None, True, 0, 1, -1, 3, 2**31, 2**64, 0.5, 1e308, "", "x", "MAT4", 5121, 5125, [], [0, 0], {}]


def json_paths(value: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    """Every path to a value inside a JSON document (keys and list indices)."""
    found = [prefix] if prefix else []
    children = (
        value.items() if isinstance(value, dict) else enumerate(value) if isinstance(value, list) else []
    )
    for key, child in children:
        found += json_paths(child, (*prefix, key))
    return found


@pytest.mark.parametrize("seed", range(3))
def test_random_json_mutations_raise_only_player_errors(tmp_path: Path, seed: int) -> None:
    rng = random.Random(seed)
    base = json.loads((BOX_ANIMATED / "glTF" / "BoxAnimated.gltf").read_text())
    paths = [path for path in json_paths(base) if path[0] != "buffers"]
    for _ in range(60):
        document = copy.deepcopy(base)
        for where in rng.sample(paths, rng.randint(1, 3)):
            parent: Any = document
            try:
                for key in where[:-1]:
                    parent = parent[key]
                parent[where[-1]] = copy.deepcopy(rng.choice(ODD_VALUES))
            except (KeyError, IndexError, TypeError):
                continue
        path = gltf_copy(tmp_path)
        path.write_text(json.dumps(document))
        try:
            load_gltf(path)
        except PlayerError as error:
            assert path.name in str(error)


@pytest.mark.parametrize("seed", range(2))
def test_random_glb_corruption_raises_only_player_errors(tmp_path: Path, seed: int) -> None:
    rng = random.Random(seed)
    original = (BOX_ANIMATED / "glTF-Binary" / "BoxAnimated.glb").read_bytes()
    for _ in range(60):
        data = bytearray(original)
        for _ in range(rng.randint(1, 6)):
            data[rng.randrange(len(data) if rng.random() < 0.5 else 2700)] = rng.randrange(256)
        path = glb_copy(tmp_path, lambda _, data=data: data)
        try:
            load_gltf(path)
        except PlayerError as error:
            assert path.name in str(error)


def _shared_accessor_file(tmp_path: Path, meshes: int, count: int) -> Path:
    """``meshes`` meshes on their own nodes, all drawing accessor 0: ``count`` vertices with no
    bufferView (zeros), a few bytes of JSON each."""
    document = {
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": list(range(meshes))}],
        "nodes": [{"mesh": m} for m in range(meshes)],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]} for _ in range(meshes)],
        "accessors": [
            {"componentType": 5126, "type": "VEC3", "count": count, "min": [0, 0, 0], "max": [0, 0, 0]}
        ],
    }
    path = tmp_path / "shared.gltf"
    path.write_text(json.dumps(document))
    return path


def test_an_accessor_used_by_many_meshes_is_decoded_once(tmp_path: Path) -> None:
    """Each mesh decoded the accessor again (40 meshes on one 3M-vertex accessor: 47 s, 4.5 GB)."""
    from player.loaders.gltf import accessors, container

    document = container.load_document(_shared_accessor_file(tmp_path, 3, 30))
    first = accessors.read_accessor(document, 0, "test")
    assert accessors.read_accessor(document, 0, "test") is first and not first.flags.writeable
    assert len(load_gltf(_shared_accessor_file(tmp_path, 3, 30)).meshes) == 3


@pytest.mark.parametrize(
    ("module", "limit", "value", "file", "fragments"),
    [
        (
            "meshes",
            "MAX_DRAWN_VERTICES",
            50,
            "shared",
            ("meshes[1].primitives[0].attributes", "more than 50 vertices"),
        ),
        ("accessors", "MAX_SYNTHETIC_BYTES", 1000, "two", ("accessors[1].count", "limit 1000")),
        ("animation", "MAX_ANIMATION_KEYS", 3, "BoxAnimated", ("sampler", "more than 3 keys")),
        ("materials", "MAX_IMAGE_PIXELS", 1000, "Duck", ("images[0]", "more than 1000 pixels")),
        ("container", "MAX_NODES", 2, "BoxAnimated", ("nodes", "more than the 2 a file may have")),
    ],
)
def test_whole_file_budgets(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, module: str, limit: str, value: int, file: str, fragments
) -> None:
    """Limits on what a whole file makes, not on one accessor, image or channel at a time: a few
    kilobytes reusing one accessor, sampler or small PNG made gigabytes."""
    import importlib

    monkeypatch.setattr(importlib.import_module(f"player.loaders.gltf.{module}"), limit, value)
    if file == "shared":
        path = _shared_accessor_file(tmp_path, 2, 30)
    elif file == "two":
        path = _shared_accessor_file(tmp_path, 2, 30)
        document = json.loads(path.read_text())
        document["accessors"].append(dict(document["accessors"][0]))
        document["meshes"][1]["primitives"][0]["attributes"]["POSITION"] = 1
        path.write_text(json.dumps(document))
    else:
        path = next((SAMPLES / "gltf" / file / "glTF-Binary").glob("*.glb"))
    with pytest.raises(GltfFormatError) as caught:
        load_gltf(path)
    assert all(fragment in str(caught.value) for fragment in fragments), caught.value
