"""Static meshes through trimesh: small OBJ/PLY/STL/OFF files, the Khronos samples, bad input."""

from __future__ import annotations

import base64
import json
import logging
import os
import struct
import threading
import warnings
from collections.abc import Callable
from io import BytesIO
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from player.errors import FileReadError, MeshFormatError, MissingFileWarning
from player.loaders.mesh import load_mesh
from player.loaders.model import MeshData

SAMPLES = Path(__file__).resolve().parents[1].parent / "shared" / "samples"
BOX_GLB = SAMPLES / "gltf" / "Box" / "glTF-Binary" / "Box.glb"
BOX_GLTF = SAMPLES / "gltf" / "Box" / "glTF" / "Box.gltf"
DUCK_GLB = SAMPLES / "gltf" / "Duck" / "glTF-Binary" / "Duck.glb"
RIGGED_GLB = SAMPLES / "gltf" / "RiggedSimple" / "glTF-Binary" / "RiggedSimple.glb"

CUBE_VERTICES = np.array(
    [[x, y, z] for z in (-1.0, 1.0) for y in (-1.0, 1.0) for x in (-1.0, 1.0)], dtype=np.float64
)
# quads (1-based, counter-clockwise seen from outside) over CUBE_VERTICES
CUBE_QUADS = [(1, 3, 4, 2), (5, 6, 8, 7), (1, 2, 6, 5), (3, 7, 8, 4), (1, 5, 7, 3), (2, 4, 8, 6)]


def _cube_obj(tmp_path: Path, name: str = "cube.obj") -> Path:
    lines = [f"v {x:g} {y:g} {z:g}" for x, y, z in CUBE_VERTICES]
    lines += ["f " + " ".join(str(i) for i in quad) for quad in CUBE_QUADS]
    path = tmp_path / name
    path.write_text("\n".join(lines) + "\n")
    return path


def _triangle_normals(mesh: MeshData) -> np.ndarray:
    """Geometric (winding) normal of every triangle, unit length."""
    a, b, c = (mesh.positions[mesh.indices[:, k]].astype(np.float64) for k in range(3))
    cross = np.cross(b - a, c - a)
    return cross / np.linalg.norm(cross, axis=1, keepdims=True)


def _check_arrays(mesh: MeshData) -> None:
    """The dtype and shape contract every ``MeshData`` keeps."""
    assert mesh.positions.dtype == np.float32 and mesh.positions.shape[1] == 3
    assert mesh.normals.dtype == np.float32 and mesh.normals.shape == mesh.positions.shape
    assert mesh.indices.dtype == np.uint32 and mesh.indices.shape[1] == 3
    assert int(mesh.indices.max()) < len(mesh.positions)
    assert not mesh.positions.flags.writeable
    if mesh.colors is not None:
        assert mesh.colors.shape == (len(mesh.positions), 4)
        assert mesh.colors.min() >= 0.0 and mesh.colors.max() <= 1.0
    if mesh.uvs is not None:
        assert mesh.uvs.dtype == np.float32 and mesh.uvs.shape == (len(mesh.positions), 2)
    if mesh.texture is not None:
        assert mesh.texture.dtype == np.uint8 and mesh.texture.ndim == 3 and mesh.texture.shape[2] == 4
    assert len(mesh.base_color) == 4 and all(isinstance(value, float) for value in mesh.base_color)


def _glb_parts(path: Path) -> tuple[dict, bytes]:
    """The JSON and binary chunks of a GLB file (an independent reader, the test oracle)."""
    data = path.read_bytes()
    json_length = struct.unpack_from("<I", data, 12)[0]
    document = json.loads(data[20 : 20 + json_length])
    binary_start = 20 + json_length + 8
    return document, data[binary_start:]


def _accessor(document: dict, binary: bytes, index: int) -> np.ndarray:
    """A float accessor of a GLB as (count, components), honouring byteStride."""
    accessor = document["accessors"][index]
    assert accessor["componentType"] == 5126
    view = document["bufferViews"][accessor["bufferView"]]
    width = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}[accessor["type"]]
    stride = view.get("byteStride", 4 * width)
    start = view.get("byteOffset", 0) + accessor.get("byteOffset", 0)
    rows = [struct.unpack_from(f"<{width}f", binary, start + i * stride) for i in range(accessor["count"])]
    return np.array(rows)


# ---- small files written here -------------------------------------------------------------


def test_obj_cube_keeps_vertices_and_triangulates_quads(tmp_path: Path) -> None:
    (mesh,) = load_mesh(_cube_obj(tmp_path))
    _check_arrays(mesh)
    np.testing.assert_array_equal(mesh.positions, CUBE_VERTICES.astype(np.float32))
    assert mesh.indices.shape == (12, 3)
    assert (mesh.colors, mesh.uvs, mesh.texture) == (None, None, None)
    assert mesh.base_color == (1.0, 1.0, 1.0, 1.0)
    centre = mesh.positions[mesh.indices].mean(axis=1)
    assert np.all(np.sum(_triangle_normals(mesh) * centre, axis=1) > 0)  # the winding faces outward


def test_obj_without_normals_gets_unit_outward_vertex_normals(tmp_path: Path) -> None:
    (mesh,) = load_mesh(_cube_obj(tmp_path))
    np.testing.assert_allclose(np.linalg.norm(mesh.normals, axis=1), 1.0, atol=1e-6)
    # each corner's normal is the average of its three faces: along the corner's diagonal
    np.testing.assert_allclose(mesh.normals, mesh.positions / np.sqrt(3.0), atol=1e-6)


def test_obj_with_normals_uvs_material_and_texture(tmp_path: Path) -> None:
    pixels = np.array(
        [[[255, 0, 0, 255], [0, 255, 0, 255]], [[0, 0, 255, 255], [255, 255, 255, 128]]], dtype=np.uint8
    )
    Image.fromarray(pixels, "RGBA").save(tmp_path / "tex.png")
    (tmp_path / "quad.mtl").write_text("newmtl paint\nKd 0.5 0.25 1.0\nmap_Kd tex.png\n")
    (tmp_path / "quad.obj").write_text(
        "mtllib quad.mtl\nusemtl paint\n"
        "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n"
        "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"
        "vn 0 0 1\n"
        "f 1/1/1 2/2/1 3/3/1\nf 1/1/1 3/3/1 4/4/1\n"
    )
    (mesh,) = load_mesh(tmp_path / "quad.obj")
    _check_arrays(mesh)
    np.testing.assert_array_equal(mesh.texture, pixels)  # top image row first, as in the file
    np.testing.assert_allclose(mesh.normals, np.tile([0.0, 0.0, 1.0], (len(mesh.positions), 1)))
    # OBJ's v grows upward; MeshData uses glTF's convention (v down from the top-left)
    for position, uv in zip(mesh.positions, mesh.uvs, strict=True):
        np.testing.assert_allclose(uv, [position[0], 1.0 - position[1]], atol=1e-6)
    np.testing.assert_allclose(mesh.base_color, [0.5, 0.25, 1.0, 1.0], atol=1 / 255)


