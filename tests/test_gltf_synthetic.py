"""The glTF reader on small hand-built files: accessor layouts, meshes, morph weights, names."""

from __future__ import annotations

import base64
import io
import json
import struct
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from PIL import Image

import player
from player.errors import GltfFormatError
from player.loaders.gltf import load_gltf
from player.loaders.gltf.accessors import read_accessor
from player.loaders.gltf.container import load_document
from player.loaders.gltf.loader import gltf_summary
from player.rendering.stage import Stage

BYTE, UBYTE, SHORT, USHORT, UINT, FLOAT = 5120, 5121, 5122, 5123, 5125, 5126


class Builder:
    """Builds a glTF document and its single buffer; writes .gltf (data URI) or .glb files."""

    def __init__(self) -> None:
        self.data = bytearray()
        self.json: dict[str, Any] = {"asset": {"version": "2.0"}, "bufferViews": [], "accessors": []}

    def view(self, raw: bytes, stride: int | None = None) -> int:
        self.data += b"\0" * (-len(self.data) % 4)
        view: dict[str, Any] = {"buffer": 0, "byteOffset": len(self.data), "byteLength": len(raw)}
        if stride is not None:
            view["byteStride"] = stride
        self.data += raw
        self.json["bufferViews"].append(view)
        return len(self.json["bufferViews"]) - 1

    def accessor(self, values: Any, component: int, kind: str, **fields: Any) -> int:
        """An accessor of its own tightly packed bufferView holding ``values`` (cast to the type)."""
        dtype = {BYTE: "<i1", UBYTE: "<u1", SHORT: "<i2", USHORT: "<u2", UINT: "<u4", FLOAT: "<f4"}[component]
        array = np.asarray(values, dtype=dtype)
        count = len(array)
        return self.raw_accessor(array.tobytes(), component, kind, count, **fields)

    def raw_accessor(self, raw: bytes, component: int, kind: str, count: int, **fields: Any) -> int:
        view = self.view(raw, fields.pop("stride", None))
        accessor = {"bufferView": view, "componentType": component, "type": kind, "count": count, **fields}
        self.json["accessors"].append(accessor)
        return len(self.json["accessors"]) - 1

    def write(self, path: Path) -> Path:
        document = json.loads(json.dumps(self.json))
        length = max(len(self.data), 4)
        data = bytes(self.data) + b"\0" * (length - len(self.data))
        if path.suffix == ".glb":
            document["buffers"] = [{"byteLength": length}]
            text = json.dumps(document).encode()
            text += b" " * (-len(text) % 4)
            data += b"\0" * (-len(data) % 4)
            chunks = (
                struct.pack("<II", len(text), 0x4E4F534A) + text + struct.pack("<II", len(data), 0x004E4942)
            )
            body = chunks + data
            path.write_bytes(struct.pack("<4sII", b"glTF", 2, 12 + len(body)) + body)
        else:
            uri = "data:application/octet-stream;base64," + base64.b64encode(data).decode()
            document["buffers"] = [{"byteLength": length, "uri": uri}]
            path.write_text(json.dumps(document))
        return path


def decode(tmp_path: Path, builder: Builder, index: int) -> np.ndarray:
    return read_accessor(load_document(builder.write(tmp_path / "a.gltf")), index, "test")


# -- accessors -----------------------------------------------------------------------------------
def test_normalized_integers(tmp_path: Path) -> None:
    builder = Builder()
    cases = [
        (BYTE, [-128, -127, 0, 127, 64], [-1.0, -1.0, 0.0, 1.0, 64 / 127]),
        (UBYTE, [0, 255, 51], [0.0, 1.0, 0.2]),
        (SHORT, [-32768, -32767, 32767, 100], [-1.0, -1.0, 1.0, 100 / 32767]),
        (USHORT, [0, 65535, 257], [0.0, 1.0, 257 / 65535]),
    ]
    indices = [builder.accessor(values, kind, "SCALAR", normalized=True) for kind, values, _ in cases]
    plain = builder.accessor([7, 65535], USHORT, "SCALAR")
    document = load_document(builder.write(tmp_path / "a.gltf"))
    for index, (_, _, expected) in zip(indices, cases, strict=True):
        result = read_accessor(document, index, "test")
        assert result.dtype == np.float64
        np.testing.assert_allclose(result[:, 0], expected, rtol=1e-15)
    integers = read_accessor(document, plain, "test")
    assert integers.dtype == np.uint16 and integers[:, 0].tolist() == [7, 65535]


