"""Decoding glTF accessors into numpy arrays, every range checked before anything is read.

``read_accessor`` returns (count, components) for SCALAR/VECn and (count, n, n) for MATn.
Matrices are stored column-major in the file (each column padded to 4 bytes for 1- and 2-byte
components, glTF 2.0 §3.6.2.4); they are returned as ordinary row-major mathematical
matrices, ``result[k, row, column]``, i.e. the transpose of the file's column-major layout.
FLOAT and ``normalized`` integer accessors give float64 (signed ``max(c / (2^(b-1) - 1), -1)``,
unsigned ``c / (2^b - 1)``); other integer accessors keep their integer type (indices, joints).
Data is viewed in place with strides (``byteStride`` interleaving), never looped over.
"""

from __future__ import annotations

from collections.abc import Collection
from dataclasses import dataclass

import numpy as np

from player.loaders.gltf.container import GltfDocument, JsonObject

BYTE, UNSIGNED_BYTE, SHORT, UNSIGNED_SHORT, UNSIGNED_INT, FLOAT = 5120, 5121, 5122, 5123, 5125, 5126
COMPONENT_DTYPES = {
    BYTE: np.dtype("<i1"),
    UNSIGNED_BYTE: np.dtype("<u1"),
    SHORT: np.dtype("<i2"),
    UNSIGNED_SHORT: np.dtype("<u2"),
    UNSIGNED_INT: np.dtype("<u4"),
    FLOAT: np.dtype("<f4"),
}
COMPONENT_NAMES = {
    BYTE: "BYTE",
    UNSIGNED_BYTE: "UNSIGNED_BYTE",
    SHORT: "SHORT",
    UNSIGNED_SHORT: "UNSIGNED_SHORT",
    UNSIGNED_INT: "UNSIGNED_INT",
    FLOAT: "FLOAT",
}
#: Components per element: a vector length, or the side of a square matrix.
TYPE_SIZES = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 2, "MAT3": 3, "MAT4": 4}
MATRIX_TYPES = frozenset({"MAT2", "MAT3", "MAT4"})
#: An accessor without a bufferView is synthesized (zeros, then sparse): at most this many bytes.
MAX_SYNTHETIC_BYTES = 256 * 1024 * 1024
SPARSE_INDEX_TYPES = (UNSIGNED_BYTE, UNSIGNED_SHORT, UNSIGNED_INT)

#: (componentType, normalized) pairs, for ``read_accessor``'s ``formats``.
Format = tuple[int, bool]
FLOAT_ONLY: tuple[Format, ...] = ((FLOAT, False),)
NORMALIZED_SIGNED: tuple[Format, ...] = ((BYTE, True), (SHORT, True))
NORMALIZED_UNSIGNED: tuple[Format, ...] = ((UNSIGNED_BYTE, True), (UNSIGNED_SHORT, True))
UNSIGNED_INTEGERS: tuple[Format, ...] = (
    (UNSIGNED_BYTE, False),
    (UNSIGNED_SHORT, False),
    (UNSIGNED_INT, False),
)


def format_name(component_type: int, normalized: bool) -> str:
    """``FLOAT`` or ``normalized UNSIGNED_BYTE``: how errors name an accessor's format."""
    return ("normalized " if normalized else "") + COMPONENT_NAMES[component_type]


@dataclass(frozen=True)
class Accessor:
    """An accessor's validated fields, and the byte layout of one of its elements."""

    index: int
    component_type: int
    type: str
    count: int
    normalized: bool
    buffer_view: int | None
    byte_offset: int
    sparse: JsonObject | None

    @property
    def dtype(self) -> np.dtype:
        """The little-endian component dtype."""
        return COMPONENT_DTYPES[self.component_type]

    @property
    def side(self) -> int:
        """Components of a vector, or rows (= columns) of a matrix."""
        return TYPE_SIZES[self.type]

    @property
    def is_matrix(self) -> bool:
        return self.type in MATRIX_TYPES

    @property
    def column_stride(self) -> int:
        """Bytes from one matrix column to the next: columns start on 4-byte boundaries."""
        column = self.side * self.dtype.itemsize
        return (column + 3) // 4 * 4 if self.is_matrix else column

    @property
    def element_size(self) -> int:
        """Bytes of one element, matrix column padding included."""
        return self.column_stride * self.side if self.is_matrix else self.side * self.dtype.itemsize

    @property
    def components(self) -> int:
        """Numbers per element (n for VECn, n² for MATn)."""
        return self.side * self.side if self.is_matrix else self.side

    @property
    def label(self) -> str:
        """``FLOAT VEC3``: format and type, for error messages."""
        return f"{format_name(self.component_type, self.normalized)} {self.type}"


