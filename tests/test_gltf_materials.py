"""glTF material fields (alpha, sidedness, sampler, emission) and morph targets: synthetic files, samples."""

from __future__ import annotations

import base64
import io
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from PIL import Image

from player.errors import GltfFormatError
from player.loaders.gltf import load_gltf
from player.loaders.gltf.container import load_document

SAMPLES = Path(__file__).resolve().parents[1].parent / "shared" / "samples"
FLOAT, UINT, USHORT = 5126, 5125, 5123
CLAMP, MIRROR, REPEAT = 33071, 33648, 10497
NEAREST, LINEAR, LINEAR_MIPMAP_LINEAR = 9728, 9729, 9987
TRIANGLE = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], dtype=np.float32)


class Doc:
    """A one-buffer glTF document built in memory, written as .gltf with a data-URI buffer."""

    def __init__(self) -> None:
        self.data = bytearray()
        self.json: dict[str, Any] = {"asset": {"version": "2.0"}, "bufferViews": [], "accessors": []}

    def view(self, raw: bytes) -> int:
        self.data += b"\0" * (-len(self.data) % 4)
        self.json["bufferViews"].append({"buffer": 0, "byteOffset": len(self.data), "byteLength": len(raw)})
        self.data += raw
        return len(self.json["bufferViews"]) - 1

    def accessor(self, values: Any, component: int = FLOAT, kind: str = "VEC3") -> int:
        array = np.asarray(values, dtype={FLOAT: "<f4", UINT: "<u4", USHORT: "<u2"}[component])
        accessor = {"bufferView": self.view(array.tobytes()), "componentType": component, "type": kind}
        self.json["accessors"].append({**accessor, "count": len(array)})
        return len(self.json["accessors"]) - 1

    def sparse(self, count: int, indices: list[int], values: Any) -> int:
        """A FLOAT VEC3 accessor of zeros (no bufferView) with sparse substitutions."""
        sparse = {
            "count": len(indices),
            "indices": {"bufferView": self.view(np.array(indices, "<u2").tobytes()), "componentType": USHORT},
            "values": {"bufferView": self.view(np.asarray(values, "<f4").tobytes())},
        }
        self.json["accessors"].append(
            {"componentType": FLOAT, "type": "VEC3", "count": count, "sparse": sparse}
        )
        return len(self.json["accessors"]) - 1

    def primitive(self, **fields: Any) -> dict[str, Any]:
        return {"attributes": {"POSITION": self.accessor(TRIANGLE)}, **fields}

    def mesh(self, *primitives: dict[str, Any], **fields: Any) -> None:
        self.json.setdefault("meshes", []).append({"primitives": list(primitives), **fields})

    def write(self, path: Path) -> Path:
        document = json.loads(json.dumps(self.json))
        data = bytes(self.data) + b"\0" * (max(len(self.data), 4) - len(self.data))
        uri = "data:application/octet-stream;base64," + base64.b64encode(data).decode()
        document["buffers"] = [{"byteLength": len(data), "uri": uri}]
        path.write_text(json.dumps(document))
        return path


def load(tmp_path: Path, doc: Doc):
    return load_gltf(doc.write(tmp_path / "m.gltf"))


def textured(
    doc: Doc, material: dict[str, Any], sampler: dict[str, Any] | None, picture: Image.Image | None = None
) -> None:
    """A triangle with UVs, a PNG texture (2x2 unless ``picture``), ``material`` and (when given)
    a sampler."""
    png = io.BytesIO()
    picture = Image.new("RGBA", (2, 2), (10, 20, 30, 255)) if picture is None else picture
    picture.save(png, "PNG")
    doc.json["images"] = [{"bufferView": doc.view(png.getvalue()), "mimeType": "image/png"}]
    texture: dict[str, Any] = {"source": 0}
    if sampler is not None:
        doc.json["samplers"] = [sampler]
        texture["sampler"] = 0
    doc.json["textures"] = [texture]
    pbr = {"baseColorTexture": {"index": 0}}
    doc.json["materials"] = [{"pbrMetallicRoughness": pbr, **material}]
    uvs = doc.accessor([[0, 0], [1, 0], [0, 1]], kind="VEC2")
    primitive = doc.primitive(material=0)
    primitive["attributes"]["TEXCOORD_0"] = uvs
    doc.mesh(primitive)


def doc_with(doc: Doc, targets: list[dict[str, Any]], **fields: Any) -> Doc:
    doc.mesh(doc.primitive(targets=targets), **fields)
    return doc


# -- morph targets -------------------------------------------------------------------------------
def test_morph_targets_decoded_with_sparse_and_default_weights(tmp_path: Path) -> None:
    doc = Doc()
    dense_p = np.array([[0, 0, 1], [0, 0, 2], [0, 0, 3]], dtype=np.float32)
    dense_n = np.array([[0.5, 0, 0], [0, 0.5, 0], [0, 0, 0.5]], dtype=np.float32)
    sparse_values = np.array([[1, 2, 3]], dtype=np.float32)
    targets = [
        {"POSITION": doc.accessor(dense_p), "NORMAL": doc.accessor(dense_n)},
        {"POSITION": doc.sparse(3, [1], sparse_values), "NORMAL": doc.sparse(3, [2], [[0, 1, 0]])},
    ]
    doc.mesh(doc.primitive(targets=targets), weights=[0.25, 0.75])
    mesh = load(tmp_path, doc).meshes[0]
    assert mesh.morph_positions.dtype == np.float32 and mesh.morph_positions.shape == (2, 3, 3)
    np.testing.assert_array_equal(mesh.morph_positions[0], dense_p)
    np.testing.assert_array_equal(mesh.morph_positions[1], [[0, 0, 0], [1, 2, 3], [0, 0, 0]])
    assert mesh.morph_normals.dtype == np.float32
    np.testing.assert_array_equal(mesh.morph_normals[0], dense_n)
    np.testing.assert_array_equal(mesh.morph_normals[1], [[0, 0, 0], [0, 0, 0], [0, 1, 0]])
    assert mesh.morph_weights.dtype == np.float64
    np.testing.assert_array_equal(mesh.morph_weights, [0.25, 0.75])