def test_matrices_are_transposed_and_column_padding_skipped(tmp_path: Path) -> None:
    builder = Builder()
    pad = b"\xee\xee"
    # MAT2 of bytes: columns (1, 3) and (2, 4), each padded to 4 bytes.
    mat2 = builder.raw_accessor(bytes([1, 3]) + pad + bytes([2, 4]) + pad, UBYTE, "MAT2", 1)
    # MAT3 of shorts: columns of 6 bytes padded to 8.
    m3 = np.arange(1, 10).reshape(3, 3)
    raw3 = b"".join(struct.pack("<3h", *m3[:, c]) + pad for c in range(3))
    mat3 = builder.raw_accessor(raw3 * 2, SHORT, "MAT3", 2)
    m4 = np.arange(16.0).reshape(4, 4) + 0.5
    mat4 = builder.raw_accessor(m4.T.astype("<f4").tobytes(), FLOAT, "MAT4", 1)
    document = load_document(builder.write(tmp_path / "a.gltf"))
    np.testing.assert_array_equal(read_accessor(document, mat2, "t"), [[[1, 2], [3, 4]]])
    result3 = read_accessor(document, mat3, "t")
    assert result3.shape == (2, 3, 3)
    np.testing.assert_array_equal(result3, [m3, m3])
    np.testing.assert_array_equal(read_accessor(document, mat4, "t")[0], m4)


def test_interleaved_stride_and_offsets(tmp_path: Path) -> None:
    builder = Builder()
    positions = np.arange(12.0).reshape(4, 3)
    normals = -positions
    interleaved = np.hstack([positions, normals]).astype("<f4").tobytes()
    view = builder.view(interleaved, stride=24)
    builder.json["accessors"] += [
        {"bufferView": view, "componentType": FLOAT, "type": "VEC3", "count": 4},
        {"bufferView": view, "byteOffset": 12, "componentType": FLOAT, "type": "VEC3", "count": 4},
        {"bufferView": view, "byteOffset": 12, "componentType": FLOAT, "type": "VEC3", "count": 5},
    ]
    document = load_document(builder.write(tmp_path / "a.gltf"))
    np.testing.assert_array_equal(read_accessor(document, 0, "t"), positions)
    np.testing.assert_array_equal(read_accessor(document, 1, "t"), normals)
    with pytest.raises(GltfFormatError, match=r"accessors\[2\] \(bufferView 0\): range 12..120 runs past"):
        read_accessor(document, 2, "t")


def test_sparse_accessors(tmp_path: Path) -> None:
    builder = Builder()
    base = builder.accessor([1.0, 2.0, 3.0, 4.0, 5.0], FLOAT, "SCALAR")
    sparse_indices = builder.view(np.array([1, 3], dtype="<u1").tobytes())
    sparse_values = builder.view(np.array([10.0, 30.0], dtype="<f4").tobytes())
    sparse = {
        "count": 2,
        "indices": {"bufferView": sparse_indices, "componentType": UBYTE},
        "values": {"bufferView": sparse_values},
    }
    builder.json["accessors"][base]["sparse"] = sparse
    vec_values = builder.view(np.array([[7, 8], [9, 10]], dtype="<f4").tobytes())
    builder.json["accessors"].append(
        {
            "componentType": FLOAT,
            "type": "VEC2",
            "count": 4,
            "sparse": {**sparse, "values": {"bufferView": vec_values}},
        }
    )
    np.testing.assert_array_equal(decode(tmp_path, builder, base)[:, 0], [1, 10, 3, 30, 5])
    np.testing.assert_array_equal(decode(tmp_path, builder, 1), [[0, 0], [7, 8], [0, 0], [9, 10]])
    sparse["count"] = 6
    with pytest.raises(GltfFormatError, match=r"sparse.count: must be between 1 and 5"):
        decode(tmp_path, builder, base)
    sparse["count"] = 2
    builder.data[builder.json["bufferViews"][sparse_indices]["byteOffset"]] = 3
    with pytest.raises(GltfFormatError, match=r"sparse.indices: sparse indices must be strictly increasing"):
        decode(tmp_path, builder, base)