def accessor_info(document: GltfDocument, index: int) -> Accessor:
    """Accessor ``index``'s fields, type-checked (component type, type, count, normalized)."""
    item = document.item("accessors", index)
    component_type = item.integer("componentType")
    if component_type not in COMPONENT_DTYPES:
        valid = ", ".join(f"{code} {name}" for code, name in COMPONENT_NAMES.items())
        raise document.error(item.at("componentType"), f"unknown component type {component_type} ({valid})")
    kind = item.string("type")
    if kind not in TYPE_SIZES:
        raise document.error(item.at("type"), f"unknown accessor type {kind!r} ({', '.join(TYPE_SIZES)})")
    normalized = item.boolean("normalized", False)
    if normalized and component_type in (FLOAT, UNSIGNED_INT):
        raise document.error(item.at("normalized"), f"{COMPONENT_NAMES[component_type]} cannot be normalized")
    return Accessor(
        index=index,
        component_type=component_type,
        type=kind,
        count=item.integer("count", minimum=1),
        normalized=normalized,
        buffer_view=item.reference("bufferView", "bufferViews", None),
        byte_offset=item.integer("byteOffset", 0),
        sparse=item.object("sparse", None),
    )


def check_format(
    document: GltfDocument,
    accessor: Accessor,
    where: str,
    types: Collection[str],
    formats: Collection[Format] | None = None,
) -> None:
    """Raise unless the accessor has one of ``types`` and (when given) one of ``formats``."""
    fits = accessor.type in types
    if formats is not None:
        fits = fits and (accessor.component_type, accessor.normalized) in formats
    if not fits:
        allowed = "/".join(types)
        if formats is not None:
            allowed += " of " + " or ".join(format_name(*pair) for pair in formats)
        raise document.error(
            f"{where} (accessors[{accessor.index}])", f"must be {allowed}, got {accessor.label}"
        )


def read_accessor(
    document: GltfDocument,
    index: int,
    where: str,
    types: Collection[str] | None = None,
    formats: Collection[Format] | None = None,
) -> np.ndarray:
    """Accessor ``index`` decoded (see module docstring), after checking its type and ranges.

    ``where`` names the field that refers to the accessor, for errors about its type.
    """
    document.check_index("accessors", index, where)
    accessor = accessor_info(document, index)
    if types is not None:
        check_format(document, accessor, where, types, formats)
    cached = document.decoded.get(index)
    if cached is not None:  # decoded once, however many meshes or channels use it
        return cached
    if accessor.buffer_view is None:
        raw = synthesized(document, accessor)
    else:
        raw = elements(document, accessor, accessor.buffer_view, accessor.byte_offset, accessor.count, True)
    if accessor.sparse is not None:
        raw = apply_sparse(document, accessor, raw)
    result = to_output(accessor, raw)
    result.setflags(write=False)  # shared: callers copy before changing anything
    document.decoded[index] = result
    return result


def synthesized(document: GltfDocument, accessor: Accessor) -> np.ndarray:
    """The zeros an accessor without a bufferView starts from, refused when absurdly large (all
    such accessors of a file together: each is a few bytes of JSON)."""
    document.spend(
        "synthesized bytes",
        accessor.count * accessor.components * 8,
        MAX_SYNTHETIC_BYTES,
        f"accessors[{accessor.index}].count",
        lambda total: (
            f"{accessor.count} elements without a bufferView would bring the file's accessors "
            f"without one to {total} bytes (limit {MAX_SYNTHETIC_BYTES})"
        ),
    )
    return np.zeros(element_shape(accessor, accessor.count), dtype=accessor.dtype.newbyteorder("="))


def element_shape(accessor: Accessor, count: int) -> tuple[int, ...]:
    """Array shape of ``count`` elements as stored: (count, n) or (count, columns, rows)."""
    return (count, accessor.side, accessor.side) if accessor.is_matrix else (count, accessor.side)