@pytest.mark.parametrize(("kd_line", "expected"), [("", 1.0), ("Kd 0.4 0.4 0.4\n", 102 / 255)])
def test_mtl_texture_without_kd_is_not_darkened(tmp_path: Path, kd_line: str, expected: float) -> None:
    """An MTL giving map_Kd but no Kd draws the texture as it is (trimesh made up 0.4 grey,
    which darkened it); a Kd the file gives, the same grey included, is kept."""
    Image.new("RGB", (2, 2), (255, 0, 0)).save(tmp_path / "red.png")
    (tmp_path / "m.mtl").write_text(f"newmtl m\n{kd_line}map_Kd red.png\n")
    corners = "vt 0 0\nvt 1 0\nvt 0 1\nf 1/1 2/2 3/3\n"
    (tmp_path / "m.obj").write_text("mtllib m.mtl\nusemtl m\n" + _TRIANGLE + corners)
    (mesh,) = load_mesh(tmp_path / "m.obj")
    assert mesh.texture[0, 0].tolist() == [255, 0, 0, 255]
    np.testing.assert_allclose(mesh.base_color, [expected, expected, expected, 1.0], atol=1e-6)


def test_ply_vertex_colours_become_float_rgba(tmp_path: Path) -> None:
    path = tmp_path / "coloured.ply"
    path.write_text(
        "ply\nformat ascii 1.0\nelement vertex 3\n"
        "property float x\nproperty float y\nproperty float z\n"
        "property uchar red\nproperty uchar green\nproperty uchar blue\nproperty uchar alpha\n"
        "element face 1\nproperty list uchar int vertex_indices\nend_header\n"
        "0 0 0 255 0 0 255\n1 0 0 0 255 0 255\n0 1 0 0 0 255 51\n3 0 1 2\n"
    )
    (mesh,) = load_mesh(path)
    _check_arrays(mesh)
    assert mesh.colors is not None and mesh.colors.dtype == np.float32
    np.testing.assert_allclose(mesh.colors, [[1, 0, 0, 1], [0, 1, 0, 1], [0, 0, 1, 0.2]], atol=1e-6)
    np.testing.assert_array_equal(mesh.indices, [[0, 1, 2]])
    np.testing.assert_allclose(mesh.normals, [[0, 0, 1]] * 3, atol=1e-6)


@pytest.mark.parametrize("kind", ["ply", "off"])
def test_mesh_file_colours_are_srgb_and_become_linear(tmp_path: Path, kind: str) -> None:
    """Colour bytes of a PLY or OFF file are sRGB-encoded (Blender and MeshLab show a byte of 128
    as 128): they become linear light, as glTF's COLOR_0 is, since the shaders light in linear
    and encode once. Taken as linear, 128 had drawn as 188. Alpha stays as it is."""
    rows = [(128, 64, 255, 200), (10, 0, 255, 255), (255, 200, 3, 51)]
    corners = [(0, 0), (1, 0), (0, 1)]
    body = "".join(f"{x} {y} 0 {r} {g} {b} {a}\n" for (x, y), (r, g, b, a) in zip(corners, rows, strict=True))
    if kind == "ply":
        header = (
            "ply\nformat ascii 1.0\nelement vertex 3\n"
            "property float x\nproperty float y\nproperty float z\n"
            "property uchar red\nproperty uchar green\nproperty uchar blue\nproperty uchar alpha\n"
            "element face 1\nproperty list uchar int vertex_indices\nend_header\n"
        )
    else:
        header = "COFF\n3 1 0\n"
    path = tmp_path / f"coloured.{kind}"
    path.write_text(header + body + "3 0 1 2\n")
    (mesh,) = load_mesh(path)
    encoded = np.array(rows, dtype=np.float64) / 255.0
    linear = np.where(
        encoded <= 0.04045, encoded / 12.92, ((encoded + 0.055) / 1.055) ** 2.4
    )  # IEC 61966-2-1
    np.testing.assert_allclose(mesh.colors[:, :3], linear[:, :3], atol=1e-6)
    np.testing.assert_allclose(mesh.colors[:, 3], encoded[:, 3], atol=1e-6)


def test_ply_face_colours_give_one_vertex_per_corner(tmp_path: Path) -> None:
    path = tmp_path / "faces.ply"
    path.write_text(
        "ply\nformat ascii 1.0\nelement vertex 4\n"
        "property float x\nproperty float y\nproperty float z\n"
        "element face 2\nproperty list uchar int vertex_indices\n"
        "property uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n"
        "0 0 0\n1 0 0\n1 1 0\n0 1 0\n3 0 1 2 255 0 0\n3 0 2 3 0 0 255\n"
    )
    (mesh,) = load_mesh(path)
    _check_arrays(mesh)
    assert mesh.positions.shape == (6, 3)
    np.testing.assert_allclose(mesh.colors, [[1, 0, 0, 1]] * 3 + [[0, 0, 1, 1]] * 3, atol=1e-6)
    np.testing.assert_array_equal(mesh.positions[:3], [[0, 0, 0], [1, 0, 0], [1, 1, 0]])


def test_binary_ply(tmp_path: Path) -> None:
    header = (
        b"ply\nformat binary_little_endian 1.0\nelement vertex 3\n"
        b"property float x\nproperty float y\nproperty float z\n"
        b"element face 1\nproperty list uchar int vertex_indices\nend_header\n"
    )
    body = struct.pack("<9f", 0, 0, 0, 2, 0, 0, 0, 2, 0) + struct.pack("<B3i", 3, 0, 1, 2)
    path = tmp_path / "binary.ply"
    path.write_bytes(header + body)
    (mesh,) = load_mesh(path)
    np.testing.assert_array_equal(mesh.positions, [[0, 0, 0], [2, 0, 0], [0, 2, 0]])


def _cube_facets() -> list[tuple[np.ndarray, np.ndarray]]:
    """(outward normal, 3 corners) for the 12 triangles of CUBE_VERTICES."""
    facets = []
    for quad in CUBE_QUADS:
        corners = CUBE_VERTICES[[i - 1 for i in quad]]
        for triangle in (corners[[0, 1, 2]], corners[[0, 2, 3]]):
            normal = np.cross(triangle[1] - triangle[0], triangle[2] - triangle[0])
            facets.append((normal / np.linalg.norm(normal), triangle))
    return facets


def test_ascii_stl_cube_is_flat_shaded(tmp_path: Path) -> None:
    lines = ["solid cube"]
    for normal, triangle in _cube_facets():
        lines += [f"facet normal {normal[0]:g} {normal[1]:g} {normal[2]:g}", "outer loop"]
        lines += [f"vertex {x:g} {y:g} {z:g}" for x, y, z in triangle]
        lines += ["endloop", "endfacet"]
    lines.append("endsolid cube")
    path = tmp_path / "cube.stl"
    path.write_text("\n".join(lines) + "\n")
    (mesh,) = load_mesh(path)
    _check_arrays(mesh)
    assert mesh.positions.shape == (36, 3) and mesh.indices.shape == (12, 3)  # not merged
    expected = np.repeat(_triangle_normals(mesh), 3, axis=0)
    np.testing.assert_allclose(mesh.normals[mesh.indices.reshape(-1)], expected, atol=1e-6)
    centre = mesh.positions[mesh.indices].mean(axis=1)
    assert np.all(np.sum(_triangle_normals(mesh) * centre, axis=1) > 0)


def test_binary_stl_cube(tmp_path: Path) -> None:
    facets = _cube_facets()
    data = b"binary cube".ljust(80, b" ") + struct.pack("<I", len(facets))
    for normal, triangle in facets:
        data += struct.pack("<12fH", *normal, *triangle.reshape(-1), 0)
    path = tmp_path / "cube.stl"
    path.write_bytes(data)
    (mesh,) = load_mesh(path)
    assert mesh.indices.shape == (12, 3)
    np.testing.assert_array_equal(np.unique(mesh.positions, axis=0), np.unique(CUBE_VERTICES, axis=0))