def test_accessor_without_buffer_view_is_zeros(tmp_path: Path) -> None:
    builder = Builder()
    builder.json["accessors"].append({"componentType": UBYTE, "type": "VEC3", "count": 2, "normalized": True})
    np.testing.assert_array_equal(decode(tmp_path, builder, 0), np.zeros((2, 3)))


# -- a whole model ---------------------------------------------------------------------------------
def triangle_model(builder: Builder, primitive: dict[str, Any] | None = None) -> None:
    """One node with a one-triangle mesh (positions only unless ``primitive`` adds fields)."""
    positions = builder.accessor([[0, 0, 0], [2, 0, 0], [0, 1, 0]], FLOAT, "VEC3")
    fields = dict(primitive or {})
    attributes = {"POSITION": positions, **fields.pop("attributes", {})}
    builder.json["meshes"] = [{"primitives": [{"attributes": attributes, **fields}]}]
    builder.json["nodes"] = [{"mesh": 0}]


def test_non_indexed_triangle_gets_computed_normals(tmp_path: Path) -> None:
    builder = Builder()
    triangle_model(builder)
    model = load_gltf(builder.write(tmp_path / "t.gltf"))
    mesh = model.meshes[0]
    assert mesh.indices.tolist() == [[0, 1, 2]] and mesh.indices.dtype == np.uint32
    np.testing.assert_array_equal(mesh.normals, [[0, 0, 1]] * 3)
    assert mesh.name == "mesh0" and model.node_meshes == {0: [0]} and model.skeleton.names == ("node0",)


def test_missing_normals_are_flat(tmp_path: Path) -> None:
    """glTF 2.0 §3.7.2.1: without NORMAL, flat normals. Vertex 0 is shared by a big triangle in
    the z = 0 plane and a small one in the x = 0 plane; each keeps its own face's normal, so the
    corners are split (with every attribute) instead of averaging the two."""
    builder = Builder()
    positions = [[0, 0, 0], [4, 0, 0], [0, 4, 0], [0, 1, 0], [0, 0, 1]]
    uvs = [[0, 0], [1, 0], [0, 1], [0.5, 0.5], [0.25, 0.75]]
    attributes = {
        "POSITION": builder.accessor(positions, FLOAT, "VEC3"),
        "TEXCOORD_0": builder.accessor(uvs, FLOAT, "VEC2"),
    }
    builder.json["meshes"] = [
        {
            "primitives": [
                {"attributes": attributes, "indices": builder.accessor([0, 1, 2, 0, 3, 4], UBYTE, "SCALAR")}
            ]
        }
    ]
    builder.json["nodes"] = [{"mesh": 0}]
    mesh = load_gltf(builder.write(tmp_path / "t.gltf")).meshes[0]
    corners = [0, 1, 2, 0, 3, 4]
    np.testing.assert_array_equal(mesh.positions, np.array(positions, dtype=np.float32)[corners])
    np.testing.assert_array_equal(mesh.uvs, np.array(uvs, dtype=np.float32)[corners])
    np.testing.assert_array_equal(mesh.normals, [[0, 0, 1]] * 3 + [[1, 0, 0]] * 3)
    assert mesh.indices.tolist() == [[0, 1, 2], [3, 4, 5]]


def test_strips_fans_and_skipped_points(tmp_path: Path) -> None:
    builder = Builder()
    positions = builder.accessor(np.random.default_rng(1).random((5, 3)), FLOAT, "VEC3")
    normals = builder.accessor([[0, 0, 1]] * 5, FLOAT, "VEC3")  # given: the vertices stay shared
    attributes = {"POSITION": positions, "NORMAL": normals}
    builder.json["meshes"] = [
        {
            "name": "shape",
            "primitives": [
                {"attributes": attributes, "mode": 5},
                {"attributes": attributes, "mode": 6},
                {"attributes": attributes, "mode": 0},
            ],
        }
    ]
    builder.json["nodes"] = [{"mesh": 0}]
    model = load_gltf(builder.write(tmp_path / "t.gltf"))
    strip, fan = model.meshes
    assert strip.indices.tolist() == [[0, 1, 2], [1, 3, 2], [2, 3, 4]]
    assert fan.indices.tolist() == [[1, 2, 0], [2, 3, 0], [3, 4, 0]]
    assert (strip.name, fan.name) == ("shape.0", "shape.1")
    assert model.node_meshes == {0: [0, 1]}
    assert model.info.primitives == 3 and model.info.skipped_primitives == (
        "meshes[0].primitives[2] (POINTS)",
    )