def test_node_weights_override_the_mesh_weights_at_that_node(tmp_path: Path) -> None:
    doc = Doc()
    targets = [{"POSITION": doc.accessor(TRIANGLE)}, {"POSITION": doc.accessor(TRIANGLE * 2)}]
    doc.mesh(doc.primitive(targets=targets), weights=[0.25, 0.75])
    doc.json["nodes"] = [{"mesh": 0, "weights": [1, 0.5]}, {"mesh": 0}]
    doc.json["scenes"] = [{"nodes": [0, 1]}]
    model = load(tmp_path, doc)
    assert list(model.node_weights) == [0]
    assert model.node_weights[0].dtype == np.float64
    np.testing.assert_array_equal(model.node_weights[0], [1.0, 0.5])
    np.testing.assert_array_equal(model.meshes[0].morph_weights, [0.25, 0.75])  # the mesh keeps its own


@pytest.mark.parametrize(
    "node, targets, fragment",
    [
        ({"weights": [1.0, 0.5]}, 2, "nodes[0].weights: needs a mesh on the node"),
        ({"mesh": 0, "weights": [1.0]}, 2, "nodes[0].weights: has 1 entries, meshes[0] has 2 morph targets"),
        ({"mesh": 0, "weights": [1.0, "x"]}, 2, "nodes[0].weights[1]: expected a finite number"),
        ({"mesh": 0, "weights": [1.0]}, 0, "nodes[0].weights: given, but meshes[0] has no morph targets"),
        ({"mesh": 0, "weights": 3}, 2, "nodes[0].weights"),
    ],
    ids=["no-mesh", "count", "not-a-number", "no-targets", "not-a-list"],
)
def test_bad_node_weights_name_the_node(
    tmp_path: Path, node: dict[str, Any], targets: int, fragment: str
) -> None:
    doc = Doc()
    doc.mesh(doc.primitive(targets=[{"POSITION": doc.accessor(TRIANGLE)}] * targets))
    doc.json["nodes"] = [node]
    with pytest.raises(GltfFormatError) as caught:
        load(tmp_path, doc)
    message = str(caught.value)
    assert fragment in message and "m.gltf" in message and "\n" not in message, message


def test_weights_default_to_zero_and_normals_absent(tmp_path: Path) -> None:
    doc = Doc()
    doc.mesh(doc.primitive(targets=[{"POSITION": doc.accessor(TRIANGLE)}, {"TANGENT": 0}]))
    mesh = load(tmp_path, doc).meshes[0]
    assert mesh.morph_normals is None
    np.testing.assert_array_equal(mesh.morph_weights, [0.0, 0.0])
    np.testing.assert_array_equal(mesh.morph_positions[0], TRIANGLE)
    np.testing.assert_array_equal(mesh.morph_positions[1], np.zeros((3, 3)))


def test_target_without_normal_gets_zeros(tmp_path: Path) -> None:
    doc = Doc()
    normal = np.full((3, 3), 0.5, dtype=np.float32)
    targets = [{"POSITION": doc.accessor(TRIANGLE)}, {"NORMAL": doc.accessor(normal)}]
    mesh = load(tmp_path, doc_with(doc, targets)).meshes[0]
    np.testing.assert_array_equal(mesh.morph_normals[0], np.zeros((3, 3)))
    np.testing.assert_array_equal(mesh.morph_normals[1], normal)


def test_no_targets_means_no_morph_fields(tmp_path: Path) -> None:
    doc = Doc()
    doc.mesh(doc.primitive())
    mesh = load(tmp_path, doc).meshes[0]
    assert mesh.morph_positions is None and mesh.morph_normals is None and mesh.morph_weights is None


def test_target_count_must_match_across_primitives(tmp_path: Path) -> None:
    doc = Doc()
    one = doc.primitive(targets=[{"POSITION": doc.accessor(TRIANGLE)}])
    two = doc.primitive(targets=[{"POSITION": doc.accessor(TRIANGLE)}] * 2)
    doc.mesh(one, two)
    with pytest.raises(GltfFormatError) as caught:
        load(tmp_path, doc)
    assert caught.value.location == "meshes[0].primitives[1].targets"


@pytest.mark.parametrize("weights", [[1.0], [1.0, 0.0, 0.0]])
def test_weights_length_must_match_targets(tmp_path: Path, weights: list[float]) -> None:
    doc = Doc()
    doc_with(doc, [{"POSITION": doc.accessor(TRIANGLE)}] * 2, weights=weights)
    with pytest.raises(GltfFormatError) as caught:
        load(tmp_path, doc)
    assert caught.value.location == "meshes[0].weights"


def test_target_count_must_match_vertices(tmp_path: Path) -> None:
    doc = Doc()
    doc_with(doc, [{"POSITION": doc.accessor(TRIANGLE[:2])}])
    with pytest.raises(GltfFormatError) as caught:
        load(tmp_path, doc)
    assert caught.value.location == "meshes[0].primitives[0].targets[0].POSITION"


# -- materials -----------------------------------------------------------------------------------
def test_defaults_without_material(tmp_path: Path) -> None:
    doc = Doc()
    doc.mesh(doc.primitive())
    mesh = load(tmp_path, doc).meshes[0]
    assert (mesh.alpha_mode, mesh.alpha_cutoff, mesh.double_sided) == ("OPAQUE", 0.5, False)
    assert mesh.texture_wrap == (REPEAT, REPEAT) and mesh.texture_filter == (None, None)


@pytest.mark.parametrize(
    ("material", "expected"),
    [
        ({"alphaMode": "MASK", "alphaCutoff": 0.25}, ("MASK", 0.25, False)),
        ({"alphaMode": "BLEND", "doubleSided": True}, ("BLEND", 0.5, True)),
        ({"alphaMode": "MASK", "alphaCutoff": 0}, ("MASK", 0.0, False)),
    ],
)
def test_alpha_and_sidedness(tmp_path: Path, material: dict[str, Any], expected: tuple) -> None:
    doc = Doc()
    doc.json["materials"] = [material]
    doc.mesh(doc.primitive(material=0))
    mesh = load(tmp_path, doc).meshes[0]
    assert (mesh.alpha_mode, mesh.alpha_cutoff, mesh.double_sided) == expected
    assert isinstance(mesh.alpha_cutoff, float)