def buffer_view_range(
    document: GltfDocument, view_index: int, where: str
) -> tuple[bytes, int, int, int | None]:
    """A bufferView's buffer bytes, byte offset, byte length and stride, its range checked."""
    view = document.item("bufferViews", view_index)
    buffer_index = view.reference("buffer", "buffers")
    offset = view.integer("byteOffset", 0)
    length = view.integer("byteLength", minimum=1)
    stride = view.integer("byteStride", None, minimum=4, maximum=252)
    if stride is not None and stride % 4:
        raise document.error(view.at("byteStride"), f"{stride} is not a multiple of 4")
    data = document.buffers[buffer_index]
    if offset + length > len(data):
        raise document.error(
            where,
            f"bufferViews[{view_index}] range {offset}..{offset + length} runs past the end of "
            f"buffer {buffer_index} ({len(data)} bytes)",
        )
    return data, offset, length, stride


def elements(
    document: GltfDocument, accessor: Accessor, view_index: int, offset: int, count: int, strided: bool
) -> np.ndarray:
    """``count`` elements of the accessor's layout at ``offset`` in a bufferView (a strided view).

    ``strided`` False reads tightly packed data (sparse indices/values, which may not be strided).
    """
    where = f"accessors[{accessor.index}] (bufferView {view_index})"
    data, view_offset, view_length, view_stride = buffer_view_range(document, view_index, where)
    if not strided and view_stride is not None:
        raise document.error(where, "a bufferView of sparse data must not define byteStride")
    stride = view_stride if strided and view_stride is not None else accessor.element_size
    if stride < accessor.element_size:
        raise document.error(
            where,
            f"byteStride {stride} is smaller than one {accessor.label} element "
            f"({accessor.element_size} bytes)",
        )
    if (view_offset + offset) % accessor.dtype.itemsize:
        raise document.error(
            where,
            f"byte offset {view_offset + offset} is not a multiple of the component size "
            f"{accessor.dtype.itemsize}",
        )
    end = offset + stride * (count - 1) + accessor.element_size
    if end > view_length:
        raise document.error(
            where,
            f"range {view_offset + offset}..{view_offset + end} runs past the end of bufferView {view_index} "
            f"(bytes {view_offset}..{view_offset + view_length} of its buffer, {len(data)} bytes)",
        )
    size = accessor.dtype.itemsize
    strides = (stride, accessor.column_stride, size) if accessor.is_matrix else (stride, size)
    return np.ndarray(
        element_shape(accessor, count),
        dtype=accessor.dtype,
        buffer=data,
        offset=view_offset + offset,
        strides=strides,
    )


def apply_sparse(document: GltfDocument, accessor: Accessor, base: np.ndarray) -> np.ndarray:
    """The accessor's elements with the sparse substitutions applied (a new array)."""
    sparse = accessor.sparse
    assert sparse is not None
    count = sparse.integer("count", minimum=1, maximum=accessor.count)
    indices_field = sparse.object("indices")
    values_field = sparse.object("values")
    index_type = indices_field.integer("componentType")
    if index_type not in SPARSE_INDEX_TYPES:
        raise document.error(
            indices_field.at("componentType"),
            f"must be UNSIGNED_BYTE, UNSIGNED_SHORT or UNSIGNED_INT, got {index_type}",
        )
    index_layout = Accessor(accessor.index, index_type, "SCALAR", count, False, None, 0, None)
    indices = elements(
        document,
        index_layout,
        indices_field.reference("bufferView", "bufferViews"),
        indices_field.integer("byteOffset", 0),
        count,
        False,
    )[:, 0].astype(np.int64)
    if np.any(indices >= accessor.count) or np.any(np.diff(indices) <= 0):
        raise document.error(
            indices_field.location,
            f"sparse indices must be strictly increasing and below count {accessor.count}",
        )
    values = elements(
        document,
        accessor,
        values_field.reference("bufferView", "bufferViews"),
        values_field.integer("byteOffset", 0),
        count,
        False,
    )
    result = np.array(base, dtype=accessor.dtype.newbyteorder("="))
    result[indices] = values
    return result


def to_output(accessor: Accessor, raw: np.ndarray) -> np.ndarray:
    """A new native-order array: float64 for FLOAT/normalized, integers otherwise; matrices transposed."""
    if accessor.component_type == FLOAT:
        with np.errstate(invalid="ignore"):  # a signaling NaN stays NaN, refused by its reader
            values = raw.astype(np.float64)
    elif accessor.normalized:
        bits = accessor.dtype.itemsize * 8
        if accessor.dtype.kind == "i":
            values = np.maximum(raw / float(2 ** (bits - 1) - 1), -1.0)
        else:
            values = raw / float(2**bits - 1)
    else:
        values = raw.astype(accessor.dtype.newbyteorder("="))
    if accessor.is_matrix:
        values = np.ascontiguousarray(values.transpose(0, 2, 1))
    return values