@pytest.mark.parametrize("mode", [5, 6])
@pytest.mark.parametrize("indexed", [False, True])
def test_strips_and_fans_of_fewer_than_three_vertices_are_refused(
    tmp_path: Path, mode: int, indexed: bool
) -> None:
    """They make no triangle: the empty index buffer failed in moderngl with a traceback."""
    builder = Builder()
    primitive: dict[str, Any] = {
        "attributes": {"POSITION": builder.accessor([[0, 0, 0], [1, 0, 0]], FLOAT, "VEC3")}
    }
    primitive["mode"] = mode
    if indexed:
        primitive["indices"] = builder.accessor([0, 1], USHORT, "SCALAR")
    builder.json["meshes"] = [{"primitives": [primitive]}]
    builder.json["nodes"] = [{"mesh": 0}]
    with pytest.raises(GltfFormatError, match=r"meshes\[0\]\.primitives\[0\].*count 2 makes no triangle"):
        load_gltf(builder.write(tmp_path / "t.gltf"))


def png(width: int, height: int) -> bytes:
    pixels = np.arange(width * height * 3, dtype=np.uint8).reshape(height, width, 3)
    stream = io.BytesIO()
    Image.fromarray(pixels, "RGB").save(stream, format="PNG")
    return stream.getvalue()


def textured_model(builder: Builder, image: dict[str, Any]) -> None:
    colors = builder.accessor([[255, 0, 51]] * 3, UBYTE, "VEC3", normalized=True)
    uv0 = builder.accessor([[0, 0], [65535, 0], [0, 65535]], USHORT, "VEC2", normalized=True)
    uv1 = builder.accessor([[0.5, 0.5]] * 3, FLOAT, "VEC2")
    triangle_model(
        builder,
        {"attributes": {"COLOR_0": colors, "TEXCOORD_0": uv0, "TEXCOORD_1": uv1}, "material": 0},
    )
    builder.json["materials"] = [
        {
            "pbrMetallicRoughness": {
                "baseColorFactor": [0.5, 0.25, 1.0, 1.0],
                "baseColorTexture": {"index": 0, "texCoord": 1},
            }
        }
    ]
    builder.json["textures"] = [{"source": 0}]
    builder.json["images"] = [image]


def test_colors_uvs_material_and_texture(tmp_path: Path) -> None:
    encoded = png(3, 2)
    builder = Builder()
    textured_model(builder, {"uri": "data:image/png;base64," + base64.b64encode(encoded).decode()})
    mesh = load_gltf(builder.write(tmp_path / "t.gltf")).meshes[0]
    np.testing.assert_allclose(mesh.colors, [[1, 0, 0.2, 1]] * 3, rtol=1e-6)
    assert mesh.colors.dtype == np.float32
    np.testing.assert_array_equal(mesh.uvs, [[0.5, 0.5]] * 3)
    assert mesh.base_color == (0.5, 0.25, 1.0, 1.0)
    expected = np.array(Image.open(io.BytesIO(encoded)).convert("RGBA"))
    assert mesh.texture.shape == (2, 3, 4)
    np.testing.assert_array_equal(mesh.texture, expected)
    # The same image stored in the GLB's binary chunk, and as a file next to the .gltf.
    glb = Builder()
    textured_model(glb, {"bufferView": glb.view(encoded), "mimeType": "image/png"})
    np.testing.assert_array_equal(load_gltf(glb.write(tmp_path / "t.glb")).meshes[0].texture, expected)
    (tmp_path / "pictures").mkdir()
    (tmp_path / "pictures" / "my image.png").write_bytes(encoded)
    external = Builder()
    textured_model(external, {"uri": "pictures/my%20image.png"})
    np.testing.assert_array_equal(load_gltf(external.write(tmp_path / "e.gltf")).meshes[0].texture, expected)


@pytest.mark.parametrize(
    "image, fragments",
    [
        ({"uri": "../secret.png"}, ("images[0].uri", "escapes")),
        ({"uri": "http://example.com/a.png"}, ("images[0].uri", "'http'")),
        ({"uri": "data:image/png;base64,AAAA"}, ("images[0]", "cannot decode the image")),
        ({"uri": "data:text/html;base64,AAAA"}, ("images[0].uri", "'text/html'")),
        ({}, ("images[0]", "exactly one of uri and bufferView")),
        ({"uri": "missing.png"}, ("images[0].uri", "no such file")),
    ],
)
def test_bad_images(tmp_path: Path, image: dict[str, Any], fragments: tuple[str, ...]) -> None:
    builder = Builder()
    textured_model(builder, image)
    with pytest.raises(player.PlayerError) as caught:
        load_gltf(builder.write(tmp_path / "t.gltf"))
    assert "t.gltf" in str(caught.value)
    for fragment in fragments:
        assert fragment in str(caught.value)