def test_off_file(tmp_path: Path) -> None:
    path = tmp_path / "square.off"
    path.write_text("OFF\n4 1 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n")
    (mesh,) = load_mesh(path)
    _check_arrays(mesh)
    np.testing.assert_array_equal(mesh.positions, [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]])
    assert mesh.indices.shape == (2, 3)
    assert np.all(_triangle_normals(mesh)[:, 2] > 0.99)


def test_extension_is_case_insensitive(tmp_path: Path) -> None:
    (mesh,) = load_mesh(_cube_obj(tmp_path, "CUBE.OBJ"))
    assert mesh.indices.shape == (12, 3)


def test_gltf_node_transforms_are_applied(tmp_path: Path) -> None:
    import trimesh

    box = trimesh.creation.box(extents=(1.0, 2.0, 4.0))
    scene = trimesh.Scene()
    moved = np.eye(4)
    moved[:3, 3] = [10.0, 0.0, 0.0]
    mirrored = np.diag([-1.0, 1.0, 1.0, 1.0])
    scene.add_geometry(box, geom_name="moved", transform=moved)
    scene.add_geometry(box.copy(), geom_name="mirrored", transform=mirrored)
    path = tmp_path / "placed.glb"
    path.write_bytes(scene.export(file_type="glb"))
    meshes = {mesh.name: mesh for mesh in load_mesh(path)}
    assert set(meshes) == {"moved", "mirrored"}
    np.testing.assert_allclose(meshes["moved"].positions.min(axis=0), [9.5, -1.0, -2.0], atol=1e-6)
    np.testing.assert_allclose(meshes["moved"].positions.max(axis=0), [10.5, 1.0, 2.0], atol=1e-6)
    for mesh in meshes.values():
        _check_arrays(mesh)
        centre = mesh.positions.mean(axis=0)
        faces = mesh.positions[mesh.indices].mean(axis=1) - centre
        assert np.all(np.sum(_triangle_normals(mesh) * faces, axis=1) > 0)  # mirroring kept outward
        assert np.all(np.sum(mesh.normals * (mesh.positions - centre), axis=1) > 0)


# ---- Khronos samples ----------------------------------------------------------------------


@pytest.mark.parametrize("path", [BOX_GLB, BOX_GLTF], ids=["glb", "gltf+bin"])
def test_khronos_box(path: Path) -> None:
    (mesh,) = load_mesh(path)
    _check_arrays(mesh)
    assert mesh.positions.shape == (24, 3) and mesh.indices.shape == (12, 3)
    np.testing.assert_allclose(np.abs(mesh.positions), 0.5, atol=1e-6)
    np.testing.assert_allclose(np.linalg.norm(mesh.normals, axis=1), 1.0, atol=1e-6)
    # the file's normals, turned by the root node's matrix, agree with the world-space winding
    corners = mesh.normals[mesh.indices.reshape(-1)].reshape(-1, 3, 3)
    assert np.all(np.einsum("fkc,fc->fk", corners, _triangle_normals(mesh)) > 0.999)
    assert (mesh.colors, mesh.uvs, mesh.texture) == (None, None, None)
    np.testing.assert_allclose(mesh.base_color, [0.8, 0.0, 0.0, 1.0], atol=1 / 255)


def test_khronos_duck_has_texture_and_gltf_uvs() -> None:
    (mesh,) = load_mesh(DUCK_GLB)
    _check_arrays(mesh)
    document, binary = _glb_parts(DUCK_GLB)
    primitive = document["meshes"][0]["primitives"][0]
    assert mesh.uvs is not None and mesh.texture is not None
    np.testing.assert_allclose(mesh.uvs, _accessor(document, binary, primitive["attributes"]["TEXCOORD_0"]))
    image_view = document["bufferViews"][document["images"][0]["bufferView"]]
    start = image_view.get("byteOffset", 0)
    png = binary[start : start + image_view["byteLength"]]
    expected = np.asarray(Image.open(BytesIO(png)).convert("RGBA"))
    np.testing.assert_array_equal(mesh.texture, expected)
    assert mesh.base_color == (1.0, 1.0, 1.0, 1.0)
    # the file's positions, scaled by the node's 0.01
    positions = _accessor(document, binary, primitive["attributes"]["POSITION"])
    assert mesh.positions.shape == positions.shape
    extent = mesh.positions.max(axis=0) - mesh.positions.min(axis=0)
    np.testing.assert_allclose(np.sort(extent), np.sort(np.ptp(positions, axis=0)) * 0.01, rtol=1e-5)


# ---- bad input ----------------------------------------------------------------------------


@pytest.mark.parametrize("suffix", [".obj", ".ply", ".stl", ".off", ".glb", ".gltf"])
def test_empty_file_is_a_mesh_format_error(tmp_path: Path, suffix: str) -> None:
    path = tmp_path / f"empty{suffix}"
    path.write_bytes(b"")
    with pytest.raises(MeshFormatError, match="empty") as caught:
        load_mesh(path)
    assert caught.value.path == str(path)


@pytest.mark.parametrize("suffix", [".obj", ".ply", ".stl", ".off", ".glb", ".gltf"])
def test_garbage_bytes_are_one_clear_mesh_format_error(tmp_path: Path, suffix: str) -> None:
    path = tmp_path / f"garbage{suffix}"
    path.write_bytes(np.random.default_rng(7).integers(0, 256, 600, dtype=np.uint8).tobytes())
    with pytest.raises(MeshFormatError) as caught:
        load_mesh(path)
    message = str(caught.value)
    assert message.startswith(str(path)) and "\n" not in message


def test_whitespace_only_obj_has_no_triangles(tmp_path: Path) -> None:
    path = tmp_path / "blank.obj"
    path.write_text("# nothing here\n\n")
    with pytest.raises(MeshFormatError, match="no triangle geometry"):
        load_mesh(path)


def test_point_cloud_ply_has_no_triangles(tmp_path: Path) -> None:
    path = tmp_path / "points.ply"
    path.write_text(
        "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\n"
        "end_header\n0 0 0\n1 1 1\n"
    )
    with pytest.raises(MeshFormatError, match="no triangle geometry"):
        load_mesh(path)


def test_face_index_out_of_range_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "bad.off"
    path.write_text("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n")
    with pytest.raises(MeshFormatError):
        load_mesh(path)


def test_nan_texture_coordinates_are_refused(tmp_path: Path) -> None:
    path = tmp_path / "nan.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 nan\nvt 0 1\nf 1/1 2/2 3/3\n")
    with pytest.raises(MeshFormatError, match="texture coordinates contain NaN or infinity") as caught:
        load_mesh(path)
    assert "nan.obj" in str(caught.value)


def test_unsupported_extension(tmp_path: Path) -> None:
    path = tmp_path / "model.fbx"
    path.write_bytes(b"Kaydara FBX Binary")
    with pytest.raises(MeshFormatError, match=r"unsupported mesh format '\.fbx'"):
        load_mesh(path)


def test_missing_file_and_directory_are_file_read_errors(tmp_path: Path) -> None:
    with pytest.raises(FileReadError, match="no such file"):
        load_mesh(tmp_path / "missing.obj")
    folder = tmp_path / "folder.obj"
    folder.mkdir()
    with pytest.raises(FileReadError, match="directory"):
        load_mesh(folder)