def test_sampler_enums_read(tmp_path: Path) -> None:
    doc = Doc()
    sampler = {"wrapS": CLAMP, "wrapT": MIRROR, "magFilter": NEAREST, "minFilter": LINEAR_MIPMAP_LINEAR}
    textured(doc, {"doubleSided": True}, sampler)
    mesh = load(tmp_path, doc).meshes[0]
    assert mesh.texture.shape == (2, 2, 4) and mesh.double_sided
    assert mesh.texture_wrap == (CLAMP, MIRROR)
    assert mesh.texture_filter == (NEAREST, LINEAR_MIPMAP_LINEAR)


@pytest.mark.parametrize("texcoord", [0, 1])
def test_texture_without_its_coordinates_is_refused(tmp_path: Path, texcoord: int) -> None:
    doc = Doc()
    textured(doc, {}, None)
    doc.json["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"]["texCoord"] = texcoord
    attributes = doc.json["meshes"][0]["primitives"][0]["attributes"]
    if texcoord == 0:
        del attributes["TEXCOORD_0"]
    with pytest.raises(
        GltfFormatError, match=rf"meshes\[0\]\.primitives\[0\]\.attributes: has no TEXCOORD_{texcoord}"
    ):
        load(tmp_path, doc)


def test_images_undecoded_keep_their_shape(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """``decode_images=False`` (``player info``): each texture is a read-only all-zero view of the
    image's shape, and Pillow reads only the header."""
    from PIL import ImageFile

    doc = Doc()
    textured(doc, {}, None, Image.new("RGB", (5, 3), (200, 100, 50)))
    path = doc.write(tmp_path / "m.gltf")
    decoded = load_gltf(path).meshes[0].texture
    assert decoded.shape == (3, 5, 4) and (decoded[..., 0] == 200).all()

    def refuse(*_: object) -> None:
        raise AssertionError("decoded")

    monkeypatch.setattr(ImageFile.ImageFile, "load", refuse)
    stand_in = load_gltf(path, decode_images=False).meshes[0].texture
    assert stand_in.shape == (3, 5, 4) and stand_in.dtype == np.uint8
    assert not stand_in.any() and not stand_in.flags.writeable and stand_in.strides[:2] == (0, 0)


def test_image_refusals_name_the_file_and_image_once(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The pixel budget's GltfFormatError was wrapped again as "cannot decode the image", so the
    file and image came twice (``m.gltf: images[0]: cannot decode the image: m.gltf: images[0]:
    ...``); an image Pillow cannot identify named its in-memory copy (``<_io.BytesIO object at
    0x...>``). Each now says the file and image once, loaded with or without decoding."""
    from player.loaders.gltf import materials

    doc = Doc()
    textured(doc, {}, None)  # a 2x2 PNG: 4 pixels
    path = doc.write(tmp_path / "m.gltf")
    monkeypatch.setattr(materials, "MAX_IMAGE_PIXELS", 3)
    for decode in (True, False):
        with pytest.raises(GltfFormatError) as caught:
            load_gltf(path, decode_images=decode)
        reason = "the file's images add up to more than 3 pixels"
        assert str(caught.value) == f"{path}: images[0]: {reason}"
        assert (caught.value.path, caught.value.location, caught.value.reason) == (
            str(path),
            "images[0]",
            reason,
        )
    monkeypatch.undo()
    doc.json["images"] = [{"bufferView": doc.view(b"not an image"), "mimeType": "image/png"}]
    path = doc.write(tmp_path / "junk.gltf")
    for decode in (True, False):
        with pytest.raises(GltfFormatError) as caught:
            load_gltf(path, decode_images=decode)
        assert (
            str(caught.value)
            == f"{path}: images[0]: cannot decode the image: not recognised as PNG, JPEG or WEBP"
        )
    png = io.BytesIO()
    Image.new("RGB", (64, 64), (1, 2, 3)).save(png, "PNG")
    doc.json["images"] = [{"bufferView": doc.view(png.getvalue()[:60]), "mimeType": "image/png"}]
    path = doc.write(tmp_path / "cut.gltf")  # the header whole, the pixels cut short
    with pytest.raises(GltfFormatError) as caught:
        load_gltf(path)
    assert str(caught.value) == f"{path}: images[0]: cannot decode the image: image file is truncated"


def test_sixteen_bit_grey_texture_keeps_its_levels(tmp_path: Path) -> None:
    # Pillow opens 16-bit grey PNGs as I;16; convert("RGBA") would clip every level above 255 to white.
    levels = np.array([[0, 32768], [65535, 1000]], dtype=np.uint16)
    doc = Doc()
    textured(doc, {}, None, Image.fromarray(levels))
    texture = load(tmp_path, doc).meshes[0].texture
    assert texture[..., 0].tolist() == [[0, 128], [255, 4]]
    assert (texture[..., 0] == texture[..., 2]).all() and (texture[..., 3] == 255).all()


def test_sixteen_bit_grey_transparent_level(tmp_path: Path) -> None:
    levels = np.array([[0, 32768], [65535, 1000]], dtype=np.uint16)
    picture = Image.fromarray(levels)
    picture.info["transparency"] = 1000  # written as the PNG's tRNS chunk
    doc = Doc()
    textured(doc, {}, None, picture)
    assert load(tmp_path, doc).meshes[0].texture[..., 3].tolist() == [[255, 255], [255, 0]]


@pytest.mark.parametrize("sampler", [None, {}])
def test_sampler_defaults(tmp_path: Path, sampler: dict[str, Any] | None) -> None:
    doc = Doc()
    textured(doc, {}, sampler)
    mesh = load(tmp_path, doc).meshes[0]
    assert mesh.texture_wrap == (REPEAT, REPEAT) and mesh.texture_filter == (None, None)


@pytest.mark.parametrize(
    ("sampler", "location"),
    [
        ({"wrapS": 1234}, "samplers[0].wrapS"),
        ({"wrapT": LINEAR}, "samplers[0].wrapT"),
        ({"magFilter": LINEAR_MIPMAP_LINEAR}, "samplers[0].magFilter"),
        ({"minFilter": REPEAT}, "samplers[0].minFilter"),
        ({"minFilter": "LINEAR"}, "samplers[0].minFilter"),
    ],
)
def test_bad_sampler_enum(tmp_path: Path, sampler: dict[str, Any], location: str) -> None:
    doc = Doc()
    textured(doc, {}, sampler)
    with pytest.raises(GltfFormatError) as caught:
        load(tmp_path, doc)
    assert caught.value.location == location


@pytest.mark.parametrize(
    ("material", "location"),
    [
        ({"alphaMode": "ADDITIVE"}, "materials[0].alphaMode"),
        ({"alphaMode": "mask"}, "materials[0].alphaMode"),
        ({"alphaCutoff": -0.1}, "materials[0].alphaCutoff"),
        ({"alphaCutoff": 1e400}, "materials[0].alphaCutoff"),
        ({"alphaCutoff": "0.5"}, "materials[0].alphaCutoff"),
        ({"doubleSided": 1}, "materials[0].doubleSided"),
    ],
)
def test_bad_material_fields(tmp_path: Path, material: dict[str, Any], location: str) -> None:
    doc = Doc()
    doc.json["materials"] = [material]
    doc.mesh(doc.primitive(material=0))
    path = doc.write(tmp_path / "m.gltf")
    if material.get("alphaCutoff") == 1e400:  # json.dumps writes Infinity, which the reader refuses
        path.write_text(path.read_text().replace("Infinity", "1e400"))
    with pytest.raises(GltfFormatError) as caught:
        load_gltf(path)
    assert caught.value.location == location


# -- samples -------------------------------------------------------------------------------------
def expected_material(path: Path) -> tuple[dict[str, Any], dict[str, Any]]:
    """The first material and the sampler of its base colour texture, as the file's JSON says."""
    root = load_document(path).root.data
    material = root["materials"][0]
    texture = root["textures"][material["pbrMetallicRoughness"]["baseColorTexture"]["index"]]
    return material, root["samplers"][texture["sampler"]] if "sampler" in texture else {}


@pytest.mark.parametrize("relative", ["AnimatedCube/glTF/AnimatedCube.gltf", "Duck/glTF-Binary/Duck.glb"])
def test_sample_materials(relative: str) -> None:
    path = SAMPLES / "gltf" / relative
    material, sampler = expected_material(path)
    for mesh in load_gltf(path).meshes:
        assert mesh.texture is not None
        assert mesh.alpha_mode == material.get("alphaMode", "OPAQUE")
        assert mesh.alpha_cutoff == material.get("alphaCutoff", 0.5)
        assert mesh.double_sided == material.get("doubleSided", False)
        assert mesh.texture_wrap == (sampler.get("wrapS", REPEAT), sampler.get("wrapT", REPEAT))
        assert mesh.texture_filter == (sampler.get("magFilter"), sampler.get("minFilter"))
        assert mesh.morph_positions is None and mesh.morph_weights is None


def test_duck_sampler_is_linear_mipmapped() -> None:
    mesh = load_gltf(SAMPLES / "gltf" / "Duck" / "glTF-Binary" / "Duck.glb").meshes[0]
    assert mesh.texture_filter == (LINEAR, 9986) and mesh.texture_wrap == (REPEAT, REPEAT)


@pytest.mark.parametrize("relative", ["glTF/Box.gltf", "glTF-Binary/Box.glb"])
def test_box_defaults(relative: str) -> None:
    path = SAMPLES / "gltf" / "Box" / relative
    material = load_document(path).root.data["materials"][0]
    assert "alphaMode" not in material and "doubleSided" not in material
    for mesh in load_gltf(path).meshes:
        assert (mesh.alpha_mode, mesh.alpha_cutoff, mesh.double_sided) == ("OPAQUE", 0.5, False)
        assert mesh.texture is None and mesh.texture_wrap == (REPEAT, REPEAT)
        assert mesh.texture_filter == (None, None) and mesh.morph_positions is None


# -- KHR_texture_transform -----------------------------------------------------------------------
def spec_uv_transform(offset: list[float], rotation: float, scale: list[float]) -> np.ndarray:
    """The extension's GLSL, word for word: GLSL's mat3(...) fills columns, then
    ``translation * rotation * scale``; returns the 3 × 3 matrix that maps (u, v, 1)."""

    def mat3(*entries: float) -> np.ndarray:
        return np.array(entries, dtype=np.float64).reshape(3, 3).T  # column-major

    c, s = np.cos(rotation), np.sin(rotation)
    translation = mat3(1, 0, 0, 0, 1, 0, offset[0], offset[1], 1)
    turn = mat3(c, -s, 0, s, c, 0, 0, 0, 1)
    scaling = mat3(scale[0], 0, 0, 0, scale[1], 0, 0, 0, 1)
    return translation @ turn @ scaling


@pytest.mark.parametrize(
    "extension",
    [
        {"offset": [0.25, -0.5]},
        {"scale": [2.0, -1.0]},
        {"rotation": 0.7},
        {"offset": [0, 1], "rotation": 1.57079632679, "scale": [0.5, 0.5]},  # the spec's example
        {"offset": [3, 4], "rotation": -2.5, "scale": [0.25, 8.0]},
    ],
)
def test_khr_texture_transform_maps_the_uvs_as_the_extension_says(tmp_path: Path, extension: dict) -> None:
    """The base colour texture's KHR_texture_transform had been ignored: the UVs are now the
    extension's (translation · rotation · scale) · (u, v, 1), as its GLSL computes them."""
    doc = Doc()
    textured(doc, {}, None)
    info = doc.json["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"]
    info["extensions"] = {"KHR_texture_transform": extension}
    doc.json["extensionsUsed"] = ["KHR_texture_transform"]
    mesh = load(tmp_path, doc).meshes[0]
    matrix = spec_uv_transform(
        extension.get("offset", [0, 0]), extension.get("rotation", 0.0), extension.get("scale", [1, 1])
    )
    uvs = np.array([[0, 0, 1], [1, 0, 1], [0, 1, 1]], dtype=np.float64) @ matrix.T
    np.testing.assert_allclose(mesh.uvs, uvs[:, :2], atol=1e-6)


def test_khr_texture_transform_names_the_set_it_reads_and_may_be_required(tmp_path: Path) -> None:
    """Its ``texCoord`` replaces the textureInfo's; listed in extensionsRequired the file loads
    (it had been refused as unsupported)."""
    doc = Doc()
    textured(doc, {}, None)
    primitive = doc.json["meshes"][0]["primitives"][0]
    primitive["attributes"]["TEXCOORD_1"] = doc.accessor([[0.5, 0.5], [0.75, 0.5], [0.5, 0.75]], kind="VEC2")
    info = doc.json["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"]
    info["extensions"] = {"KHR_texture_transform": {"texCoord": 1, "scale": [2, 2]}}
    doc.json["extensionsUsed"] = doc.json["extensionsRequired"] = ["KHR_texture_transform"]
    mesh = load(tmp_path, doc).meshes[0]
    np.testing.assert_allclose(mesh.uvs, [[1.0, 1.0], [1.5, 1.0], [1.0, 1.5]])


@pytest.mark.parametrize(
    ("extension", "where", "says"),
    [
        ({"offset": [1]}, "KHR_texture_transform.offset", "expected 2 numbers"),
        ({"rotation": "half"}, "KHR_texture_transform.rotation", "expected a finite number"),
        ({"scale": [1, True]}, "KHR_texture_transform.scale[1]", "expected a finite number"),
        ({"texCoord": -1}, "KHR_texture_transform.texCoord", "at least 0"),
        ({"scale": [1e300, 1e300], "offset": [1e300, 0]}, "KHR_texture_transform", "beyond float32"),
    ],
)
def test_bad_khr_texture_transform_is_refused(tmp_path: Path, extension: dict, where: str, says: str) -> None:
    doc = Doc()
    textured(doc, {}, None)
    doc.json["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"]["extensions"] = {
        "KHR_texture_transform": extension
    }
    with pytest.raises(GltfFormatError, match=r"m\.gltf") as failure:
        load(tmp_path, doc)
    assert where in str(failure.value) and says in str(failure.value), str(failure.value)


def test_khr_texture_transform_is_drawn(tmp_path: Path) -> None:
    """Rendered for real: a triangle over the red, green and blue texels of a 2 × 2 texture
    (NEAREST) shows the three; with the spec's example transform (the lower left quadrant,
    turned) it is blue all over, as a viewer that honours the extension draws it."""
    from player.apps.cli import main

    counts = {}
    for transform in (None, {"offset": [0, 1], "rotation": 1.57079632679, "scale": [0.5, 0.5]}):
        doc = Doc()
        picture = Image.new("RGBA", (2, 2))
        picture.putdata([(255, 0, 0, 255), (0, 255, 0, 255), (0, 0, 255, 255), (0, 0, 0, 255)])
        textured(doc, {"doubleSided": True}, {"magFilter": NEAREST, "minFilter": NEAREST}, picture)
        if transform is not None:
            info = doc.json["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"]
            info["extensions"] = {"KHR_texture_transform": transform}
        doc.json["nodes"] = [{"mesh": 0}]
        png = tmp_path / f"{transform is None}.png"
        assert (
            main(["render", str(doc.write(tmp_path / "t.gltf")), "--size", "160x120", "--out", str(png)]) == 0
        )
        image = np.asarray(Image.open(png).convert("RGB")).astype(int)
        counts[transform is None] = [
            int(((image[..., k] > 2 * np.delete(image, k, axis=2).max(axis=2)) & (image[..., k] > 60)).sum())
            for k in range(3)
        ]
    red, green, blue = counts[True]
    assert min(red, green, blue) > 300, counts  # untransformed: the three texels
    red, green, blue = counts[False]
    assert green == 0 and red < 0.02 * blue and blue > 2000, counts  # a few red pixels on the edge


# -- emission: emissiveFactor, emissiveTexture, KHR_materials_emissive_strength ------------------
QUAD = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], dtype=np.float32)
QUAD_UVS = [[0, 1], [1, 1], [1, 0], [0, 0]]  # glTF's UV origin is the top left
#: Four texels (NEAREST): top left, top right, bottom left, bottom right of the picture.
TEXELS = [(255, 0, 0, 255), (0, 255, 0, 255), (0, 0, 255, 255), (200, 100, 50, 255)]


