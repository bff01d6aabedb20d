"""Property-based tests of the static mesh loader (OBJ, PLY, STL, OFF through trimesh).

Random triangle soups written as OBJ (every corner form, relative indices), PLY (ASCII and
binary, both byte orders), STL (ASCII and binary) and OFF load to exactly the triangles written
(within float32 rounding). Random byte mutations, truncations, number insertions (nan, inf,
1e309, huge indices ...), header counts and binary patches of small valid files either load to
meshes whose every array is finite, in range and of consistent shape, or raise
``MeshFormatError`` / ``FileReadError`` naming the file; never another exception, a warning or
a trimesh log warning, and never a hang. Files with counts (PLY, OFF, STL) cut short or missing
a token fail or still give every triangle of the original. Same knob as
tests/test_property_parsers.py: PLAYER_FUZZ_EXAMPLES.
"""

from __future__ import annotations

import logging
import os
import struct
import time
import warnings
from pathlib import Path

import numpy as np
import pytest
from hostile.mutations import mutated, mutation
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from PIL import Image

from player.errors import FileReadError, MeshFormatError, MissingFileWarning, PlayerError
from player.loaders.mesh import load_mesh
from player.loaders.model import MeshData

#: Examples per test: fixed for the normal run (a few seconds in all); PLAYER_FUZZ_EXAMPLES=5000
#: runs a longer fuzz session locally.
EXAMPLES = int(os.environ.get("PLAYER_FUZZ_EXAMPLES", "60"))
FUZZ = settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow])
VALID = settings(
    max_examples=max(1, EXAMPLES // 3), deadline=None, suppress_health_check=[HealthCheck.too_slow]
)

PLY_HEADER = (
    "ply\nformat {format} 1.0\ncomment fuzz base\nelement vertex {vertices}\n"
    "property float x\nproperty float y\nproperty float z\n"
    "property uchar red\nproperty uchar green\nproperty uchar blue\nproperty uchar alpha\n"
    "element face {faces}\nproperty list uchar int vertex_indices\nend_header\n"
)
SQUARE = [(0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (1.0, 1.0, 0.0), (0.0, 1.0, 0.0), (0.5, 0.5, 1.0)]
COLOURS = [(255, 0, 0, 255), (0, 255, 0, 255), (0, 0, 255, 128), (10, 20, 30, 40), (255, 255, 255, 0)]
PLY_FACES = [(0, 1, 2), (0, 2, 3), (0, 1, 4)]


def binary_ply(vertices: list, faces: list, colours: list | None = None, order: str = "<") -> bytes:
    """A PLY with float x y z, uchar RGBA and uchar/int face lists, little- or big-endian."""
    kind = "binary_little_endian" if order == "<" else "binary_big_endian"
    header = PLY_HEADER.format(format=kind, vertices=len(vertices), faces=len(faces))
    colours = colours or [(200, 100, 50, 255)] * len(vertices)
    body = b"".join(struct.pack(f"{order}3f4B", *v, *c) for v, c in zip(vertices, colours, strict=True))
    body += b"".join(struct.pack(f"{order}B3i", 3, *face) for face in faces)
    return header.encode() + body


def binary_stl(triangles: np.ndarray) -> bytes:
    """A binary STL of (F, 3, 3) corners (normals left zero, as many exporters do)."""
    data = b"fuzz binary stl".ljust(80, b" ") + struct.pack("<I", len(triangles))
    for corners in np.asarray(triangles, dtype=np.float64):
        data += struct.pack("<12fH", 0.0, 0.0, 0.0, *corners.reshape(-1), 0)
    return data


def ascii_stl(triangles: np.ndarray) -> bytes:
    lines = ["solid fuzz"]
    for corners in np.asarray(triangles, dtype=np.float64):
        lines += ["  facet normal 0 0 0", "    outer loop"]
        lines += [f"      vertex {x!r} {y!r} {z!r}" for x, y, z in corners.tolist()]
        lines += ["    endloop", "  endfacet"]
    lines.append("endsolid fuzz")
    return ("\n".join(lines) + "\n").encode()


def base_meshes() -> dict[str, bytes]:
    """Small valid files of every format, the starting points of the mutations."""
    obj = (
        "# a quad and a triangle\no thing\n"
        "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0.5 0.5 1\n"
        "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"
        "vn 0 0 1\nvn 0 -1 0\n"
        "f 1/1/1 2/2/1 3/3/1 4/4/1\nf -5/1/2 -4/2/2 -1/3/2\n"
    )
    plain_obj = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\nf -4 -2 -1\n"
    rows = [
        f"{x:g} {y:g} {z:g} {r} {g} {b} {a}" for (x, y, z), (r, g, b, a) in zip(SQUARE, COLOURS, strict=True)
    ]
    ascii_ply = PLY_HEADER.format(format="ascii", vertices=len(SQUARE), faces=len(PLY_FACES))
    ascii_ply += "\n".join(rows + [f"3 {a} {b} {c}" for a, b, c in PLY_FACES]) + "\n"
    triangles = np.array(SQUARE)[np.array(PLY_FACES)]
    off = "OFF\n# square and roof\n5 2 0\n" + "\n".join(f"{x:g} {y:g} {z:g}" for x, y, z in SQUARE)
    off += "\n4 0 1 2 3\n3 0 1 4\n"
    return {
        "base.obj": obj.encode(),
        "plain.obj": plain_obj.encode(),
        "ascii.ply": ascii_ply.encode(),
        "little.ply": binary_ply(SQUARE, PLY_FACES, COLOURS),
        "big.ply": binary_ply(SQUARE, PLY_FACES, COLOURS, order=">"),
        "ascii.stl": ascii_stl(triangles),
        "binary.stl": binary_stl(triangles),
        "base.off": off.encode(),
        "material.obj": b"mtllib fuzz.mtl\nusemtl paint\n" + obj.encode(),
    }


#: The material of material.obj (its texture, tex.png, is written next to it).
MTL = b"newmtl paint\nKa 0 0 0\nKd 0.5 0.25 1.0\nd 1\nmap_Kd tex.png\n"


BASES = base_meshes()


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The folder of every file written, with material.obj's material and texture."""
    path = tmp_path_factory.mktemp("meshes")
    (path / "fuzz.mtl").write_bytes(MTL)
    pixels = np.array([[[255, 0, 0, 255], [0, 255, 0, 128]]], dtype=np.uint8)
    Image.fromarray(pixels, "RGBA").save(path / "tex.png")
    return path


def check_mesh(mesh: MeshData) -> None:
    """Everything a loaded mesh promises: finite values, indices in range, consistent shapes."""
    count = len(mesh.positions)
    assert mesh.positions.dtype == np.float32 and mesh.positions.shape == (count, 3)
    assert mesh.normals.dtype == np.float32 and mesh.normals.shape == (count, 3)
    assert mesh.indices.dtype == np.uint32 and mesh.indices.ndim == 2 and mesh.indices.shape[1] == 3
    assert len(mesh.indices) > 0 and int(mesh.indices.max()) < count
    assert np.isfinite(mesh.positions).all() and np.isfinite(mesh.normals).all()
    if mesh.colors is not None:
        assert mesh.colors.dtype == np.float32 and mesh.colors.shape == (count, 4)
        assert np.isfinite(mesh.colors).all() and mesh.colors.min() >= 0.0 and mesh.colors.max() <= 1.0
    if mesh.uvs is not None:
        assert mesh.uvs.dtype == np.float32 and mesh.uvs.shape == (count, 2)
        assert np.isfinite(mesh.uvs).all()
    assert len(mesh.base_color) == 4 and all(np.isfinite(mesh.base_color))


class Records(logging.Handler):
    """Collects the warnings trimesh logs (it logs, rather than raises, some failures)."""

    def __init__(self) -> None:
        super().__init__(logging.WARNING)
        self.records: list[logging.LogRecord] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.records.append(record)


def loads_or_fails_cleanly(path: Path) -> list[MeshData]:
    """Loading ``path`` gives well-formed meshes or a documented error naming the file, without a
    warning (recorded, not raised, so one cannot turn into an error the loader reports) or a
    trimesh log warning, and within a few seconds."""
    records = Records()
    logging.getLogger("trimesh").addHandler(records)
    started = time.monotonic()
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                meshes = load_mesh(path)
            except PlayerError as failure:
                assert isinstance(failure, MeshFormatError | FileReadError), repr(failure)
                message = str(failure)
                assert path.name in message and "\n" not in message, message
                meshes = []
    finally:
        logging.getLogger("trimesh").removeHandler(records)
    # A file it refers to that cannot be read is left out with a MissingFileWarning naming both.
    missing = [str(w.message) for w in caught if issubclass(w.category, MissingFileWarning)]
    assert all(message.startswith(f"{path}: drawn without ") for message in missing), missing
    assert not [w for w in caught if not issubclass(w.category, MissingFileWarning)], [
        str(warning.message) for warning in caught
    ]
    assert not records.records, [record.getMessage() for record in records.records]
    assert time.monotonic() - started < 10.0, "loading took too long"
    for mesh in meshes:
        check_mesh(mesh)
    return meshes


def triangles_of(meshes: list[MeshData]) -> np.ndarray:
    """(F, 3, 3) corner positions of every triangle, mesh after mesh."""
    return np.concatenate([mesh.positions[mesh.indices] for mesh in meshes])


@pytest.mark.parametrize("name", sorted(BASES))
def test_base_files_load(folder: Path, name: str) -> None:
    path = folder / name
    path.write_bytes(BASES[name])
    (mesh,) = loads_or_fails_cleanly(path)
    assert len(mesh.indices) == (3 if name.endswith((".obj", ".off")) else len(PLY_FACES))
    if name.endswith(".ply"):
        assert mesh.colors is not None
    if name in ("base.obj", "material.obj"):
        assert mesh.uvs is not None
    if name == "material.obj":
        assert mesh.texture is not None and mesh.texture.shape == (1, 2, 4)
        np.testing.assert_allclose(mesh.base_color, [0.5, 0.25, 1.0, 1.0], atol=1 / 255)


# -- random valid triangle soups ------------------------------------------------------------------
coordinate = st.floats(-1e4, 1e4, width=32) | st.floats(width=32, allow_nan=False, allow_infinity=False)
unit = st.floats(-1.0, 1.0, width=32)


@st.composite
def soups(draw: st.DrawFn) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (V, 3) float32 values as float64, faces (F, 3) indices into them)."""
    count = draw(st.integers(3, 12))
    vertices = draw(st.lists(st.tuples(coordinate, coordinate, coordinate), min_size=count, max_size=count))
    faces = draw(st.lists(st.tuples(*[st.integers(0, count - 1)] * 3), min_size=1, max_size=10))
    return np.array(vertices, dtype=np.float64), np.array(faces, dtype=np.int64)


def obj_text(
    vertices: np.ndarray,
    faces: np.ndarray,
    relative: list[bool],
    form: str,
    uvs: np.ndarray,
    normals: np.ndarray,
) -> bytes:
    """An OBJ of the soup; corners as ``form`` ('v', 'v/vt', 'v//vn', 'v/vt/vn') with one texture
    coordinate and normal per vertex; each face written after its vertices, relative ones with
    negative indices."""
    lines = [f"v {x!r} {y!r} {z!r}" for x, y, z in vertices.tolist()]
    lines += [f"vt {u!r} {v!r}" for u, v in uvs.tolist()] if "vt" in form else []
    lines += [f"vn {x!r} {y!r} {z!r}" for x, y, z in normals.tolist()] if "vn" in form else []
    for face, negative in zip(faces.tolist(), relative, strict=True):
        corners = [str(index - len(vertices) if negative else index + 1) for index in face]
        pattern = {"v": "{0}", "v/vt": "{0}/{0}", "v//vn": "{0}//{0}", "v/vt/vn": "{0}/{0}/{0}"}[form]
        lines.append("f " + " ".join(pattern.format(corner) for corner in corners))
    return ("\n".join(lines) + "\n").encode()


def ascii_ply(vertices: np.ndarray, faces: np.ndarray) -> bytes:
    header = (
        f"ply\nformat ascii 1.0\nelement vertex {len(vertices)}\n"
        "property float x\nproperty float y\nproperty float z\n"
        f"element face {len(faces)}\nproperty list uchar int vertex_indices\nend_header\n"
    )
    rows = [f"{x!r} {y!r} {z!r}" for x, y, z in vertices.tolist()]
    rows += [f"3 {a} {b} {c}" for a, b, c in faces.tolist()]
    return (header + "\n".join(rows) + "\n").encode()


def off_text(vertices: np.ndarray, faces: np.ndarray) -> bytes:
    lines = ["OFF", f"{len(vertices)} {len(faces)} 0"]
    lines += [f"{x!r} {y!r} {z!r}" for x, y, z in vertices.tolist()]
    lines += [f"3 {a} {b} {c}" for a, b, c in faces.tolist()]
    return ("\n".join(lines) + "\n").encode()


@VALID
@given(soups(), st.sampled_from(("ply-ascii", "ply-little", "ply-big", "off", "stl-ascii", "stl")))
def test_random_triangle_soups_load_as_written(
    folder: Path, soup: tuple[np.ndarray, np.ndarray], kind: str
) -> None:
    vertices, faces = soup
    triangles = vertices[faces]
    if kind == "ply-ascii":
        content = ascii_ply(vertices, faces)
    elif kind.startswith("ply-"):
        content = binary_ply(vertices.tolist(), faces.tolist(), order="<" if kind == "ply-little" else ">")
    elif kind == "off":
        content = off_text(vertices, faces)
    else:
        content = ascii_stl(triangles) if kind == "stl-ascii" else binary_stl(triangles)
    path = folder / f"soup.{kind.split('-')[0]}"
    path.write_bytes(content)
    meshes = loads_or_fails_cleanly(path)
    np.testing.assert_array_equal(triangles_of(meshes), triangles.astype(np.float32))
    if kind in ("ply-little", "ply-big"):
        (mesh,) = meshes
        encoded = np.array([200, 100, 50]) / 255  # the file's sRGB bytes, in linear light (IEC 61966-2-1)
        linear = np.where(encoded <= 0.04045, encoded / 12.92, ((encoded + 0.055) / 1.055) ** 2.4)
        colour = np.tile([*linear, 1.0], (len(mesh.positions), 1))
        np.testing.assert_allclose(mesh.colors, colour, atol=1e-6)


@VALID
@given(soups(), st.sampled_from(("v", "v/vt", "v//vn", "v/vt/vn")), st.data())
def test_random_obj_soups_load_as_written(
    folder: Path, soup: tuple[np.ndarray, np.ndarray], form: str, data: st.DataObject
) -> None:
    vertices, faces = soup
    relative = data.draw(st.lists(st.booleans(), min_size=len(faces), max_size=len(faces)))
    uvs = np.array(data.draw(st.lists(st.tuples(unit, unit), min_size=len(vertices), max_size=len(vertices))))
    normals = np.array(
        data.draw(st.lists(st.tuples(unit, unit, unit), min_size=len(vertices), max_size=len(vertices)))
    )
    path = folder / "soup.obj"
    path.write_bytes(obj_text(vertices, faces, relative, form, uvs, normals))
    (mesh,) = loads_or_fails_cleanly(path)
    np.testing.assert_array_equal(mesh.positions[mesh.indices], vertices[faces].astype(np.float32))
    if "vt" in form:  # MeshData's v runs down from the image's top
        expected = np.column_stack([uvs[:, 0], 1.0 - uvs[:, 1]])[faces]
        np.testing.assert_allclose(mesh.uvs[mesh.indices], expected, atol=1e-6)
    else:
        assert mesh.uvs is None
    if "vn" in form:
        lengths = np.linalg.norm(normals, axis=1, keepdims=True)
        unit_normals = np.where(lengths > 1e-30, normals / np.where(lengths > 0, lengths, 1.0), 0.0)
        np.testing.assert_allclose(mesh.normals[mesh.indices], unit_normals[faces], atol=1e-5)


# -- mutations of valid files: only documented errors ---------------------------------------------
NUMBERS = [
    b"nan",
    b"NaN",
    b"-nan",
    b"inf",
    b"-inf",
    b"Infinity",
    b"1e309",
    b"-1e309",
    b"1e39",
    b"3.5e38",
    b"-0",
    b"0",
    b"-1",
    b"-7",
    b"7",
    b"255",
    b"256",
    b"65536",
    b"2147483648",
    b"4294967296",
    b"99999999999999999999",
    b"-99999999999",
    b"1e5",
    b"0x10",
    b"1.5",
]
NOISE = (
    st.binary(max_size=6)
    | st.sampled_from(NUMBERS)
    | st.sampled_from(
        [
            b" ",
            b"\n",
            b"\r\n",
            b"/",
            b"//",
            b"\t",
            b"\xff",
            b"\0",
            b"#",
            b"f ",
            b"v ",
            b"vt ",
            b"vn ",
            b"facet normal ",
            b"vertex ",
            b"endloop\n",
            b"end_header\n",
            b"element face 9\n",
            b"property list uchar int vertex_indices\n",
            b"property double w\n",
            b"OFF\n",
            b"solid ",
            b"\\\n",
            b"usemtl other\n",
            b"o name\n",
            b"3 0 1 2\n",
            b"4 0 1 2 3\n",
            b"vertex 0 0 0\n",
            b"element vertex 4294967295\n",
            b"facet normal 0 0 1\nouter loop\n",
        ]
    )
)
MUTATION = mutation(NOISE)


@FUZZ
@given(st.sampled_from(sorted(BASES)), st.lists(MUTATION, min_size=1, max_size=4))
def test_mutated_meshes_raise_only_documented_errors(
    folder: Path, name: str, mutations: list[tuple[str, float, bytes]]
) -> None:
    path = folder / f"mutated.{name.split('.')[1]}"
    path.write_bytes(mutated(BASES[name], mutations))
    loads_or_fails_cleanly(path)


@FUZZ
@given(st.lists(MUTATION, min_size=1, max_size=4))
def test_mutated_materials_raise_only_documented_errors(
    folder: Path, mutations: list[tuple[str, float, bytes]]
) -> None:
    (folder / "mutated.mtl").write_bytes(mutated(MTL, mutations))
    path = folder / "uses_mutated.obj"
    path.write_bytes(BASES["material.obj"].replace(b"fuzz.mtl", b"mutated.mtl"))
    loads_or_fails_cleanly(path)


TEXT_BASES = sorted(name for name in BASES if name.split(".")[0] in ("base", "plain", "ascii"))


@FUZZ
@given(
    st.sampled_from(TEXT_BASES),
    st.lists(
        st.tuples(st.integers(0, 10**6), st.sampled_from([n.decode() for n in NUMBERS])),
        min_size=1,
        max_size=3,
    ),
)
def test_number_tokens_replaced_raise_only_documented_errors(
    folder: Path, name: str, changes: list[tuple[int, str]]
) -> None:
    lines = BASES[name].decode().split("\n")
    tokens = [
        (row, column)
        for row, line in enumerate(lines)
        for column, token in enumerate(line.split(" "))
        if token[:1].isdigit() or token[:1] == "-"
    ]
    rows = [line.split(" ") for line in lines]
    for where, number in changes:
        row, column = tokens[where % len(tokens)]
        if "/" in rows[row][column] and where % 2:  # an OBJ corner: replace one of v/vt/vn
            parts = rows[row][column].split("/")
            parts[where % len(parts)] = number
            rows[row][column] = "/".join(parts)
        else:
            rows[row][column] = number
    path = folder / f"tokens.{name.split('.')[1]}"
    path.write_text("\n".join(" ".join(row) for row in rows))
    loads_or_fails_cleanly(path)


SPECIAL_FLOATS = [float("nan"), float("inf"), float("-inf"), 3.4e38, -3.4e38, 1e-45, -0.0]
SPECIAL_INTS = [-1, 5, 255, 2**31 - 1, -(2**31), 2**24]


@FUZZ
@given(
    st.sampled_from(("little.ply", "big.ply", "binary.stl")),
    st.lists(
        st.tuples(
            st.integers(0, 10**6),
            st.sampled_from(SPECIAL_FLOATS) | st.sampled_from(SPECIAL_INTS) | st.integers(0, 255),
        ),
        min_size=1,
        max_size=4,
    ),
)
def test_binary_bodies_patched_raise_only_documented_errors(
    folder: Path, name: str, patches: list[tuple[int, float | int]]
) -> None:
    data = bytearray(BASES[name])
    start = data.index(b"end_header\n") + len(b"end_header\n") if name.endswith(".ply") else 80
    order = ">" if name == "big.ply" else "<"
    for where, value in patches:
        at = start + where % (len(data) - start)
        if isinstance(value, float):
            raw = struct.pack(f"{order}f", value)
        elif 0 <= value <= 255 and value not in SPECIAL_INTS:
            raw = bytes([value])
        else:
            raw = struct.pack(f"{order}i", value)
        data[at : at + len(raw)] = raw
    path = folder / f"patched.{name.split('.')[1]}"
    path.write_bytes(bytes(data[: len(BASES[name]) + 3]))
    loads_or_fails_cleanly(path)


# -- files with counts cut short or missing a token: fail, or every triangle is still there ------
COUNTED = ("ascii.ply", "little.ply", "big.ply", "ascii.stl", "binary.stl", "base.off")
ORIGINAL: dict[str, np.ndarray] = {}


def fails_or_gives(path: Path, name: str) -> None:
    """``path`` fails to load or gives the triangles of the base file ``name``."""
    if name not in ORIGINAL:
        base = path.with_name(name)
        base.write_bytes(BASES[name])
        ORIGINAL[name] = triangles_of(load_mesh(base))
    meshes = loads_or_fails_cleanly(path)
    if meshes:
        np.testing.assert_array_equal(triangles_of(meshes), ORIGINAL[name])


@FUZZ
@given(st.sampled_from(COUNTED), st.floats(0, 1, exclude_max=True))
def test_counted_files_cut_short_fail_or_keep_every_triangle(folder: Path, name: str, where: float) -> None:
    data = BASES[name]
    path = folder / f"short.{name.split('.')[1]}"
    path.write_bytes(data[: int(where * len(data))])
    fails_or_gives(path, name)


@FUZZ
@given(st.sampled_from(("ascii.ply", "ascii.stl", "base.off")), st.integers(0, 10**6))
def test_counted_text_without_one_token_fails_or_keeps_every_triangle(
    folder: Path, name: str, which: int
) -> None:
    lines = [line.split(" ") for line in BASES[name].decode().split("\n")]
    tokens = [(row, column) for row, words in enumerate(lines) for column, word in enumerate(words) if word]
    row, column = tokens[which % len(tokens)]
    del lines[row][column]
    path = folder / f"token.{name.split('.')[1]}"
    path.write_text("\n".join(" ".join(words) for words in lines))
    fails_or_gives(path, name)


@FUZZ
@given(st.sampled_from(("base.obj", "plain.obj")), st.integers(0, 10**6))
def test_obj_vertex_data_without_one_token_fails(folder: Path, name: str, which: int) -> None:
    """A v or vn row without one of its numbers, or any vertex row without its keyword."""
    lines = [line.split(" ") for line in BASES[name].decode().split("\n")]
    tokens = [
        (row, column)
        for row, words in enumerate(lines)
        if words[0] in ("v", "vt", "vn")
        for column in range(1 if words[0] == "vt" else len(words))  # 'vt u' alone is valid
    ]
    row, column = tokens[which % len(tokens)]
    del lines[row][column]
    path = folder / f"token.{name.split('.')[1]}"
    path.write_text("\n".join(" ".join(words) for words in lines))
    assert loads_or_fails_cleanly(path) == [], "a vertex row without one of its values loaded"


@FUZZ
@given(
    st.sampled_from(("ascii.ply", "little.ply", "big.ply", "base.off", "binary.stl")),
    st.sampled_from(("vertex", "face")),
    st.integers(0, 2**32 + 1) | st.sampled_from([0, 1, 2, 4, 6, 2**31 - 1, 2**31, 2**32 - 1, 10**12]),
)
def test_header_counts_changed_fail_fast_or_keep_every_triangle(
    folder: Path, name: str, element: str, count: int
) -> None:
    data = BASES[name]
    if name.endswith(".ply"):
        old = f"element {element} {len(SQUARE) if element == 'vertex' else len(PLY_FACES)}\n".encode()
        data = data.replace(old, f"element {element} {count}\n".encode())
    elif name == "base.off":
        data = data.replace(b"5 2 0", b"%d 2 0" % count if element == "vertex" else b"5 %d 0" % count)
    else:
        data = data[:80] + struct.pack("<I", count % 2**32) + data[84:]
    path = folder / f"counts.{name.split('.')[1]}"
    path.write_bytes(data)
    fails_or_gives(path, name)