# -- morph target weights, rotation formats ----------------------------------------------------------
def weights_model(
    builder: Builder, interpolation: str, times: list[float], output: Any, **fields: Any
) -> None:
    triangle_model(builder)
    positions = builder.json["meshes"][0]["primitives"][0]["attributes"]["POSITION"]
    builder.json["meshes"][0]["primitives"][0]["targets"] = [{"POSITION": positions}, {"POSITION": positions}]
    builder.json["animations"] = [
        {
            "samplers": [
                {
                    "input": builder.accessor(times, FLOAT, "SCALAR"),
                    "output": builder.accessor(output, fields.pop("component", FLOAT), "SCALAR", **fields),
                    "interpolation": interpolation,
                }
            ],
            "channels": [{"sampler": 0, "target": {"node": 0, "path": "weights"}}],
        }
    ]


def sample(model: Any, path: str, t: np.ndarray) -> np.ndarray:
    return player.Sampler(model.clip(), len(t)).sample(t, mode="random").get("node0", path)


def test_linear_and_step_weights(tmp_path: Path) -> None:
    builder = Builder()
    weights_model(builder, "LINEAR", [0.0, 2.0], [0.0, 1.0, 1.0, 0.0])
    model = load_gltf(builder.write(tmp_path / "t.gltf"))
    t = np.array([-1.0, 0.0, 0.5, 1.0, 2.0, 3.0])
    np.testing.assert_allclose(
        sample(model, "weights", t), [[0, 1], [0, 1], [0.25, 0.75], [0.5, 0.5], [1, 0], [1, 0]], atol=1e-15
    )
    builder = Builder()
    weights_model(builder, "STEP", [0.0, 2.0], [0, 255, 255, 0], component=UBYTE, normalized=True)
    model = load_gltf(builder.write(tmp_path / "s.gltf"))
    np.testing.assert_array_equal(
        sample(model, "weights", t), [[0, 1], [0, 1], [0, 1], [0, 1], [1, 0], [1, 0]]
    )


def test_cubic_weights(tmp_path: Path) -> None:
    # Per key: in-tangents (2), values (2), out-tangents (2).
    output = [9, 9, 0.0, 1.0, 0.5, -1.0, 2.0, 0.0, 1.0, 0.0, 9, 9]
    builder = Builder()
    weights_model(builder, "CUBICSPLINE", [1.0, 3.0], output)
    model = load_gltf(builder.write(tmp_path / "t.gltf"))
    t = np.array([0.0, 1.0, 1.5, 2.0, 2.75, 3.0, 4.0])
    u = np.clip((t - 1.0) / 2.0, 0, 1)[:, None]
    v0, b0, v1, a1 = np.array([0.0, 1.0]), np.array([0.5, -1.0]), np.array([1.0, 0.0]), np.array([2.0, 0.0])
    expected = (
        (2 * u**3 - 3 * u**2 + 1) * v0
        + 2.0 * (u**3 - 2 * u**2 + u) * b0
        + (-2 * u**3 + 3 * u**2) * v1
        + 2.0 * (u**3 - u**2) * a1
    )
    np.testing.assert_allclose(sample(model, "weights", t), expected, atol=1e-12)


@pytest.mark.parametrize("where", ["mesh", "node", "animation"])
def test_morph_weights_that_move_vertices_beyond_float32_are_refused(tmp_path: Path, where: str) -> None:
    """The GPU morphs in float32: weights of 1e308 (or keyed at 3e38) made the mesh vanish, exit 0."""
    builder = Builder()
    weights_model(builder, "LINEAR", [0.0, 2.0], [0.0, 1.0, 3e38 if where == "animation" else 1.0, 0.0])
    if where == "mesh":
        builder.json["meshes"][0]["weights"] = [1e308, 0.0]
    elif where == "node":
        builder.json["nodes"][0]["weights"] = [0.0, 1e308]
    location = {
        "mesh": r"meshes\[0\]\.weights",
        "node": r"nodes\[0\]\.weights",
        "animation": r"weights of nodes\[0\]",
    }
    with pytest.raises(GltfFormatError, match=location[where] + ".*beyond the .* float32 drawing holds"):
        load_gltf(builder.write(tmp_path / "t.gltf"))
    builder.json.get("meshes")[0].pop("weights", None)
    builder.json["nodes"][0].pop("weights", None)
    if where != "animation":  # the same file with ordinary weights loads
        assert load_gltf(builder.write(tmp_path / "ok.gltf")).meshes