def test_gltf_with_missing_buffer_is_a_mesh_format_error(tmp_path: Path) -> None:
    document = json.loads(BOX_GLTF.read_text())
    path = tmp_path / "Box.gltf"  # the same document, but without its Box0.bin next to it
    path.write_text(json.dumps(document))
    with pytest.raises(
        MeshFormatError, match=r"cannot be read: buffers\[0\]\.uri: .*Box0\.bin: no such file"
    ):
        load_mesh(path)


def test_gltf_that_is_not_json_names_the_line(tmp_path: Path) -> None:
    path = tmp_path / "broken.gltf"
    path.write_text('{"asset": {"version": "2.0"},\n  "nodes": [}\n')
    with pytest.raises(MeshFormatError, match="invalid JSON") as caught:
        load_mesh(path)
    assert caught.value.location == "line 2 column 13"


# ---- defects the fuzz tests found (tests/test_property_meshes.py) --------------------------

_TRIANGLE = "v 0 0 0\nv 1 0 0\nv 0 1 0\n"
_PLY = (
    "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
    "{extra}element face {faces}\nproperty list uchar int vertex_indices\nend_header\n"
)


_RGB = "property uchar red\nproperty uchar green\nproperty uchar blue\n"


def _ply(body: str, extra: str = "", faces: int = 1) -> str:
    return _PLY.format(extra=extra, faces=faces) + body


def _facet(*vertices: str, normal: str = "0 0 1") -> str:
    lines = [
        f"facet normal {normal}",
        "outer loop",
        *(f"vertex {v}" for v in vertices),
        "endloop",
        "endfacet",
    ]
    return "\n".join(lines) + "\n"


_STL_TRIANGLE = _facet("0 0 0", "1 0 0", "0 1 0")
_OFF = "OFF\n{counts}\n0 0 0\n1 0 0\n0 1 0\n1 1 0\n"

