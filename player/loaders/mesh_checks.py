"""Strict checks of OBJ, PLY, STL and OFF files, made before trimesh parses them.

trimesh's readers are lenient in ways that give a wrong mesh without a word: a PLY or OFF file
cut short loads with the rows it has, an ASCII PLY index 2.5 becomes 2 and 300 in a uchar 44,
an OBJ face index 0 wraps to the last vertex and texture coordinates a face refers to past the
end are dropped, an STL facet with four vertices shifts every later triangle. These functions
read each file's structure the way trimesh will read it and raise ``MeshFormatError`` naming
the file and the line (or row) at fault; ``clean_obj`` returns the OBJ rewritten so that
trimesh reads it as the format defines it.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from player.errors import MeshFormatError


def _error(file: Path, where: str, reason: str) -> MeshFormatError:
    return MeshFormatError(str(file), where, reason)


def _is_count(word: str) -> bool:
    """True for a plain decimal count (ASCII digits only: Python's int() reads others too)."""
    return word.isascii() and word.isdigit()


def _utf8(file: Path, data: bytes, start: int = 0) -> str:
    """``data`` as UTF-8 text; a bad byte is reported by its offset in the file."""
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as failure:
        raise _error(file, f"byte {start + failure.start}", "not valid UTF-8 text") from None


# -- OBJ ------------------------------------------------------------------------------------------
#: Statements passed on to trimesh besides vertex data and faces (materials, names, smoothing).
OBJ_KEPT = frozenset({"mtllib", "usemtl", "o", "g", "s"})
#: How many numbers each vertex statement takes (v: x y z, x y z w or x y z r g b).
OBJ_WIDTHS = {"v": (3, 4, 6), "vt": (1, 2, 3), "vn": (3,)}
OBJ_NAMES = {"v": "vertex", "vt": "texture coordinate", "vn": "normal"}
OBJ_VALUES = {"v": "vertex positions", "vt": "texture coordinates", "vn": "vertex normals"}
#: The corner forms '1', '1/2', '1//3' and '1/2/3' as the parts they split into (given or empty).
OBJ_CORNERS = {(True,), (True, True), (True, False, True), (True, True, True)}
Form = tuple[bool, bool, bool]  # which of v, vt, vn a face's corners give
Corners = list[tuple[int, int, int]]  # (v, vt, vn) of each corner, 1-based, 0 when not given
_INDEX = "[1-9][0-9]{0,17}"
#: Faces of plain positive indices (the common case) by form: matched whole, range-checked all
#: together at the end. Other faces are read corner by corner.
OBJ_PLAIN_FACES = {
    form: re.compile(rf"(?:\s+{corner}){{3,}}")
    for form, corner in (
        ((True, False, False), _INDEX),
        ((True, True, False), f"{_INDEX}/{_INDEX}"),
        ((True, False, True), f"{_INDEX}//{_INDEX}"),
        ((True, True, True), f"{_INDEX}/{_INDEX}/{_INDEX}"),
    )
}
OBJ_FORMS = list(OBJ_PLAIN_FACES)
#: The form (its place in OBJ_FORMS) of a plain corner by (slashes, whether it holds '//').
OBJ_FORM_OF = {(0, False): 0, (1, False): 1, (2, True): 2, (2, False): 3}


def clean_obj(file: Path, data: bytes) -> bytes:
    """The OBJ checked and rewritten for trimesh: face indices absolute and in range, vertex rows
    of one width, and per material texture coordinates and normals only where every face has
    them (trimesh misreads 'v/vt' and 'v//vn' faces mixed under one material); comments and
    statements trimesh does not read are left out."""
    obj = _Obj(file)
    for number, line in _obj_lines(data):
        keyword = line.split(None, 1)[0]
        rest = line[len(keyword) :].lstrip()
        if keyword in obj.counts:
            obj.add_data(number, keyword, rest)
        elif keyword == "f":
            obj.add_face(number, line, rest)
        elif keyword in OBJ_KEPT:
            if "usemtl " in rest or ("mtllib" in rest and keyword != "mtllib"):
                # trimesh looks for these words anywhere in the text
                reason = f"a name must not hold 'usemtl ' or 'mtllib': {rest[:40]!r}"
                raise _error(file, f"line {number}", reason)
            if keyword == "usemtl":
                obj.material = obj.materials.setdefault(rest, len(obj.materials))
            obj.lines.append(f"{keyword} {rest}")
        elif keyword != "vp" and (keyword[0] in "vfVF" or not keyword[0].isalpha()):
            # most likely a vertex or face statement that lost its space or its keyword
            raise _error(file, f"line {number}", f"unknown statement {keyword[:20]!r}")
    return obj.text()


def _obj_lines(data: bytes) -> Iterator[tuple[int, str]]:
    """(line number, text) of every statement, comments cut and continued lines ('\\' at the
    end) joined. Text that is not UTF-8 is read as Latin-1, which keeps every byte."""
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError:
        text = data.decode("latin-1")
    pending, start = "", 0
    continued = "\\" in text
    for number, raw in enumerate(text.split("\n"), 1):
        if continued:
            if raw.endswith(("\\", "\\\r")):
                pending, start = pending + raw.rstrip("\r")[:-1] + " ", start or number
                continue
            if pending:
                raw, number, pending, start = pending + raw, start, "", 0
        line = (raw[: raw.index("#")] if "#" in raw else raw).strip()
        if line:
            yield number, line


@dataclass
class _Obj:
    """What ``clean_obj`` gathers, row records in flat lists of numbers and text (millions of
    small tuples would make Python's garbage collector the slowest part of a large file)."""

    file: Path
    lines: list[str] = field(default_factory=list)  # the rewritten file
    counts: dict[str, int] = field(default_factory=lambda: {"v": 0, "vt": 0, "vn": 0})
    data_at: list[int] = field(default_factory=list)  # each v, vt, vn row: where in ``lines``,
    data_line: list[int] = field(default_factory=list)  # its line number and values
    numbers: list[str] = field(default_factory=list)
    widths: set[int] = field(default_factory=set)  # of the v rows
    face_at: list[int] = field(default_factory=list)  # each face: where, line number, form, material
    face_line: list[int] = field(default_factory=list)
    face_form: list[int] = field(default_factory=list)
    face_material: list[int] = field(default_factory=list)
    read: dict[int, Corners] = field(default_factory=dict)  # faces read corner by corner
    plain: list[list[str]] = field(default_factory=lambda: [[] for _ in OBJ_FORMS])  # by form
    materials: dict[str, int] = field(default_factory=lambda: {"": 0})
    material: int = 0
    #: the materials with a face that gives no texture coordinates, and with one that gives no normals
    without: tuple[set[int], set[int]] = field(default_factory=lambda: (set(), set()))

    def add_data(self, number: int, keyword: str, rest: str) -> None:
        count = len(rest.split())
        if count not in OBJ_WIDTHS[keyword]:
            widths = " or ".join(map(str, OBJ_WIDTHS[keyword])).replace(" or ", ", ", keyword == "v")
            raise _error(self.file, f"line {number}", f"'{keyword}' takes {widths} numbers, not {count}")
        self.counts[keyword] += 1
        self.data_at.append(len(self.lines))
        self.data_line.append(number)
        self.numbers.append(rest)
        if keyword == "v":
            self.widths.add(count)
        self.lines.append(f"{keyword} {rest} 0" if keyword == "vt" and count == 1 else f"{keyword} {rest}")

    def add_face(self, number: int, line: str, rest: str) -> None:
        first = rest.split(None, 1)[0] if rest else ""
        code = OBJ_FORM_OF.get((first.count("/"), "//" in first), -1)
        if code >= 0 and OBJ_PLAIN_FACES[OBJ_FORMS[code]].fullmatch(line, 1):
            self.plain[code].append(rest)
            form = OBJ_FORMS[code]
        else:
            form, self.read[len(self.face_at)] = _obj_face(self.file, number, rest.split(), self.counts)
            code = OBJ_FORMS.index(form)
        if not form[1]:
            self.without[0].add(self.material)
        if not form[2]:
            self.without[1].add(self.material)
        self.face_at.append(len(self.lines))
        self.face_line.append(number)
        self.face_form.append(code)
        self.face_material.append(self.material)
        self.lines.append(f"f {rest}")

    def text(self) -> bytes:
        """The rewritten file, once every value and index is checked."""
        _obj_check_numbers(self.file, self.numbers, self.data_line, [self.lines[at] for at in self.data_at])
        if len(self.widths) > 1:  # colours (or w) only where every v row has them
            for at in self.data_at:
                if self.lines[at].startswith("v "):
                    self.lines[at] = " ".join(self.lines[at].split()[:4])
        recheck = {
            code
            for code, texts in enumerate(self.plain)
            if not _in_range(texts, OBJ_FORMS[code], self.counts)
        }
        # The faces to rewrite, found for all at once: those read corner by corner, those of a
        # form with an index out of range, and those whose material drops an attribute they give.
        forms, codes = np.array(OBJ_FORMS), np.array(self.face_form, dtype=np.int64)
        materials = np.array(self.face_material, dtype=np.int64)
        keep_vt = ~np.isin(materials, list(self.without[0]))
        keep_vn = ~np.isin(materials, list(self.without[1]))
        rewrite = (keep_vt != forms[codes, 1]) | (keep_vn != forms[codes, 2]) | np.isin(codes, list(recheck))
        rewrite[list(self.read)] = True
        for face in np.flatnonzero(rewrite).tolist():
            at, number, material = self.face_at[face], self.face_line[face], self.face_material[face]
            keep = (material not in self.without[0], material not in self.without[1])
            corners = (
                self.read.get(face)
                or _obj_face(self.file, number, self.lines[at].split()[1:], self.counts)[1]
            )
            self.lines[at] = "f " + _obj_corners(self.file, number, corners, self.counts, keep)
        return ("\n".join(self.lines) + "\n").encode()


def _obj_check_numbers(file: Path, numbers: list[str], line_numbers: list[int], rows: list[str]) -> None:
    """Refuse vertex data (each row's values as text) that is not numbers, or not finite: checked
    all at once, then row by row (``rows`` their lines) to name the first bad one."""
    try:
        if np.isfinite(np.array(" ".join(numbers).split(), dtype=np.float64)).all():
            return
    except ValueError:
        pass
    for text, number, row in zip(numbers, line_numbers, rows, strict=True):
        values = text.split()
        for position, value in enumerate(values):
            try:
                good = math.isfinite(float(value))
            except ValueError:
                raise _error(file, f"line {number}", f"{value[:20]!r} is not a number") from None
            if not good:
                colour = row.startswith("v ") and len(values) == 6 and position >= 3
                what = "vertex colours" if colour else OBJ_VALUES[row.split(None, 1)[0]]
                raise _error(file, f"line {number}", f"{what} contain NaN or infinity ({value[:20]!r})")


def _obj_face(file: Path, number: int, values: list[str], counts: dict[str, int]) -> tuple[Form, Corners]:
    """The form and corners of a face; relative (negative) indices count back from the data
    read so far, as the format defines."""
    where = f"line {number}"
    if len(values) < 3:
        raise _error(file, where, f"a face needs at least 3 corners, not {len(values)}")
    corners = []
    shape = None
    for corner in values:
        parts = corner.split("/")
        while len(parts) > 1 and not parts[-1]:  # '1/2/', '1//' and '1/' as exporters write them
            parts.pop()
        if shape is not None and tuple(bool(part) for part in parts) != shape:
            raise _error(file, where, "the corners of one face mix forms (such as '1/2' and '3')")
        shape = tuple(bool(part) for part in parts)
        if shape not in OBJ_CORNERS:
            raise _error(file, where, f"malformed face corner {corner[:20]!r}")
        indices = [0, 0, 0]
        for slot, (part, kind) in enumerate(zip(parts, ("v", "vt", "vn"), strict=False)):
            if not part:
                continue
            try:
                index = int(part)
            except ValueError:
                raise _error(file, where, f"{part[:20]!r} is not an index") from None
            if index == 0:
                raise _error(file, where, f"{OBJ_NAMES[kind]} index 0 (OBJ counts from 1)")
            if index < 0:
                index += counts[kind] + 1
                if index < 1:
                    raise _error(file, where, f"{OBJ_NAMES[kind]} index {part} reaches before the first one")
            indices[slot] = index
        corners.append((indices[0], indices[1], indices[2]))
    _, vt, vn = corners[0]
    return (True, vt > 0, vn > 0), corners


def _in_range(texts: list[str], form: Form, counts: dict[str, int]) -> bool:
    """Whether plain faces (their corners as text, all of ``form``) refer only to data the file has."""
    if not texts:
        return True
    kinds = [kind for kind, given in zip(("v", "vt", "vn"), form, strict=True) if given]
    indices = np.array(" ".join(texts).replace("/", " ").split(), dtype=np.int64).reshape(-1, len(kinds))
    return all(int(indices[:, column].max()) <= counts[kind] for column, kind in enumerate(kinds))


def _obj_corners(
    file: Path, number: int, corners: Corners, counts: dict[str, int], keep: tuple[bool, bool]
) -> str:
    """A face's corners as 'v', 'v/vt', 'v//vn' or 'v/vt/vn' (texture coordinates and normals as
    ``keep`` says), checked against how many of each the whole file has."""
    for indices in corners:
        for index, kind in zip(indices, ("v", "vt", "vn"), strict=True):
            if index > counts[kind]:
                reason = f"a face refers to {OBJ_NAMES[kind]} {index}, but the file has {counts[kind]}"
                raise _error(file, f"line {number}", reason)
    use_vt, use_vn = keep
    if use_vn:
        return " ".join(f"{v}/{vt if use_vt else ''}/{vn}" for v, vt, vn in corners)
    if use_vt:
        return " ".join(f"{v}/{vt}" for v, vt, _ in corners)
    return " ".join(str(v) for v, _, _ in corners)


# -- PLY ------------------------------------------------------------------------------------------
#: PLY type names (as trimesh reads them) and their numpy codes.
PLY_TYPES = {
    "char": "i1",
    "uchar": "u1",
    "short": "i2",
    "ushort": "u2",
    "int": "i4",
    "uint": "u4",
    "int8": "i1",
    "uint8": "u1",
    "int16": "i2",
    "uint16": "u2",
    "int32": "i4",
    "uint32": "u4",
    "int64": "i8",
    "uint64": "u8",
    "float": "f4",
    "float16": "f2",
    "float32": "f4",
    "double": "f8",
    "float64": "f8",
}
PLY_FORMATS = {"ascii": "", "binary_little_endian": "<", "binary_big_endian": ">"}
#: Names trimesh reads a face's corner list from.
PLY_CORNERS = ("vertex_indices", "vertex_index")


@dataclass(frozen=True)
class PlyProperty:
    """One property of a PLY element: ``dtype`` its values' numpy code, ``count`` the code of a
    list's length (None for a single value)."""

    name: str
    dtype: str
    count: str | None = None


@dataclass
class PlyElement:
    name: str
    rows: int
    properties: list[PlyProperty] = field(default_factory=list)


def check_ply(file: Path, data: bytes) -> None:
    """A PLY whose header is well formed and whose body holds exactly the rows it declares, with
    values that fit their types (finite floats, integers in range, faces of 3 or more corners)."""
    endian, elements, body_start, lines = _ply_header(file, data)
    body = data[body_start:]
    if endian:
        _check_ply_binary(file, elements, body, endian)
    else:
        _check_ply_ascii(file, elements, _utf8(file, body, body_start), lines + 1)


def _ply_header(file: Path, data: bytes) -> tuple[str, list[PlyElement], int, int]:
    """(byte order, '' for ASCII; elements; where the body starts; header lines)."""
    elements: list[PlyElement] = []
    endian = ""
    position = number = 0
    while True:
        end = data.find(b"\n", position)
        if end < 0:
            raise _error(file, "", "the header has no 'end_header' line")
        words = _utf8(file, data[position:end], position).split()
        position, number = end + 1, number + 1
        where = f"line {number}"
        if number == 1:
            if words != ["ply"]:
                raise _error(file, where, "not a PLY file (it does not start with 'ply')")
        elif number == 2:
            if len(words) != 3 or words[0] != "format" or words[1] not in PLY_FORMATS:
                raise _error(
                    file, where, "expected 'format ascii|binary_little_endian|binary_big_endian 1.0'"
                )
            endian = PLY_FORMATS[words[1]]
        elif "end_header" in words:  # trimesh stops at the first line holding it
            if words != ["end_header"]:
                raise _error(file, where, "'end_header' must stand alone on its line")
            for element in elements:
                if element.rows and not element.properties:
                    raise _error(file, "", f"element {element.name!r} has rows but no properties")
            return endian, elements, position, number
        elif words[:1] in (["comment"], ["obj_info"]):
            continue
        elif len(words) == 3 and words[0] == "element" and _is_count(words[2]):
            if any(element.name == words[1] for element in elements):
                raise _error(file, where, f"element {words[1]!r} is declared twice")
            elements.append(PlyElement(words[1], int(words[2])))
        elif words[:1] == ["property"] and elements:
            elements[-1].properties.append(_ply_property(file, where, words, elements[-1]))
        else:
            raise _error(file, where, f"not a PLY header line: {' '.join(words)[:40]!r}")


def _ply_property(file: Path, where: str, words: list[str], element: PlyElement) -> PlyProperty:
    if len(words) == 3 and words[1] in PLY_TYPES:
        found = PlyProperty(words[2], PLY_TYPES[words[1]])
    elif (
        len(words) == 5
        and words[1] == "list"
        and PLY_TYPES.get(words[2], "f")[0] in "iu"
        and words[3] in PLY_TYPES
    ):
        found = PlyProperty(words[4], PLY_TYPES[words[3]], PLY_TYPES[words[2]])
    else:
        raise _error(file, where, f"malformed property: {' '.join(words)[:40]!r}")
    if any(known.name == found.name for known in element.properties):
        raise _error(file, where, f"property {found.name!r} of {element.name!r} is declared twice")
    return found


def _check_ply_ascii(file: Path, elements: list[PlyElement], text: str, first_line: int) -> None:
    """One line per row (as trimesh reads them), each with exactly the values its properties
    take, then nothing but blank lines."""
    lines = text.splitlines()
    row = 0
    for element in elements:
        if row + element.rows > len(lines):
            reason = f"the file ends after {len(lines) - row} of its {element.rows} {element.name} rows"
            raise _error(file, "", reason)
        _check_ply_rows(file, element, lines[row : row + element.rows], first_line + row)
        row += element.rows
    for extra, line in enumerate(lines[row:]):
        if line.strip():
            where = f"line {first_line + row + extra}"
            raise _error(file, where, "data after the last element the header declares")


def _check_ply_rows(file: Path, element: PlyElement, lines: list[str], first_line: int) -> None:
    """The rows of an element: as one table when they all have the first row's layout (the
    common case), else (or to name the first bad one) row by row."""
    if not lines:
        return
    layout = _check_ply_row(file, f"line {first_line}", lines[0].split(), element)
    if all(len(line.split()) == len(layout) for line in lines) and _ply_table_fits(lines, layout):
        return
    for offset, line in enumerate(lines):
        _check_ply_row(file, f"line {first_line + offset}", line.split(), element)


def _ply_table_fits(lines: list[str], layout: list[str | None]) -> bool:
    """Whether rows of ``layout`` (each column's type; None for a list's length, which must be
    the first row's) hold values that fit their types."""
    try:
        table = np.array(" ".join(lines).split(), dtype=np.float64).reshape(len(lines), len(layout))
    except ValueError:
        return False
    for code in set(layout):
        columns = table[:, [column for column, kind in enumerate(layout) if kind == code]]
        if code is None:
            fits = (columns == columns[0]).all()
        else:
            low, high = PLY_LIMITS[code]
            fits = ((columns >= low) & (columns <= high)).all()  # False for NaN
            fits = fits and (code[0] == "f" or (columns == np.floor(columns)).all())
        if not fits:
            return False
    return True


def _check_ply_row(file: Path, where: str, words: list[str], element: PlyElement) -> list[str | None]:
    """Check one ASCII row; its layout (each value's type, None for a list's length)."""
    layout: list[str | None] = []
    for prop in element.properties:
        length = 1
        if prop.count is not None:
            if len(layout) >= len(words):
                raise _error(file, where, f"the row ends before {element.name} property {prop.name!r}")
            length = int(_ply_number(file, where, words[len(layout)], prop.count, prop.name))
            _check_length(file, where, element, prop, length)
            layout.append(None)
        if len(layout) + length > len(words):
            raise _error(file, where, f"the row ends inside {element.name} property {prop.name!r}")
        for word in words[len(layout) : len(layout) + length]:
            _ply_number(file, where, word, prop.dtype, prop.name)
        layout += [prop.dtype] * length
    if len(layout) != len(words):
        reason = f"the row has {len(words)} values, the {element.name} properties take {len(layout)}"
        raise _error(file, where, reason)
    return layout


#: (lowest, highest) value of every PLY type.
PLY_LIMITS = {
    code: (float(limits.min), float(limits.max))
    for code in set(PLY_TYPES.values())
    for limits in [np.finfo(code) if code[0] == "f" else np.iinfo(code)]
}


def _ply_number(file: Path, where: str, word: str, dtype: str, name: str) -> float:
    """An ASCII PLY value that fits ``dtype``: a finite float in range, or an integer in range."""
    try:
        value = float(word)
    except ValueError:
        raise _error(file, where, f"{name}: {word[:20]!r} is not a number") from None
    low, high = PLY_LIMITS[dtype]
    if not low <= value <= high:  # also False for NaN
        raise _error(file, where, f"{name}: {word[:20]} does not fit a PLY {np.dtype(dtype).name}")
    if dtype[0] != "f" and not value.is_integer():
        raise _error(file, where, f"{name}: {word[:20]} is not an integer")
    return value


def _check_length(file: Path, where: str, element: PlyElement, prop: PlyProperty, length: int) -> None:
    """A list's length: not negative, and 3 or more for a face's corners."""
    if length < 0:
        raise _error(file, where, f"{prop.name!r} has a negative length ({length})")
    if element.name == "face" and prop.name in PLY_CORNERS and length < 3:
        raise _error(file, where, f"a face needs at least 3 corners, not {length}")


def _check_ply_binary(file: Path, elements: list[PlyElement], body: bytes, endian: str) -> None:
    """Rows whose lists all have the first row's lengths (the only layout trimesh reads), finite
    floats, and exactly the bytes the rows take."""
    offset = 0
    for element in elements:
        if element.rows == 0:
            continue
        dtype = _ply_row_dtype(file, element, body, offset, endian)
        if element.rows * dtype.itemsize > len(body) - offset:
            reason = (
                f"the file ends inside its {element.rows} {element.name} rows of {dtype.itemsize} bytes"
                " (as long as the first row's lists make each)"
            )
            raise _error(file, "", reason)
        rows = np.frombuffer(body, dtype, element.rows, offset)
        for index, prop in enumerate(element.properties):
            if prop.count is not None:
                lengths = rows[f"n{index}"]
                bad = np.flatnonzero(lengths != lengths[0])
                if bad.size:
                    reason = f"{prop.name!r} has {lengths[bad[0]]} entries where row 0 has {lengths[0]}"
                    raise _error(file, f"{element.name} {bad[0]}", f"{reason} (binary PLY rows must agree)")
            values = rows[f"p{index}"]  # (rows, entries): every field is an array
            if prop.dtype[0] == "f" and not np.isfinite(values).all():
                row = int(np.flatnonzero(~np.isfinite(values).all(axis=1))[0])
                raise _error(file, f"{element.name} {row}", f"{prop.name}: not a finite number")
        offset += element.rows * dtype.itemsize
    if offset != len(body):
        raise _error(file, "", f"{len(body) - offset} bytes after the last element the header declares")


def _ply_row_dtype(file: Path, element: PlyElement, body: bytes, offset: int, endian: str) -> np.dtype:
    """The numpy type of one row, list lengths read from the element's first row."""
    fields: list[tuple] = []
    at = offset
    for index, prop in enumerate(element.properties):
        length = 1
        if prop.count is not None:
            count = np.dtype(endian + prop.count)
            if at + count.itemsize > len(body):
                raise _error(file, f"{element.name} 0", "the file ends inside the row")
            length = int(np.frombuffer(body, count, 1, at)[0])
            where = f"{element.name} 0"
            _check_length(file, where, element, prop, length)
            fields.append((f"n{index}", count))
            at += count.itemsize
            if at + length * np.dtype(prop.dtype).itemsize > len(body):  # the first row must fit
                raise _error(file, where, f"{prop.name!r} has {length} entries, more than the file holds")
        fields.append((f"p{index}", endian + prop.dtype, (length,)))
        at += length * np.dtype(prop.dtype).itemsize
    return np.dtype(fields)


# -- STL ------------------------------------------------------------------------------------------
STL_FACET = "'facet normal x y z', 'outer loop', 3 'vertex x y z' lines, 'endloop', 'endfacet'"
#: A number as trimesh reads it from a (lower-cased) ASCII STL; NaN and infinity are refused later.
_NUMBER = r"[-+]?(?:(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:e[-+]?[0-9]+)?|nan|inf(?:inity)?)"
_XYZ = rf"[ \t]+{_NUMBER}[ \t]+{_NUMBER}[ \t]+{_NUMBER}[ \t\r]*\n\s*"
_FACET = re.compile(rf"facet[ \t]+normal{_XYZ}outer[ \t]+loop\s+(?:vertex{_XYZ}){{3}}endloop\s+endfacet")
#: Words trimesh splits an ASCII solid at: each must start a line of a well-formed facet.
_STL_WORDS = ("vertex", "normal", "endfacet", "facet")


def is_binary_stl(data: bytes) -> bool:
    """True for a binary STL: exactly as long as its triangle count says (trimesh decides by the
    length too), whatever its 80-byte header says (many exporters start it with 'solid')."""
    return len(data) >= 84 and len(data) == 84 + 50 * int.from_bytes(data[80:84], "little")


def check_stl(file: Path, data: bytes) -> None:
    """A binary STL exactly as long as its triangle count says, or an ASCII STL made of
    well-formed facets (three 'vertex x y z' lines each), all inside 'solid' ... 'endsolid'."""
    if is_binary_stl(data):
        return
    # Latin-1 keeps every byte: a solid's name in another encoding is still an ASCII STL.
    text = data.decode("latin-1").lower() if data.lstrip()[:5].lower() == b"solid" else ""
    if not text:
        if len(data) < 84:
            raise _error(file, "", "too short for a binary STL and not an ASCII one ('solid ...')")
        triangles = int.from_bytes(data[80:84], "little")
        expected = 84 + 50 * triangles
        reason = f"a binary STL of {triangles} triangles has {expected} bytes, this file {len(data)}"
        raise _error(file, "", f"not an ASCII STL, and {reason}")
    inside = position = 0  # 'vertex' words inside the solids, found as trimesh finds them
    while True:
        start, end = text.find("solid", position), text.find("endsolid", position)
        if start < 0 or end < 0:
            break
        solid = text[start:end]
        facets = sum(1 for _ in _FACET.finditer(solid))
        if [solid.count(word) for word in _STL_WORDS] != [3 * facets, facets, facets, 2 * facets]:
            bad = start + _first_bad_facet(solid)
            where = f"line {text.count(chr(10), 0, bad) + 1}"
            if "\n" not in text[start:bad]:
                raise _error(file, where, "a solid's name must not hold 'facet', 'normal' or 'vertex'")
            raise _error(file, where, f"malformed facet (expected {STL_FACET})")
        inside += solid.count("vertex")
        position = end + len("endsolid")
    if text.count("vertex") != inside:
        raise _error(file, "", "'vertex' lines outside 'solid' ... 'endsolid' (is the file cut short?)")


def _first_bad_facet(solid: str) -> int:
    """Where in ``solid`` the first word of a facet that is not well formed is."""
    position = 0
    for match in [*_FACET.finditer(solid), None]:
        end = len(solid) if match is None else match.start()
        gap = solid[position:end]
        found = [gap.find(word) for word in _STL_WORDS if word in gap]
        if found:
            return position + min(found)
        position = end if match is None else match.end()
    return position


# -- OFF ------------------------------------------------------------------------------------------
_OFF_HEADER = re.compile(r"(ST)?C?N?OFF(?=\s)")


def check_off(file: Path, data: bytes) -> None:
    """An OFF whose header counts match the vertex and face lines that follow (3 or more values
    a vertex, 'n i1 .. in' with n >= 3 a face), and nothing after them."""
    header, lines = _off_lines(_utf8(file, data))
    if header is None:
        raise _error(file, "", "not an OFF file (it does not start with 'OFF')")
    counts = lines[0].split() if lines else []
    if len(counts) < 2 or not all(_is_count(word) for word in counts[:2]):
        raise _error(file, "", "the line after 'OFF' must give the vertex and face counts")
    vertices, faces = int(counts[0]), int(counts[1])
    if len(lines) - 1 < vertices + faces:
        raise _error(file, "", f"the file ends before its {vertices} vertices and {faces} faces")
    for index, line in enumerate(lines[1 : vertices + 1]):
        if len(line.split(None, 3)) < 3:
            raise _error(file, f"vertex {index}", f"a vertex needs 3 coordinates, not {len(line.split())}")
    for index, line in enumerate(lines[vertices + 1 : vertices + faces + 1]):
        words = line.split()
        corners = int(words[0]) if _is_count(words[0]) else -1
        if corners < 3 or len(words) < corners + 1:
            found = " ".join(words)[:40]
            raise _error(file, f"face {index}", f"expected 'n i1 .. in' with n >= 3, not {found!r}")
        for word in words[1 : corners + 1]:
            if not _is_count(word) or int(word) >= vertices:
                reason = f"corner {word[:20]!r} is not a vertex index (the file has {vertices}, from 0)"
                raise _error(file, f"face {index}", reason)
    if len(lines) - 1 > vertices + faces:
        raise _error(file, "", "data after the last face its header declares")


def off_triangles(data: bytes) -> bytes | None:
    """A checked OFF with every polygon fanned into triangles (trimesh fails on faces of mixed
    sizes beyond 4), or None when all faces are triangles already. Vertex rows stay as they are;
    what follows a face's indices (a face colour, which trimesh drops anyway) is left out."""
    header, lines = _off_lines(data.decode("utf-8"))
    vertices, faces = (int(word) for word in lines[0].split()[:2])
    face_lines = [line.split() for line in lines[vertices + 1 : vertices + faces + 1]]
    if all(words[0] == "3" for words in face_lines):
        return None
    triangles = []
    for words in face_lines:
        corners = words[1 : int(words[0]) + 1]
        triangles += [f"3 {corners[0]} {corners[i]} {corners[i + 1]}" for i in range(1, len(corners) - 1)]
    body = [header.group(0), f"{vertices} {len(triangles)} 0", *lines[1 : vertices + 1], *triangles]
    return ("\n".join(body) + "\n").encode("utf-8")


def off_vertex_extras(data: bytes) -> tuple[np.ndarray | None, np.ndarray | None]:
    """The per-vertex normals (V, 3) and RGBA colours (V, 4) in [0, 1] a checked ``NOFF`` /
    ``COFF`` / ``CNOFF`` file gives after each vertex's coordinates (trimesh keeps only x y z);
    None for what the header does not announce. Colours are 3 or 4 values, 0..255 when any is
    above 1, else 0..1 (Geomview's OFF)."""
    header, lines = _off_lines(data.decode("utf-8"))
    prefix = header.group(0)
    has_normals, has_colors = "N" in prefix, "C" in prefix.removeprefix("ST")
    if not (has_normals or has_colors):
        return None, None
    count = int(lines[0].split()[0])
    rows = [line.split() for line in lines[1 : count + 1]]
    normals = colors = None
    try:
        if has_normals:
            normals = np.array([[float(word) for word in row[3:6]] for row in rows])
        if has_colors:
            start = 6 if has_normals else 3
            width = min(len(row) for row in rows) - start - (2 if prefix.startswith("ST") else 0)
            width = 4 if width >= 4 else 3
            values = np.array([[float(word) for word in row[start : start + width]] for row in rows])
            if values.size and values.max() > 1.0:
                values = values / 255.0
            colors = np.concatenate([values, np.ones((len(values), 1))], axis=1) if width == 3 else values
    except ValueError:  # too few or unreadable values: the header promised what the rows lack
        raise ValueError("the vertex rows do not hold the normals or colours the header announces") from None
    for values, widths in ((normals, (3,)), (colors, (3, 4))):
        if values is not None and (
            values.ndim != 2
            or len(values) != count
            or values.shape[1] not in widths
            or not np.isfinite(values).all()
        ):
            raise ValueError("the vertex rows do not hold the normals or colours the header announces")
    return normals, None if colors is None else np.clip(colors, 0.0, 1.0)


def _off_lines(text: str) -> tuple[re.Match[str] | None, list[str]]:
    """An OFF text's header match (None: not an OFF) and its non-empty lines after the header,
    comments left out: as trimesh reads them."""
    text = _strip_comments(text).strip()
    header = _OFF_HEADER.match(text + "\n")
    if header is None:
        return None, []
    return header, [line for line in text[header.end() :].splitlines() if line.strip()]


def _strip_comments(text: str) -> str:
    """``text`` without '#' comments (to the end of their line)."""
    return re.sub(r"#[^\n]*", "", text)