def png_image(doc: Doc, picture: Image.Image) -> int:
    """``picture`` as a PNG image of ``doc`` (in its buffer); its index."""
    png = io.BytesIO()
    picture.save(png, "PNG")
    images = doc.json.setdefault("images", [])
    images.append({"bufferView": doc.view(png.getvalue()), "mimeType": "image/png"})
    return len(images) - 1


def checker(texels: list[tuple[int, int, int, int]] = TEXELS) -> Image.Image:
    """A 2 × 2 RGBA picture of ``texels`` (rows top first)."""
    picture = Image.new("RGBA", (2, 2))
    picture.putdata(texels)
    return picture


def emissive_quad(
    material: dict[str, Any],
    emissive_picture: Image.Image | None = None,
    uvs: dict[str, Any] | None = None,
    base_picture: Image.Image | None = None,
) -> Doc:
    """A double-sided quad facing +z over [-1, 1]² (its TEXCOORD_0 the picture's corners, plus
    any ``uvs`` sets given: name → (4, 2) values) with ``material``; ``emissive_picture`` (NEAREST)
    becomes texture 0, which the material's ``emissiveTexture`` may name, ``base_picture`` the
    base colour texture (texture 1)."""
    doc = Doc()
    doc.json["samplers"] = [{"magFilter": NEAREST, "minFilter": NEAREST}]
    doc.json["textures"] = []
    for picture in (emissive_picture, base_picture):
        if picture is not None:
            doc.json["textures"].append({"source": png_image(doc, picture), "sampler": 0})
    attributes = {"POSITION": doc.accessor(QUAD), "TEXCOORD_0": doc.accessor(QUAD_UVS, kind="VEC2")}
    for name, values in (uvs or {}).items():
        attributes[name] = doc.accessor(values, kind="VEC2")
    indices = doc.accessor(np.array([0, 1, 2, 0, 2, 3]), component=UINT, kind="SCALAR")
    doc.json["materials"] = [{"doubleSided": True, **material}]
    doc.mesh({"attributes": attributes, "indices": indices, "material": 0})
    doc.json["nodes"] = [{"mesh": 0}]
    return doc