#: (file name, content, fragment of the error): each loaded silently wrong, or failed with a
#: misleading message or a warning, before the fix.
BAD_FILES = [
    # OBJ: index 0 wrapped to the last vertex
    ("zero.obj", _TRIANGLE + "f 1 2 0\n", "line 4: vertex index 0 (OBJ counts from 1)"),
    # OBJ: texture coordinates or normals a face refers to past the end were dropped
    (
        "uv_index.obj",
        _TRIANGLE + "vt 0 0\nf 1/1 2/2 3/3\n",
        "refers to texture coordinate 2, but the file has 1",
    ),
    (
        "normal_index.obj",
        _TRIANGLE + "vn 0 0 1\nf 1//1 2//1 3//9\n",
        "refers to normal 9, but the file has 1",
    ),
    # OBJ: a face of two corners was skipped
    ("two_corners.obj", _TRIANGLE + "f 1 2 3\nf 1 2\n", "line 5: a face needs at least 3 corners, not 2"),
    # OBJ: a NaN normal became a zero normal, a NaN colour black
    ("nan_normal.obj", _TRIANGLE + "vn nan 0 1\nf 1//1 2//1 3//1\n", "line 4: vertex normals contain NaN"),
    ("nan_colour.obj", "v 0 0 0 1 0 0\nv 1 0 0 nan 0 0\nv 0 1 0 1 1 1\nf 1 2 3\n", "line 2: vertex colours"),
    # OBJ: finite doubles beyond float32 became infinity (with a RuntimeWarning)
    ("big.obj", "v 1e39 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "vertex positions exceed the float32 range"),
    ("big_uv.obj", _TRIANGLE + "vt 0 0\nvt 1e39 0\nvt 0 1\nf 1/1 2/2 3/3\n", "texture coordinates exceed"),
    # OBJ: a row of two numbers gave "vertex normals do not match the vertices"
    ("short_row.obj", "v 0 0 0\nv 1 0\nv 0 1 0\nf 1 2 3\n", "line 2: 'v' takes 3, 4 or 6 numbers, not 2"),
    # OBJ: a statement that lost its space was ignored, shifting every later index
    (
        "no_space.obj",
        "v 9 9 9\nv0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 2 3 4\n",
        "line 2: unknown statement 'v0'",
    ),
    # PLY: a file cut short loaded with the rows it had
    ("cut.ply", _ply("0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n", faces=2), "the file ends after 1 of its 2 face rows"),
    ("huge_count.ply", _ply("0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n", faces=10**9), "ends after 1 of its 1000000000"),
    # PLY: extra values, a list longer than its values, 2.5 as an index, 300 in a uchar: all read as something
    (
        "extra.ply",
        _ply("0 0 0\n1 0 0 5\n0 1 0\n3 0 1 2\n"),
        "line 11: the row has 4 values, the vertex properties take 3",
    ),
    (
        "long_list.ply",
        _ply("0 0 0\n1 0 0\n0 1 0\n300 0 1 2\n"),
        "vertex_indices: 300 does not fit a PLY uint8",
    ),
    ("half_index.ply", _ply("0 0 0\n1 0 0\n0 1 0\n3 0 1 2.5\n"), "vertex_indices: 2.5 is not an integer"),
    (
        "wrapped.ply",
        _ply("0 0 0 300 0 1\n1 0 0 0 0 1\n0 1 0 0 0 1\n3 0 1 2\n", _RGB),
        "red: 300 does not fit a PLY uint8",
    ),
    # PLY: an index past int32 gave "IndexError: index -2147483648 is out of bounds"
    (
        "int_range.ply",
        _ply("0 0 0\n1 0 0\n0 1 0\n3 0 1 99999999999\n"),
        "99999999999 does not fit a PLY int32",
    ),
    # PLY: NaN normals became zero normals, NaN float colours black
    (
        "nan_normal.ply",
        _ply(
            "0 0 0 nan 0 1\n1 0 0 0 0 1\n0 1 0 0 0 1\n3 0 1 2\n",
            "property float nx\nproperty float ny\nproperty float nz\n",
        ),
        "line 13: nx: nan does not fit a PLY float32",
    ),
    # PLY: a property declared twice, or with an extra word, was dropped or ignored
    (
        "twice.ply",
        _ply("0 0 0 7\n1 0 0 7\n0 1 0 7\n3 0 1 2\n", "property float x\n"),
        "'x' of 'vertex' is declared twice",
    ),
    (
        "odd_property.ply",
        _ply("0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n", "property float w extra\n"),
        "malformed property",
    ),
    # STL: a facet of two vertices next to one of four gave wrong triangles
    (
        "regrouped.stl",
        f"solid a\n{_facet('0 0 0', '1 0 0')}{_facet('0 1 0', '0 0 0', '1 0 0', '0 1 0')}endsolid a\n",
        "line 2: malformed facet",
    ),
    # STL: a vertex line with two numbers next to one with four gave a wrong triangle
    (
        "misaligned.stl",
        f"solid a\n{_facet('0 0 0', '1 0', '0 1 0 0')}endsolid a\n",
        "line 2: malformed facet",
    ),
    # STL: a facet after 'endsolid' was dropped
    ("outside.stl", f"solid a\n{_STL_TRIANGLE}endsolid a\n{_STL_TRIANGLE}", "'vertex' lines outside 'solid'"),
    # STL: a malformed normal made trimesh log a warning with a traceback
    (
        "hex_normal.stl",
        f"solid a\n{_facet('0 0 0', '1 0 0', '0 1 0', normal='0x10 0 0')}endsolid a\n",
        "line 2: malformed facet",
    ),
    # OFF: faces past the header's count were dropped; a face short of its count read as a triangle
    ("more_faces.off", _OFF.format(counts="4 1 0") + "3 0 1 2\n3 1 3 2\n", "data after the last face"),
    ("fewer_faces.off", _OFF.format(counts="4 2 0") + "3 0 1 2\n", "ends before its 4 vertices and 2 faces"),
    ("short_face.off", _OFF.format(counts="4 1 0") + "4 0 1 2\n", "face 0: expected 'n i1 .. in'"),
    # OFF: too few vertex lines gave "no triangle geometry found"
    ("few_vertices.off", _OFF.format(counts="5 1 0") + "3 0 1 2\n", "ends before its 5 vertices and 1 faces"),
]


@pytest.mark.parametrize(("name", "content", "fragment"), BAD_FILES, ids=[case[0] for case in BAD_FILES])
def test_fuzzed_defects_are_refused(tmp_path: Path, name: str, content: str, fragment: str) -> None:
    path = tmp_path / name
    path.write_text(content)
    with pytest.raises(MeshFormatError) as caught:
        load_mesh(path)
    message = str(caught.value)
    assert message.startswith(str(path)) and fragment in message and "\n" not in message, message


def test_binary_stl_cut_short_says_so(tmp_path: Path) -> None:
    data = b"x".ljust(80) + struct.pack("<I", 1) + struct.pack("<12fH", 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1, 0, 0)
    path = tmp_path / "cut.stl"
    path.write_bytes(data[:-1])  # was: "no triangle geometry found in this STL file"
    with pytest.raises(MeshFormatError, match="a binary STL of 1 triangles has 134 bytes, this file 133"):
        load_mesh(path)


def test_binary_ply_lists_of_different_lengths_are_refused(tmp_path: Path) -> None:
    header = (
        b"ply\nformat binary_little_endian 1.0\nelement vertex 6\n"
        b"property float x\nproperty float y\nproperty float z\n"
        b"element face 3\nproperty list uchar uchar vertex_indices\nend_header\n"
    )
    vertices = struct.pack("<18f", 0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0, 2, 0, 0, 2, 1, 0)
    # 5 + 4 + 6 bytes: as long as three rows like the first, so trimesh read three wrong quads
    faces = bytes([4, 0, 1, 2, 3, 3, 0, 1, 2, 5, 0, 1, 2, 3, 4])
    path = tmp_path / "lists.ply"
    path.write_bytes(header + vertices + faces)
    with pytest.raises(MeshFormatError, match=r"face 1: 'vertex_indices' has 3 entries where row 0 has 4"):
        load_mesh(path)


@pytest.mark.parametrize("nan", [struct.pack("<f", float("nan")), struct.pack("<f", float("inf"))])
def test_binary_ply_non_finite_colours_are_refused(tmp_path: Path, nan: bytes) -> None:
    header = (
        b"ply\nformat binary_little_endian 1.0\nelement vertex 3\n"
        b"property float x\nproperty float y\nproperty float z\n"
        b"property float red\nproperty float green\nproperty float blue\n"
        b"element face 1\nproperty list uchar int vertex_indices\nend_header\n"
    )
    rows = [struct.pack("<6f", x, y, 0, 0.5, 0.5, 0.5) for x, y in ((0, 0), (1, 0), (0, 1))]
    rows[1] = rows[1][:12] + nan + rows[1][16:]  # was: a black vertex, without a word
    path = tmp_path / "colours.ply"
    path.write_bytes(header + b"".join(rows) + struct.pack("<B3i", 3, 0, 1, 2))
    with pytest.raises(MeshFormatError, match="vertex 1: red: not a finite number"):
        load_mesh(path)


def test_negative_ply_index_is_refused_before_trimesh_uses_it(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    path = tmp_path / "negative.ply"
    path.write_text(_ply("0 0 0\n1 0 0\n0 1 0\n3 0 1 -1\n"))
    with (
        caplog.at_level(logging.WARNING, logger="trimesh"),
        pytest.raises(MeshFormatError, match=r"outside 0\.\.2"),
    ):
        load_mesh(path)
    assert not caplog.records  # was: "unable to use sparse matrix, falling back!" and a traceback


def test_obj_relative_indices_count_back_from_where_the_face_is(tmp_path: Path) -> None:
    path = tmp_path / "relative.obj"
    path.write_text(_TRIANGLE + "f -3 -2 -1\nv 5 5 5\nv 6 5 5\nv 5 6 5\nf 4 5 6\n")
    (mesh,) = load_mesh(path)  # was: both faces on the last three vertices
    corners = mesh.positions[mesh.indices]
    np.testing.assert_array_equal(np.sort(corners[:, :, 0].max(axis=1)), [1.0, 6.0])


def test_obj_mixed_corner_forms_under_one_material_drop_what_not_all_have(tmp_path: Path) -> None:
    path = tmp_path / "mixed.obj"
    path.write_text(
        _TRIANGLE + "v 0 0 1\nv 1 0 1\nv 0 1 1\nvt 0 0\nvt 1 1\nvn 0 0 1\nvn 0 1 0\n"
        "f 1/1 2/1 3/1\nf 4//2 5//2 6//2\n"
    )
    (mesh,) = load_mesh(path)  # was: the second face's normal index 2 read as texture coordinate 2
    assert mesh.uvs is None and mesh.indices.shape == (2, 3)


@pytest.mark.parametrize(
    "text",
    [
        "v 9 9 9\n  v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 2 3 4\n",  # was: indented vertex ignored,
        "v 9 9 9\nv\t0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf\t2 3 4\n",  # the face's indices shifted
        "v 9 9 9 # a comment\n" + _TRIANGLE + "f 2 3 4 # another\n",  # was: "not a readable OBJ file"
        "v 9 9 9\nv 0 0 \\\n0\nv 1 0 0\nv 0 1 0\nf 2 3 4\n",  # a continued line
    ],
    ids=["indented", "tabs", "comments", "continued"],
)
def test_obj_statements_are_read_however_they_are_spaced(tmp_path: Path, text: str) -> None:
    path = tmp_path / "spaced.obj"
    path.write_text(text)
    (mesh,) = load_mesh(path)
    np.testing.assert_array_equal(mesh.positions[mesh.indices[0]], [[0, 0, 0], [1, 0, 0], [0, 1, 0]])


def test_obj_texture_coordinate_with_u_only(tmp_path: Path) -> None:
    path = tmp_path / "u.obj"
    path.write_text(_TRIANGLE + "vt 0.25\nf 1/1 2/1 3/1\n")
    (mesh,) = load_mesh(path)  # was: "cannot read geometry: IndexError"
    np.testing.assert_allclose(mesh.uvs, [[0.25, 1.0]] * 3)  # v defaults to 0 (1 from the top)


def _finishes(call: Callable[[], object], seconds: float = 10.0) -> BaseException | None:
    """Run ``call`` in a daemon thread; fail if it is still running after ``seconds``."""
    outcome: list[BaseException | None] = []

    def run() -> None:
        try:
            call()
            outcome.append(None)
        except BaseException as failure:
            outcome.append(failure)

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    thread.join(seconds)
    assert outcome, "the call blocked"
    return outcome[0]


def test_fifo_mesh_and_fifo_material_do_not_block(tmp_path: Path) -> None:
    os.mkfifo(tmp_path / "pipe.obj")  # was: load_mesh waited forever for a writer
    failure = _finishes(lambda: load_mesh(tmp_path / "pipe.obj"))
    assert isinstance(failure, FileReadError) and "not a regular file" in str(failure)
    os.mkfifo(tmp_path / "pipe.mtl")
    (tmp_path / "uses_pipe.obj").write_text("mtllib pipe.mtl\n" + _TRIANGLE + "f 1 2 3\n")
    with pytest.warns(
        MissingFileWarning, match=r"uses_pipe\.obj: drawn without pipe\.mtl \(not a regular file"
    ):
        assert _finishes(lambda: load_mesh(tmp_path / "uses_pipe.obj")) is None  # loads, without material


def test_missing_materials_and_textures_are_named_in_a_warning(tmp_path: Path) -> None:
    # Many OBJ files travel without their .mtl or textures: they load, and the warning says what
    # was left out (before, silently).
    (tmp_path / "lone.obj").write_text("mtllib gone.mtl\nusemtl paint\n" + _TRIANGLE + "f 1 2 3\n")
    with pytest.warns(MissingFileWarning) as caught:
        (mesh,) = load_mesh(tmp_path / "lone.obj")
    assert [str(w.message) for w in caught] == [
        f"{tmp_path / 'lone.obj'}: drawn without gone.mtl (not found next to it)"
    ]
    assert mesh.texture is None and len(mesh.indices) == 1
    (tmp_path / "paint.mtl").write_text("newmtl paint\nKd 1 0 0\nmap_Kd missing.png\n")
    (tmp_path / "painted.obj").write_text(
        "mtllib paint.mtl\nusemtl paint\n" + _TRIANGLE + "vt 0 0\nvt 1 0\nvt 0 1\nf 1/1 2/2 3/3\n"
    )
    with pytest.warns(MissingFileWarning, match=r"painted\.obj: drawn without missing\.png"):
        (mesh,) = load_mesh(tmp_path / "painted.obj")
    assert mesh.texture is None
    np.testing.assert_allclose(mesh.base_color, [1.0, 0.0, 0.0, 1.0])  # the material itself is read
    (tmp_path / "missing.png").write_bytes(b"not an image at all")
    with pytest.warns(MissingFileWarning, match=r"without missing\.png \(not an image that can be decoded\)"):
        (mesh,) = load_mesh(tmp_path / "painted.obj")
    assert mesh.texture is None
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a complete OBJ loads without a warning
        Image.fromarray(np.full((2, 2, 4), 255, np.uint8), "RGBA").save(tmp_path / "missing.png")
        (mesh,) = load_mesh(tmp_path / "painted.obj")
    assert mesh.texture is not None


@pytest.mark.parametrize("corner", ["{v}/{v}/", "{v}//", "{v}/"])
def test_obj_corners_with_a_trailing_slash_load(tmp_path: Path, corner: str) -> None:
    """Some exporters end corners with '/': 'v/vt/', 'v//', 'v/' mean 'v/vt' and 'v'."""
    face = " ".join(corner.format(v=i) for i in (1, 2, 3))
    path = tmp_path / "slash.obj"
    path.write_text(f"v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nf {face}\n")
    (mesh,) = load_mesh(path)
    np.testing.assert_array_equal(mesh.positions[mesh.indices.reshape(-1)], [[0, 0, 0], [1, 0, 0], [0, 1, 0]])
    assert (mesh.uvs is not None) == corner.startswith("{v}/{v}")


def test_an_ascii_stl_named_in_latin_1_loads(tmp_path: Path) -> None:
    path = tmp_path / "piece.stl"
    facet = "facet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\n"
    path.write_bytes(("solid Pièce\n" + facet + "endsolid Pièce\n").encode("latin-1"))
    (mesh,) = load_mesh(path)
    assert len(mesh.indices.reshape(-1, 3)) == 1


def test_gltf_geometry_is_read_as_the_gltf_loader_reads_it(tmp_path: Path) -> None:
    """Static glTF geometry comes from player's own glTF reader (trimesh ignored sparse
    accessors, default morph weights, alpha, sidedness and %-encoded URIs, rounded base colours
    to 8 bits, and refused a node's zero scale)."""
    positions = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], dtype="<f4")
    target = np.array([[0, 0, 1]] * 3, dtype="<f4")
    sparse_index, sparse_value = np.array([1], dtype="<u2"), np.array([[5, 5, 5]], dtype="<f4")
    data = positions.tobytes() + target.tobytes() + sparse_index.tobytes() + b"\0\0" + sparse_value.tobytes()
    (tmp_path / "my buf.bin").write_bytes(data)
    document = {
        "asset": {"version": "2.0"},
        "buffers": [{"byteLength": len(data), "uri": "my%20buf.bin"}],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": 36},
            {"buffer": 0, "byteOffset": 36, "byteLength": 36},
            {"buffer": 0, "byteOffset": 72, "byteLength": 2},
            {"buffer": 0, "byteOffset": 76, "byteLength": 12},
        ],
        "accessors": [
            {
                "bufferView": 0,
                "componentType": 5126,
                "type": "VEC3",
                "count": 3,
                "min": [0, 0, 0],
                "max": [1, 1, 0],
            },
            {"bufferView": 1, "componentType": 5126, "type": "VEC3", "count": 3},
            {
                "bufferView": 0,
                "componentType": 5126,
                "type": "VEC3",
                "count": 3,
                "sparse": {
                    "count": 1,
                    "indices": {"bufferView": 2, "componentType": 5123},
                    "values": {"bufferView": 3},
                },
            },
        ],
        "materials": [
            {
                "alphaMode": "BLEND",
                "doubleSided": True,
                "pbrMetallicRoughness": {"baseColorFactor": [0.3, 0.5, 0.7, 0.4]},
            }
        ],
        "meshes": [
            {
                "primitives": [{"attributes": {"POSITION": 0}, "targets": [{"POSITION": 1}], "material": 0}],
                "weights": [1.0],
            },
            {"primitives": [{"attributes": {"POSITION": 2}}]},
        ],
        "nodes": [{"mesh": 0}, {"mesh": 1, "scale": [1, 1, 0]}],
        "scenes": [{"nodes": [0, 1]}],
        "scene": 0,
    }
    path = tmp_path / "m.gltf"
    path.write_text(json.dumps(document))
    morphed, flattened = load_mesh(path)
    np.testing.assert_allclose(morphed.positions[:, 2], 1.0)  # the default weight 1 lifts it by 1
    assert (morphed.alpha_mode, morphed.double_sided) == ("BLEND", True)
    assert morphed.base_color == pytest.approx((0.3, 0.5, 0.7, 0.4), abs=1e-7)
    assert morphed.morph_positions is None and morphed.joints is None  # static geometry
    np.testing.assert_allclose(flattened.positions[1], [5, 5, 0])  # sparse (5, 5, 5), then scale z 0
    assert np.isfinite(flattened.normals).all()