def test_clip_weights_that_move_vertices_beyond_float32_are_refused_on_stage(tmp_path: Path) -> None:
    """Weights from another clip (a clip file in a scene) were not checked: the mesh vanished."""
    builder = Builder()
    weights_model(builder, "LINEAR", [0.0, 2.0], [0.0, 1.0, 1.0, 0.0])
    model = load_gltf(builder.write(tmp_path / "t.gltf"))
    wide = player.Clip(
        "w", [player.Track("node0", "weights", player.Channel([0.0, 1.0], [[1e300, 0.0], [0.0, 0.0]]))]
    )
    with pytest.raises(player.InvalidArgumentError, match="clip 'w': node0/weights keys up to 1e\\+300 move"):
        Stage().add_character(model, [wide], positions=np.zeros((1, 3)))
    fine = player.Clip(
        "f", [player.Track("node0", "weights", player.Channel([0.0, 1.0], [[0.5, 0.0], [0.0, 1.0]]))]
    )
    Stage().add_character(model, [fine], positions=np.zeros((1, 3)))
    # Past the keys (linear extrapolation) the weights outgrow them: refused at the frame.
    growing = player.Channel([0.0, 1.0], [[0.0, 0.0], [1e38, 0.0]], post="linear")
    longer = player.Channel([0.0, 5.0], np.zeros((2, 3)))
    clip = player.Clip(
        "g", [player.Track("node0", "weights", growing), player.Track("node0", "translation", longer)]
    )
    character = Stage().add_character(model, [clip], positions=np.zeros((1, 3)))
    assert character.batches(0.5, "clip")[0].morph_weights is not None
    with pytest.raises(
        player.InvalidArgumentError, match=r"at t = 4 s the morph weights of mesh .* \(up to 4e\+38\)"
    ):
        character.batches(4.0, "clip")


def test_weights_need_morph_targets(tmp_path: Path) -> None:
    builder = Builder()
    weights_model(builder, "LINEAR", [0.0, 2.0], [0.0, 1.0, 1.0])
    with pytest.raises(GltfFormatError, match=r"sampler 0: output has 3 values, expected 2 keys × 1 × 2"):
        load_gltf(builder.write(tmp_path / "t.gltf"))
    del builder.json["meshes"][0]["primitives"][0]["targets"]
    with pytest.raises(GltfFormatError, match="no mesh with morph targets"):
        load_gltf(builder.write(tmp_path / "t.gltf"))


def test_normalized_short_rotations(tmp_path: Path) -> None:
    builder = Builder()
    triangle_model(builder)
    quaternions = np.array([[0, 0, 0, 32767], [0, 0, 23170, 23170]])
    builder.json["animations"] = [
        {
            "samplers": [
                {
                    "input": builder.accessor([0.0, 1.0], FLOAT, "SCALAR"),
                    "output": builder.accessor(quaternions, SHORT, "VEC4", normalized=True),
                }
            ],
            "channels": [
                {"sampler": 0, "target": {"node": 0, "path": "rotation"}},
                {"sampler": 0, "target": {"path": "rotation"}},
            ],
        }
    ]
    model = load_gltf(builder.write(tmp_path / "t.gltf"))
    assert len(model.clip().tracks) == 1  # the channel without a node is skipped
    half = sample(model, "rotation", np.array([0.5]))[0]
    angle = np.pi / 4
    np.testing.assert_allclose(half, [0, 0, np.sin(angle / 2), np.cos(angle / 2)], atol=1e-9)