def drawn(model: Any, lights: tuple = (), gpu_animation: bool = False, time: float = 0.0) -> np.ndarray:
    """``model`` rendered for real (EGL, no MSAA) on black without a ground, under ``lights``
    (none: only emitted light shows), seen from +z: (120, 120, 3) uint8 sRGB."""
    from player.apps.render import render_images
    from player.rendering.stage import Environment, Stage

    stage = Stage(environment=Environment(background=(0, 0, 0), lights=lights, ground_pattern=None))
    stage.add_character(model, list(model.clips.values())[:1], positions=np.zeros((1, 3)))
    return next(render_images(stage, np.array([time]), (120, 120), 0, gpu_animation=gpu_animation))


def quad_pixels(image: np.ndarray) -> dict[str, np.ndarray]:
    """The quad's four quarters at their centres (the camera frames it about the middle)."""
    size = image.shape[0]
    near, far = size * 3 // 8, size * 5 // 8
    return {
        "top left": image[near, near],
        "top right": image[near, far],
        "bottom left": image[far, near],
        "bottom right": image[far, far],
    }


def encoded(light: tuple[float, float, float]) -> np.ndarray:
    """Linear RGB as the renderer writes it: sRGB-encoded bytes."""
    from player.maths.colour import linear_to_srgb

    return np.round(linear_to_srgb(np.clip(np.array(light), 0.0, 1.0)) * 255.0)