def test_gltf_node_weights_override_the_mesh_weights(tmp_path: Path) -> None:
    """glTF 2.0: a node's ``weights`` replace its mesh's default morph weights (the static path
    used the mesh's at every node: z 0.5 where the node asks for 2)."""
    positions = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], dtype="<f4")
    target = np.array([[0, 0, 2]] * 3, dtype="<f4")
    document = {
        "asset": {"version": "2.0"},
        **_embedded((positions, "VEC3"), (target, "VEC3")),
        "meshes": [
            {"primitives": [{"attributes": {"POSITION": 0}, "targets": [{"POSITION": 1}]}], "weights": [0.25]}
        ],
        "nodes": [{"mesh": 0}, {"mesh": 0, "weights": [1.0]}],
        "scenes": [{"nodes": [0, 1]}],
    }
    path = tmp_path / "weights.gltf"
    path.write_text(json.dumps(document))
    own, overridden = load_mesh(path)
    np.testing.assert_allclose(own.positions[:, 2], 0.5)  # the mesh's weight 0.25 of 2
    np.testing.assert_allclose(overridden.positions[:, 2], 2.0)  # the node's weight 1 of 2


def _embedded(*arrays: tuple[np.ndarray, str]) -> dict:
    """glTF ``buffers``, ``bufferViews`` and ``accessors`` holding ``arrays`` (little-endian
    float32 or uint8, each with its accessor type), one view and accessor each, in one embedded
    buffer; float VEC3 accessors carry the min and max that POSITION needs."""
    parts = [array.tobytes() for array, _ in arrays]
    data = b"".join(parts)
    offsets = np.cumsum([0] + [len(part) for part in parts])
    accessors = []
    for view, (array, kind) in enumerate(arrays):
        accessor = {"bufferView": view, "componentType": {"f": 5126, "u": 5121}[array.dtype.kind]}
        accessor |= {"type": kind, "count": len(array)}
        if kind == "VEC3" and array.dtype.kind == "f":
            accessor |= {"min": array.min(axis=0).tolist(), "max": array.max(axis=0).tolist()}
        accessors.append(accessor)
    uri = "data:application/octet-stream;base64," + base64.b64encode(data).decode()
    return {
        "buffers": [{"byteLength": len(data), "uri": uri}],
        "bufferViews": [
            {"buffer": 0, "byteOffset": int(offset), "byteLength": len(part)}
            for offset, part in zip(offsets, parts, strict=False)
        ],
        "accessors": accessors,
    }