def test_cubic_rotations_interpolate_the_stored_keys(tmp_path: Path) -> None:
    """Appendix C: CUBICSPLINE rotations are the Hermite over the keys as stored, normalized
    after; keys 0.76 % off unit length (the validator allows 0.769 %) had been normalized first,
    which put this 90° span's middle 0.36° off."""
    builder = Builder()
    triangle_model(builder)
    half = np.radians(90.0) / 2.0
    keys = np.array([[0, 0, 0, 1.0076], [0, 0, np.sin(half) * 0.9924, np.cos(half) * 0.9924]])
    output = np.zeros((6, 4))  # (in-tangent, value, out-tangent) per key, zero tangents
    output[[1, 4]] = keys
    builder.json["animations"] = [
        {
            "samplers": [
                {
                    "input": builder.accessor([0.0, 1.0], FLOAT, "SCALAR"),
                    "output": builder.accessor(output, FLOAT, "VEC4"),
                    "interpolation": "CUBICSPLINE",
                }
            ],
            "channels": [{"sampler": 0, "target": {"node": 0, "path": "rotation"}}],
        }
    ]
    model = load_gltf(builder.write(tmp_path / "t.gltf"))
    stored = keys.astype(np.float32).astype(np.float64)  # the accessor holds float32
    spec = (stored[0] + stored[1]) / 2.0  # h00 = h01 = 1/2 at u = 1/2
    np.testing.assert_allclose(
        sample(model, "rotation", np.array([0.5]))[0], spec / np.linalg.norm(spec), atol=1e-12
    )


def test_rest_translations_whose_chain_overflows_are_refused(tmp_path: Path) -> None:
    """Each finite, but the child's world translation overflows float64: sample --world printed
    Infinity and NaN (not JSON) and exited 0."""
    builder = Builder()
    builder.json["nodes"] = [{"translation": [1e308, 0, 0], "children": [1]}, {"translation": [1e308, 0, 0]}]
    with pytest.raises(GltfFormatError, match=r"nodes\[1\].*node 1 \('node1'\).*overflows float64"):
        load_gltf(builder.write(tmp_path / "t.gltf"))


# -- names and scenes ----------------------------------------------------------------------------------
def translation_model(builder: Builder, times: list[float], xs: list[float]) -> None:
    """The triangle node with one LINEAR translation channel keyed at ``times``."""
    triangle_model(builder)
    builder.json["animations"] = [
        {
            "samplers": [
                {
                    "input": builder.accessor(times, FLOAT, "SCALAR"),
                    "output": builder.accessor([[x, 0, 0] for x in xs], FLOAT, "VEC3"),
                }
            ],
            "channels": [{"sampler": 0, "target": {"node": 0, "path": "translation"}}],
        }
    ]


@pytest.mark.parametrize("loop", [None, "repeat", "clip"])
def test_a_crowd_walking_along_x_has_its_lanes_in_rows(tmp_path: Path, loop: str | None) -> None:
    """Lanes follow the clip's walk: along x they are the rows. Under repeat (a model's own
    clips' default) the stride was measured at the end, which wraps to the start: 0, so the
    columns were chosen and a row's walkers went at different speeds."""
    from player.rendering.scene_stage import crowd_stage

    builder = Builder()
    translation_model(builder, [0.0, 2.0], [0.0, 3.0])
    character = crowd_stage(builder.write(tmp_path / "w.gltf"), [], 9, seed=0, loop=loop).characters[0]
    rows = character.speeds.reshape(3, 3)
    assert np.all(rows == rows[:, :1]) and len(set(rows[:, 0])) == 3
    view = crowd_stage(builder.write(tmp_path / "w.gltf"), [], 1, seed=0, loop=loop, clips_in_turn=True)
    alone = view.characters[0]  # one model viewed: from its start, untinted, on the origin
    assert (alone.time_offsets.tolist(), alone.speeds.tolist()) == ([0.0], [1.0])
    np.testing.assert_array_equal(alone.positions, np.zeros((1, 3)))
    np.testing.assert_array_equal(alone.tints, np.ones((1, 4)))


def test_animation_time_starts_at_zero(tmp_path: Path) -> None:
    """Key times count from the animation's start: keys at 1 and 2 s make a 2 s clip that holds
    its first key until 1 s, and loops over [0, 2]."""
    builder = Builder()
    translation_model(builder, [1.0, 2.0], [0.0, 10.0])
    model = load_gltf(builder.write(tmp_path / "t.gltf"))
    clip = model.clip()
    assert (clip.start, clip.end, clip.duration) == (0.0, 2.0, 2.0)
    stage = Stage()
    stage.add_character(model, [clip], positions=np.zeros((1, 3)))
    for t, x in ((0.5, 0.0), (1.5, 5.0), (2.5, 0.0), (3.5, 5.0)):
        world, _, _ = stage.characters[0].pose(t, "repeat")
        assert world[0, 0, 0, 3] == pytest.approx(x), t
    assert gltf_summary(model)["animations"][0]["duration"] == 2.0