BLACK = {"pbrMetallicRoughness": {"baseColorFactor": [0, 0, 0, 1]}}


def test_emission_defaults_to_none(tmp_path: Path) -> None:
    """No material, and a material without emissive fields, emit nothing (glTF's default
    emissiveFactor is black)."""
    doc = emissive_quad({})
    bare = Doc()
    bare.mesh(bare.primitive())
    for mesh in (load(tmp_path, doc).meshes[0], load(tmp_path, bare).meshes[0]):
        assert mesh.emissive == (0.0, 0.0, 0.0)
        assert mesh.emissive_texture is None and mesh.emissive_uvs is None


def test_emissive_factor_and_strength_are_read_and_the_extension_may_be_required(tmp_path: Path) -> None:
    """``emissiveStrength`` multiplies ``emissiveFactor`` (they had been ignored); a file that lists
    KHR_materials_emissive_strength in extensionsRequired loads (it had been refused)."""
    doc = emissive_quad(
        {
            "emissiveFactor": [0.5, 0.25, 1],
            "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": 4}},
        }
    )
    doc.json["extensionsUsed"] = doc.json["extensionsRequired"] = ["KHR_materials_emissive_strength"]
    mesh = load(tmp_path, doc).meshes[0]
    assert mesh.emissive == (2.0, 1.0, 4.0)
    assert mesh.emissive_texture is None
    doc.json["materials"][0]["extensions"]["KHR_materials_emissive_strength"] = {}  # strength 1
    assert load(tmp_path, doc).meshes[0].emissive == (0.5, 0.25, 1.0)


def test_emissive_texture_reads_its_own_set_transform_and_sampler(tmp_path: Path) -> None:
    """The emissive texture is decoded like the base colour one, with its texture's sampler; it
    reads the ``uvs`` where it has the base colour texture's set and transform, else its own
    ``emissive_uvs`` (its ``texCoord``, KHR_texture_transform's set and map)."""
    second = [[0.5, 0.5], [0.75, 0.5], [0.75, 0.75], [0.5, 0.75]]
    material = {"emissiveFactor": [1, 1, 1], "emissiveTexture": {"index": 0}}
    doc = emissive_quad(material, checker(), {"TEXCOORD_1": second}, base_picture=checker())
    doc.json["samplers"].append({"wrapS": CLAMP, "wrapT": MIRROR, "magFilter": LINEAR})
    doc.json["textures"][0]["sampler"] = 1
    doc.json["materials"][0]["pbrMetallicRoughness"] = {"baseColorTexture": {"index": 1}}
    mesh = load(tmp_path, doc).meshes[0]
    assert mesh.emissive_texture.shape == (2, 2, 4) and mesh.emissive_uvs is None  # shares the uvs
    assert mesh.emissive_texture[0, 1].tolist() == [0, 255, 0, 255]
    assert mesh.emissive_wrap == (CLAMP, MIRROR) and mesh.emissive_filter == (LINEAR, None)
    assert mesh.texture_wrap == (REPEAT, REPEAT) and mesh.texture_filter == (NEAREST, NEAREST)
    info = doc.json["materials"][0]["emissiveTexture"]
    info["texCoord"] = 1
    corners = [0, 1, 2, 0, 2, 3]  # without normals every triangle has its own corners: so do they
    mesh = load(tmp_path, doc).meshes[0]
    np.testing.assert_array_equal(mesh.emissive_uvs, np.array(second)[corners])
    np.testing.assert_array_equal(mesh.uvs, np.array(QUAD_UVS)[corners])
    info["extensions"] = {"KHR_texture_transform": {"texCoord": 0, "offset": [0.5, 0], "scale": [2, 2]}}
    mesh = load(tmp_path, doc).meshes[0]  # the extension's set replaces texCoord
    np.testing.assert_allclose(mesh.emissive_uvs, np.array(QUAD_UVS)[corners] * 2 + [0.5, 0])
    np.testing.assert_array_equal(mesh.uvs, np.array(QUAD_UVS)[corners])