def _skinned_gltf(
    path: Path, positions: np.ndarray, weights: np.ndarray, inverse_bind: np.ndarray, nodes: list[dict]
) -> Path:
    """A glTF file at ``path`` of one triangle-list mesh (named "body") skinned to node 1 by
    ``weights`` on joint 0 with ``inverse_bind``, drawn at node 0, ``nodes`` as given."""
    joints = np.zeros((len(positions), 4), dtype="<u1")
    document = {
        "asset": {"version": "2.0"},
        **_embedded((positions, "VEC3"), (joints, "VEC4"), (weights, "VEC4"), (inverse_bind.T[None], "MAT4")),
        "meshes": [
            {"name": "body", "primitives": [{"attributes": {"POSITION": 0, "JOINTS_0": 1, "WEIGHTS_0": 2}}]}
        ],
        "skins": [{"joints": [1], "inverseBindMatrices": 3}],
        "nodes": nodes,
        "scenes": [{"nodes": [0, 1]}],
    }
    path.write_text(json.dumps(document))
    return path


@pytest.mark.parametrize("mirror", [1.0, -1.0], ids=["joint", "mirroring joint"])
def test_gltf_skinned_mesh_stands_where_its_joints_put_it(tmp_path: Path, mirror: float) -> None:
    """glTF 2.0 §3.7.3: a skinned mesh at rest is posed by world[joint] @ inverse_bind; its own
    node's transform is ignored (the static path placed it by its node: 10 out on x, not 1 up);
    a vertex no joint weighs follows the mesh node; a mirroring joint turns its triangles."""
    positions = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [0, 1, 1]], dtype="<f4")
    weights = np.array([[1, 0, 0, 0]] * 3 + [[0, 0, 0, 0]] * 3, dtype="<f4")
    inverse_bind = np.eye(4, dtype="<f4")
    inverse_bind[1, 3] = -1.0  # bound 1 up: the joint 2 up moves the vertices 1 up
    joint = {"translation": [0, 2, 0], "scale": [mirror, 1, 1]}
    nodes = [{"mesh": 0, "skin": 0, "translation": [10, 0, 0]}, joint]
    (mesh,) = load_mesh(_skinned_gltf(tmp_path / "skinned.gltf", positions, weights, inverse_bind, nodes))
    _check_arrays(mesh)
    np.testing.assert_allclose(mesh.positions[:3], positions[:3] * [mirror, 1, 1] + np.array([0, 1, 0]))
    np.testing.assert_allclose(mesh.positions[3:], positions[3:] + np.array([10, 0, 0]))
    np.testing.assert_allclose(_triangle_normals(mesh), [[0, 0, 1], [0, 0, 1]], atol=1e-6)  # facing out
    np.testing.assert_allclose(mesh.normals, [[0, 0, 1]] * 6, atol=1e-6)
    assert mesh.joints is None and mesh.skin is None  # static geometry


def test_gltf_skinned_mesh_whose_joint_matrices_overflow_is_refused(tmp_path: Path) -> None:
    """world[joint] @ inverse_bind beyond float64 (1e300 · 1e300) is a MeshFormatError naming
    the mesh, not an overflow warning and an InvalidArgumentError from the skinning code."""
    positions = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], dtype="<f4")
    weights = np.array([[1, 0, 0, 0]] * 3, dtype="<f4")
    inverse_bind = np.diag([3e38, 1, 1, 1]).astype("<f4")
    nodes = [{"mesh": 0, "skin": 0}, {"scale": [1e300, 1, 1]}]
    path = _skinned_gltf(tmp_path / "overflow.gltf", positions, weights, inverse_bind, nodes)
    with pytest.raises(
        MeshFormatError, match=r"overflow\.gltf: body: the skin's joint matrices at rest overflow"
    ):
        load_mesh(path)


def test_khronos_rigged_simple_is_posed_by_its_joints() -> None:
    """RiggedSimple's joints at rest undo their inverse-bind matrices up to the root's Z-up turn;
    placed by its mesh node instead, the cylinder was turned a further 90° about its axis (the
    node 'Armature'), its vertices up to 1.41 off."""
    document, binary = _glb_parts(RIGGED_GLB)
    positions = _accessor(document, binary, document["meshes"][0]["primitives"][0]["attributes"]["POSITION"])
    z_up = np.array(document["nodes"][0]["matrix"]).reshape(4, 4).T
    (mesh,) = load_mesh(RIGGED_GLB)
    np.testing.assert_allclose(mesh.positions, positions @ z_up[:3, :3].T + z_up[:3, 3], atol=2e-5)


def test_gltf_flat_normals_follow_the_morphed_triangles(tmp_path: Path) -> None:
    """A glTF mesh without NORMAL gets flat normals (glTF 2.0 §3.7.2.1), of the triangles as
    its default morph weights shape them: the static path kept the unmorphed (0, 0, 1), 45° off
    a triangle the target tilts."""
    positions = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], dtype="<f4")
    target = np.array([[0, 0, 0], [0, 0, 0], [0, 0, 1]], dtype="<f4")
    document = {
        "asset": {"version": "2.0"},
        **_embedded((positions, "VEC3"), (target, "VEC3")),
        "meshes": [
            {"primitives": [{"attributes": {"POSITION": 0}, "targets": [{"POSITION": 1}]}], "weights": [1.0]}
        ],
        "nodes": [{"mesh": 0}],
    }
    path = tmp_path / "tilted.gltf"
    path.write_text(json.dumps(document))
    (mesh,) = load_mesh(path)
    np.testing.assert_allclose(mesh.positions[mesh.indices[0]], positions + target)
    np.testing.assert_allclose(mesh.normals, [[0, -(0.5**0.5), 0.5**0.5]] * 3, atol=1e-6)