def test_negative_key_times_are_refused(tmp_path: Path) -> None:
    builder = Builder()
    translation_model(builder, [-1.0, 0.0, 1.0], [0.0, 1.0, 2.0])
    with pytest.raises(GltfFormatError, match=r"sampler 0 key 0: key time -1.0 is negative"):
        load_gltf(builder.write(tmp_path / "t.gltf"))


def test_unique_node_and_clip_names(tmp_path: Path) -> None:
    builder = Builder()
    triangle_model(builder)
    builder.json["nodes"] = [
        {"name": "a"},
        {"name": "a"},
        {},
        {"name": "node2"},
        {"name": ""},
        {"name": "a#1"},
        {"mesh": 0, "name": "a"},
    ]
    time = builder.accessor([0.0], FLOAT, "SCALAR")
    value = builder.accessor([[1.0, 2.0, 3.0]], FLOAT, "VEC3")

    def animation(name: str | None, node: int) -> dict[str, Any]:
        result: dict[str, Any] = {
            "samplers": [{"input": time, "output": value}],
            "channels": [{"sampler": 0, "target": {"node": node, "path": "translation"}}],
        }
        if name is not None:
            result["name"] = name
        return result

    builder.json["animations"] = [animation("walk", 1), animation("walk", 6), animation(None, 3)]
    model = load_gltf(builder.write(tmp_path / "t.gltf"))
    assert model.skeleton.names == ("a", "a#1#1", "node2", "node2#3", "node4", "a#1", "a#6")
    assert list(model.clips) == ["walk", "walk#1", "animation2"]
    assert model.clips["walk#1"].tracks[0].target == "a#6"
    assert model.clips["animation2"].tracks[0].target == "node2#3"


def test_nodes_outside_the_scene_are_roots(tmp_path: Path) -> None:
    builder = Builder()
    triangle_model(builder)
    builder.json["nodes"] = [{"children": [1]}, {"mesh": 0, "translation": [1, 2, 3]}, {"scale": [2, 2, 2]}]
    builder.json["scenes"] = [{"nodes": [2]}, {"nodes": [0]}]
    builder.json["scene"] = 1
    model = load_gltf(builder.write(tmp_path / "t.gltf"))
    assert model.skeleton.parents.tolist() == [-1, 0, -1]
    assert model.info.scene_roots == (0,)
    np.testing.assert_array_equal(model.skeleton.rest_world()[1][:3, 3], [1, 2, 3])


@pytest.mark.parametrize(
    ("scenes", "scene", "drawn"),
    [
        ([{"nodes": [0]}, {"nodes": [2]}], 1, [2, 3]),  # the chosen scene's nodes and their children
        ([{"nodes": [0]}, {"nodes": [2]}], None, [0, 1]),  # no "scene": scene 0
        (None, None, [0, 1, 2, 3, 4]),  # no scenes at all: a library, every node with a mesh
    ],
)
def test_only_the_default_scene_is_drawn(
    tmp_path: Path, scenes: list[dict[str, Any]] | None, scene: int | None, drawn: list[int]
) -> None:
    builder = Builder()
    triangle_model(builder)
    builder.json["nodes"] = [
        {"mesh": 0, "children": [1]},
        {"mesh": 0},
        {"mesh": 0, "children": [3]},
        {"mesh": 0},
        {"mesh": 0},
    ]
    builder.json.pop("scenes", None)
    builder.json.pop("scene", None)
    if scenes is not None:
        builder.json["scenes"] = scenes
    if scene is not None:
        builder.json["scene"] = scene
    model = load_gltf(builder.write(tmp_path / "t.gltf"))
    assert sorted(model.node_meshes) == drawn  # node 4 is in no scene


def test_empty_document(tmp_path: Path) -> None:
    path = tmp_path / "empty.gltf"
    path.write_text('{"asset": {"version": "2.1", "generator": "test"}}')
    model = load_gltf(path)
    assert model.skeleton.count == 0 and model.clips == {} and model.meshes == []
    assert model.info.scene_roots == ()