@pytest.mark.parametrize(
    ("material", "where", "says"),
    [
        ({"emissiveFactor": [1.5, 0, 0]}, "materials[0].emissiveFactor[0]", "between 0 and 1, got 1.5"),
        ({"emissiveFactor": [0, -0.25, 0]}, "materials[0].emissiveFactor[1]", "between 0 and 1"),
        ({"emissiveFactor": [1, 1]}, "materials[0].emissiveFactor", "expected 3 numbers, got 2"),
        ({"emissiveFactor": [0, "1", 0]}, "materials[0].emissiveFactor[1]", "expected a finite number"),
        ({"emissiveFactor": [0, 0, 1e400]}, "materials[0].emissiveFactor[2]", "expected a finite number"),
        ({"emissiveFactor": 1}, "materials[0].emissiveFactor", "expected a list"),
        (
            {"extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": -1}}},
            "materials[0].extensions.KHR_materials_emissive_strength.emissiveStrength",
            "must be a number >= 0",
        ),
        (
            {"extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": 1e39}}},
            "KHR_materials_emissive_strength.emissiveStrength",
            "float32 holds",
        ),
        (
            {"extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": 1e400}}},
            "KHR_materials_emissive_strength.emissiveStrength",
            "expected a finite number",
        ),
        (
            {"extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": "2"}}},
            "KHR_materials_emissive_strength.emissiveStrength",
            "expected a finite number",
        ),
        (
            {"extensions": {"KHR_materials_emissive_strength": 2}},
            "materials[0].extensions.KHR_materials_emissive_strength",
            "expected an object",
        ),
        ({"emissiveTexture": {"index": 7}}, "materials[0].emissiveTexture.index", "out of range"),
        ({"emissiveTexture": {}}, "materials[0].emissiveTexture.index", "missing required field"),
        (
            {"emissiveTexture": {"index": 0, "texCoord": -1}},
            "materials[0].emissiveTexture.texCoord",
            "at least 0",
        ),
        (
            {"emissiveTexture": {"index": 0, "texCoord": 0.5}},
            "emissiveTexture.texCoord",
            "expected an integer",
        ),
        (
            {"emissiveTexture": {"index": 0, "texCoord": 2}},
            "meshes[0].primitives[0].attributes",
            "has no TEXCOORD_2, which its material's emissiveTexture reads (texCoord 2)",
        ),
        (
            {"emissiveTexture": {"index": 0, "extensions": {"KHR_texture_transform": {"scale": [1]}}}},
            "materials[0].emissiveTexture.extensions.KHR_texture_transform.scale",
            "expected 2 numbers",
        ),
        (
            {
                "emissiveTexture": {
                    "index": 0,
                    "extensions": {"KHR_texture_transform": {"scale": [1e300, 1e300], "offset": [1e300, 0]}},
                }
            },
            "materials[0].emissiveTexture.extensions.KHR_texture_transform",
            "beyond float32",
        ),
        ({"emissiveTexture": "0"}, "materials[0].emissiveTexture", "expected an object"),
    ],
    ids=lambda value: value if isinstance(value, str) and value.startswith(("materials", "meshes")) else None,
)
def test_bad_emission_is_refused_naming_the_file_and_field(
    tmp_path: Path, material: dict[str, Any], where: str, says: str
) -> None:
    """Each bad emissive value raises GltfFormatError naming the file, the JSON field and why,
    as the base colour fields do."""
    doc = emissive_quad(material, checker())
    path = doc.write(tmp_path / "m.gltf")
    path.write_text(path.read_text().replace("Infinity", "1e400"))  # json.dumps wrote 1e400 so
    with pytest.raises(GltfFormatError) as caught:
        load_gltf(path)
    message = str(caught.value)
    assert message.startswith(f"{path}: ") and where in message and says in message, message


def test_a_nan_emissive_strength_is_refused(tmp_path: Path) -> None:
    """JSON has no NaN: the literal (which Python's json would take) is refused by the strict
    JSON reader, naming the file, before any field is read (so not the field)."""
    doc = emissive_quad({"extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": 7}}})
    path = doc.write(tmp_path / "m.gltf")
    path.write_text(path.read_text().replace('"emissiveStrength": 7', '"emissiveStrength": NaN'))
    with pytest.raises(GltfFormatError, match=r"m\.gltf: invalid JSON: NaN is not a valid JSON number"):
        load_gltf(path)


def test_emission_is_drawn_unlit_in_srgb(tmp_path: Path) -> None:
    """Rendered for real: a black quad with no light at all shows its emissive factor × strength,
    sRGB-encoded as the pipeline writes (it had drawn black: the fields were ignored)."""
    factor = (1.0, 0.5, 0.25)
    image = drawn(load(tmp_path, emissive_quad({**BLACK, "emissiveFactor": list(factor)})))
    for name, pixel in quad_pixels(image).items():
        assert np.abs(pixel - encoded(factor)).max() <= 1, (name, pixel, encoded(factor))
    assert image[0, 0].tolist() == [0, 0, 0]  # the background stays black
    strength = {"extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": 0.5}}}
    image = drawn(load(tmp_path, emissive_quad({**BLACK, "emissiveFactor": list(factor), **strength})))
    half = tuple(0.5 * c for c in factor)
    assert np.abs(quad_pixels(image)["top left"] - encoded(half)).max() <= 1
    strength["extensions"]["KHR_materials_emissive_strength"]["emissiveStrength"] = 0
    image = drawn(load(tmp_path, emissive_quad({**BLACK, "emissiveFactor": list(factor), **strength})))
    assert not image.any()  # strength 0: nothing emitted, nothing lit


def test_emission_is_added_after_lighting(tmp_path: Path) -> None:
    """Under a light the emitted light adds to the lit colour in linear light; the light does not
    change it (lit (grey) + emitted (red), then sRGB-encoded; the light alone gives the grey)."""
    from player.maths.colour import srgb_to_linear
    from player.rendering.stage import Light

    lights = (
        Light("directional", np.array([0.5, 0.5, 0.5]), np.array([0.0, 0.0, -1.0])),
        Light("ambient", np.full(3, 0.1)),
    )
    grey = {"pbrMetallicRoughness": {"baseColorFactor": [0.3, 0.3, 0.3, 1]}}
    lit = quad_pixels(drawn(load(tmp_path, emissive_quad(grey)), lights))["top left"]
    glowing = quad_pixels(
        drawn(load(tmp_path, emissive_quad({**grey, "emissiveFactor": [0.4, 0, 0]})), lights)
    )
    expected = encoded(tuple(srgb_to_linear(lit / 255.0) + np.array([0.4, 0.0, 0.0])))
    assert lit[0] == lit[1] == lit[2] and 40 < lit[0] < 200, lit
    assert np.abs(glowing["top left"] - expected).max() <= 1, (glowing["top left"], expected)