def test_binary_stl_whose_header_starts_with_solid(tmp_path: Path) -> None:
    """Many exporters write 'solid ...' into a binary STL's header: its length says binary."""
    import struct

    triangles = np.array([[[0, 0, 0], [1.5, 0, 0], [0, 1.5, 0]], [[0, 0, 1.5], [1.5, 0, 1.5], [0, 1.5, 1.5]]])
    facets = b"".join(struct.pack("<12fH", 0, 0, 1, *triangle.reshape(-1), 0) for triangle in triangles)
    path = tmp_path / "cad.stl"
    path.write_bytes(b"solid exported by CAD".ljust(80, b" ") + struct.pack("<I", 2) + facets)
    (mesh,) = load_mesh(path)  # before: "no triangle geometry found" (re-encoded as text)
    np.testing.assert_allclose(
        np.sort(mesh.positions[mesh.indices].reshape(-1, 3), axis=0),
        np.sort(triangles.reshape(-1, 3), axis=0),
    )


def test_texture_coordinates_without_a_material_keep_white_and_colours(tmp_path: Path) -> None:
    """trimesh makes up a grey material (and a 2x2 grey texture) for texture coordinates without
    one, and keeps vertex colours elsewhere when there are texture coordinates: before, such
    meshes drew dark grey and lost their colours."""
    plain = tmp_path / "q.obj"
    plain.write_text(
        "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nf 1/1 2/2 3/3 4/4\n"
    )
    (mesh,) = load_mesh(plain)
    assert mesh.base_color == (1.0, 1.0, 1.0, 1.0) and mesh.texture is None and mesh.uvs is not None
    coloured = tmp_path / "c.obj"
    coloured.write_text(
        "v 0 0 0 1 0 0\nv 1 0 0 0 1 0\nv 0 1 0 0 0 1\nvt 0 0\nvt 1 0\nvt 0 1\nf 1/1 2/2 3/3\n"
    )
    (mesh,) = load_mesh(coloured)
    np.testing.assert_allclose(mesh.colors, [[1, 0, 0, 1], [0, 1, 0, 1], [0, 0, 1, 1]])


def test_face_colours_stay_with_their_faces(tmp_path: Path) -> None:
    """As many faces as vertices: the colours are still per face (they were taken per vertex);
    face colours trimesh cannot match to its triangles are refused (they crashed the draw)."""
    header = "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
    colours = (
        "property list uchar int vertex_indices\n"
        + "".join(f"property uchar {name}\n" for name in ("red", "green", "blue"))
        + "end_header\n"
    )
    tetrahedron = tmp_path / "tet.ply"
    tetrahedron.write_text(
        header + "element face 4\n" + colours + "0 0 0\n1 0 0\n0 1 0\n0 0 1\n"
        "3 0 2 1 255 0 0\n3 0 1 3 0 255 0\n3 0 3 2 0 0 255\n3 1 2 3 255 255 255\n"
    )
    (mesh,) = load_mesh(tetrahedron)
    assert mesh.positions.shape == (12, 3) and mesh.indices.tolist() == [
        [0, 1, 2],
        [3, 4, 5],
        [6, 7, 8],
        [9, 10, 11],
    ]
    np.testing.assert_allclose(mesh.colors[::3], [[1, 0, 0, 1], [0, 1, 0, 1], [0, 0, 1, 1], [1, 1, 1, 1]])
    quad = tmp_path / "quad.ply"
    quad.write_text(header + "element face 1\n" + colours + "0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3 255 0 0\n")
    with pytest.raises(MeshFormatError, match="1 face colours for 2 triangles"):
        load_mesh(quad)


def test_off_normals_and_colours_are_read(tmp_path: Path) -> None:
    """NOFF / COFF rows carry normals and colours after x y z, which trimesh dropped."""
    noff = tmp_path / "n.off"
    noff.write_text("NOFF\n3 1 0\n0 0 0 0 0.6 0.8\n1 0 0 0 0 1\n0 1 0 1 0 0\n3 0 1 2\n")
    (mesh,) = load_mesh(noff)
    np.testing.assert_allclose(mesh.normals, [[0, 0.6, 0.8], [0, 0, 1], [1, 0, 0]], atol=1e-7)
    coff = tmp_path / "c.off"
    coff.write_text("COFF\n3 1 0\n0 0 0 255 0 0 255\n1 0 0 0 255 0 255\n0 1 0 0 0 255 51\n3 0 1 2\n")
    (mesh,) = load_mesh(coff)
    np.testing.assert_allclose(mesh.colors, [[1, 0, 0, 1], [0, 1, 0, 1], [0, 0, 1, 0.2]], atol=1e-7)
    short = tmp_path / "short.off"
    short.write_text("NOFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n")
    with pytest.raises(MeshFormatError, match="normals or colours the header announces"):
        load_mesh(short)


def test_off_with_polygons_of_mixed_sizes(tmp_path: Path) -> None:
    """A pentagon beside a triangle (trimesh failed: "The 'out' kwarg is necessary ..."): the
    polygons are fanned into triangles first."""
    path = tmp_path / "mix.off"
    path.write_text("OFF\n6 2 0\n0 0 0\n1 0 0\n1.5 1 0\n0.5 1.5 0\n-0.5 1 0\n0 -1 0\n5 0 1 2 3 4\n3 0 5 1\n")
    (mesh,) = load_mesh(path)
    assert mesh.positions.shape == (6, 3)
    assert mesh.indices.tolist() == [[0, 1, 2], [0, 2, 3], [0, 3, 4], [0, 5, 1]]


@pytest.mark.parametrize("corner", ["7", "-1", "x", "3"])
def test_off_face_index_errors_name_the_face(tmp_path: Path, corner: str) -> None:
    """A face corner past the vertices, negative or not a number is refused naming the face
    (trimesh said only "a face index outside the range of its vertices", or int()'s error)."""
    path = tmp_path / "bad.off"
    path.write_text(f"OFF\n3 2 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n3 0 1 {corner}\n")
    with pytest.raises(
        MeshFormatError, match=rf"face 1: corner '{corner}' is not a vertex index \(the file has 3,"
    ):
        load_mesh(path)


def test_trimesh_logs_nothing_on_stderr_without_scipy(tmp_path: Path) -> None:
    """The documented install (``pip install .``) has no scipy: trimesh then logged a whole
    traceback ("unable to use sparse matrix, falling back!") on stderr while a mesh loaded."""
    import subprocess
    import sys

    import trimesh

    trimesh.creation.box().export(tmp_path / "box.obj")
    script = (
        "import sys\n"
        "sys.modules['scipy'] = None  # as if it were not installed\n"
        "from player.loaders.mesh import load_mesh\n"
        f"print(len(load_mesh({str(tmp_path / 'box.obj')!r})[0].positions))\n"
    )
    root = Path(__file__).resolve().parents[1]
    done = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, cwd=root, timeout=120, check=False
    )
    assert (done.returncode, done.stderr, done.stdout) == (0, "", "8\n")