def test_emissive_texture_is_drawn_with_its_uvs_and_transform(tmp_path: Path) -> None:
    """Rendered for real: a black quad's emissive texture shows its texels (sRGB-decoded, times
    the factor, encoded again: the same bytes); with KHR_texture_transform (the spec's example:
    the lower left texel, turned) it is blue all over; read through a set of its own beside a
    base colour texture on TEXCOORD_0 (the EMISSIVE_UV program), the texel that set names."""
    material = {**BLACK, "emissiveFactor": [1, 1, 1], "emissiveTexture": {"index": 0}}
    pixels = quad_pixels(drawn(load(tmp_path, emissive_quad(material, checker()))))
    for (name, pixel), texel in zip(pixels.items(), TEXELS, strict=True):
        assert np.abs(pixel - texel[:3]).max() <= 1, (name, pixel, texel)
    material["emissiveFactor"] = [1, 0.5, 1]  # the factor multiplies the texel (in linear light)
    pixel = quad_pixels(drawn(load(tmp_path, emissive_quad(material, checker()))))["bottom right"]
    from player.maths.colour import srgb_to_linear

    expected = encoded(tuple(srgb_to_linear(np.array(TEXELS[3][:3]) / 255.0) * [1, 0.5, 1]))
    assert np.abs(pixel - expected).max() <= 1, (pixel, expected)
    material["emissiveFactor"] = [1, 1, 1]
    spec_example = {"offset": [0, 1], "rotation": 1.57079632679, "scale": [0.5, 0.5]}
    material["emissiveTexture"] = {"index": 0, "extensions": {"KHR_texture_transform": spec_example}}
    image = drawn(load(tmp_path, emissive_quad(material, checker())))
    for name, pixel in quad_pixels(image).items():
        assert pixel.tolist() == [0, 0, 255], (name, pixel)
    material["emissiveTexture"] = {"index": 0, "texCoord": 1}
    base = {"baseColorTexture": {"index": 1}, "baseColorFactor": [0, 0, 0, 1]}
    second = [[0.75, 0.25]] * 4  # the top right texel everywhere
    doc = emissive_quad(
        {**material, "pbrMetallicRoughness": base}, checker(), {"TEXCOORD_1": second}, checker()
    )
    mesh = load(tmp_path, doc).meshes[0]
    assert mesh.texture is not None and mesh.emissive_uvs is not None
    for name, pixel in quad_pixels(drawn(load(tmp_path, doc))).items():
        assert pixel.tolist() == [0, 255, 0], (name, pixel)


def cesium_man(tmp_path: Path, material: dict[str, Any] | None) -> Any:
    """The CesiumMan sample (skinned, its texture in a data URI) with ``material``'s fields set
    on its one material (a copy of its JSON in ``tmp_path``; None: the file as it is)."""
    source = SAMPLES / "gltf" / "CesiumMan" / "glTF-Embedded" / "CesiumMan.gltf"
    if material is None:
        return load_gltf(source)
    document = json.loads(source.read_text())
    document["materials"][0].update(material)
    path = tmp_path / "CesiumMan.gltf"
    path.write_text(json.dumps(document))
    return load_gltf(path)


@pytest.mark.parametrize("gpu_animation", [False, True], ids=["cpu-animation", "gpu-animation"])
def test_a_skinned_sample_glows_on_both_animation_paths(tmp_path: Path, gpu_animation: bool) -> None:
    """CesiumMan's material lists an emissiveFactor of black, drawn as the file without it; made
    green (skinned.vert, mesh.frag), it shows green where the man stands with no light; with its
    own texture as the emissive one through a transform that reads one texel (the skinned
    EMISSIVE_UV program), that texel's colour: on the CPU and on the GPU-animated path alike."""
    stock = cesium_man(tmp_path, None)
    assert stock.meshes[0].emissive == (0.0, 0.0, 0.0)
    lights = drawn(cesium_man(tmp_path, None), stock_lights(), gpu_animation, 0.5)
    document = json.loads((SAMPLES / "gltf" / "CesiumMan" / "glTF-Embedded" / "CesiumMan.gltf").read_text())
    del document["materials"][0]["emissiveFactor"]
    (tmp_path / "plain.gltf").write_text(json.dumps(document))
    plain = drawn(load_gltf(tmp_path / "plain.gltf"), stock_lights(), gpu_animation, 0.5)
    np.testing.assert_array_equal(lights, plain)
    assert lights.any()
    green = drawn(cesium_man(tmp_path, {"emissiveFactor": [0, 1, 0]}), (), gpu_animation, 0.5)
    drawn_pixels = green.any(axis=2)
    assert drawn_pixels.sum() > 300, drawn_pixels.sum()
    assert (green[drawn_pixels][:, [0, 2]] == 0).all() and green[..., 1].max() == 255
    texel = stock.meshes[0].texture[100, 50, :3].astype(float)
    height, width = stock.meshes[0].texture.shape[:2]
    one_texel = {"scale": [0, 0], "offset": [(50 + 0.5) / width, (100 + 0.5) / height]}
    glowing = cesium_man(
        tmp_path,
        {
            "emissiveFactor": [1, 1, 1],
            "emissiveTexture": {"index": 0, "extensions": {"KHR_texture_transform": one_texel}},
        },
    )
    assert glowing.meshes[0].emissive_uvs is not None
    image = drawn(glowing, (), gpu_animation, 0.5)
    inside = image[image.any(axis=2)]
    assert len(inside) > 300 and np.abs(inside - texel).max(axis=1).mean() <= 1.5, (texel, inside[:5])


def stock_lights() -> tuple:
    """The default environment's lights."""
    from player.rendering.stage import Environment

    return Environment().lights


@pytest.mark.parametrize("gpu_animation", [False, True], ids=["cpu-animation", "gpu-animation"])
def test_a_skinned_emissive_texture_glows_as_white_ambient_light_shows_it(
    tmp_path: Path, gpu_animation: bool
) -> None:
    """CesiumMan with its own texture as the emissive one (the base colour UVs: the skinned
    EMISSIVE_TEXTURE program) and a black base colour, with no light, draws as the stock file
    does in white ambient light alone: texel × 1 either way, in linear light."""
    from player.rendering.stage import Light

    ambient = drawn(cesium_man(tmp_path, None), (Light("ambient", np.ones(3)),), gpu_animation, 0.5)
    glowing = cesium_man(
        tmp_path,
        {
            "pbrMetallicRoughness": {"baseColorTexture": {"index": 0}, "baseColorFactor": [0, 0, 0, 1]},
            "emissiveFactor": [1, 1, 1],
            "emissiveTexture": {"index": 0},
        },
    )
    assert glowing.meshes[0].emissive_texture is not None and glowing.meshes[0].emissive_uvs is None
    image = drawn(glowing, (), gpu_animation, 0.5)
    assert ambient.any(axis=2).sum() > 300
    assert np.abs(image.astype(int) - ambient).max() <= 1
