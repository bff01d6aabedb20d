"""Reading a glTF 2.0 container: ``.glb`` chunks or ``.gltf`` JSON, then its buffers.

``GltfDocument`` holds the parsed JSON and the bytes of every buffer, and reads fields with
type checks (``JsonObject``), so every malformed value raises ``GltfFormatError`` naming the
file and the field. External files are confined to the model's folder: percent-decoded,
relative, no ``..`` escape, no symlink leading out, no URI scheme other than ``data:``.
"""

from __future__ import annotations

import base64
import binascii
import math
import os
import posixpath
import re
import struct
import urllib.parse
from collections.abc import Callable
from pathlib import Path, PureWindowsPath
from typing import Any

import numpy as np

from player.errors import GltfFormatError
from player.loaders.text_file import parse_json, read_json, read_regular_file

#: Largest binary file (``.glb``, external buffer or image) read; bigger ones are refused.
MAX_BINARY_BYTES = 1 << 30
#: Nodes a file may have (each costs about a kilobyte once loaded).
MAX_NODES = 1 << 20
GLB_MAGIC = b"glTF"
GLB_VERSION = 2
GLB_HEADER_BYTES = 12
CHUNK_HEADER_BYTES = 8
CHUNK_JSON = 0x4E4F534A
CHUNK_BIN = 0x004E4942
#: Media types a buffer's ``data:`` URI may declare (glTF 2.0 §3.6.1.1).
BUFFER_MEDIA_TYPES = ("application/octet-stream", "application/gltf-buffer")
#: Extra decoded bytes a buffer's data URI may carry past ``byteLength`` (padding), no more.
DATA_URI_SLACK = 64
#: ``extensionsRequired`` entries the reader honours; any other required extension is refused.
SUPPORTED_REQUIRED_EXTENSIONS = frozenset(
    {"KHR_materials_emissive_strength", "KHR_mesh_quantization", "KHR_texture_transform"}
)
_SCHEME = re.compile(r"^([A-Za-z][A-Za-z0-9+.\-]*):")
_VERSION = re.compile(r"^2\.[0-9]+$")
_MISSING: Any = object()


def describe(value: object) -> str:
    """A short name of a JSON value's kind, for error messages."""
    if isinstance(value, bool):
        return "a boolean"
    names = {dict: "an object", list: "a list", str: "a string", int: "an integer", float: "a number"}
    return "null" if value is None else names.get(type(value), type(value).__name__)


class JsonObject:
    """One JSON object of the document with its location; typed field readers raise located errors."""

    def __init__(self, document: GltfDocument, data: object, location: str) -> None:
        if not isinstance(data, dict):
            raise document.error(location, f"expected an object, got {describe(data)}")
        self.document = document
        self.data: dict[str, Any] = data
        self.location = location

    def at(self, key: str) -> str:
        """The location of field ``key`` (``accessors[3].count``; ``scene`` at the top level)."""
        return f"{self.location}.{key}" if self.location else key

    def has(self, key: str) -> bool:
        """True when field ``key`` is present."""
        return key in self.data

    def _get(self, key: str, default: Any) -> Any:
        if key in self.data:
            return self.data[key]
        if default is _MISSING:
            raise self.document.error(self.at(key), "missing required field")
        return default

    def _check(self, key: str, default: Any, test: Callable[[Any], bool], expected: str) -> Any:
        value = self._get(key, default)
        if value is not default and not test(value):
            raise self.document.error(self.at(key), f"expected {expected}, got {describe(value)}")
        return value

    def integer(
        self, key: str, default: Any = _MISSING, minimum: int | None = 0, maximum: int | None = None
    ) -> Any:
        """An integer field (not a boolean, not 3.0) within [minimum, maximum]."""
        value = self._check(
            key, default, lambda v: isinstance(v, int) and not isinstance(v, bool), "an integer"
        )
        if value is default:
            return value
        if (minimum is not None and value < minimum) or (maximum is not None and value > maximum):
            bounds = f"at least {minimum}" if maximum is None else f"between {minimum} and {maximum}"
            raise self.document.error(self.at(key), f"must be {bounds}, got {value}")
        return value

    def string(self, key: str, default: Any = _MISSING) -> Any:
        """A string field."""
        return self._check(key, default, lambda v: isinstance(v, str), "a string")

    def boolean(self, key: str, default: Any = _MISSING) -> Any:
        """A boolean field."""
        return self._check(key, default, lambda v: isinstance(v, bool), "a boolean")

    def list(self, key: str, default: Any = _MISSING, min_items: int = 0) -> Any:
        """A list field with at least ``min_items`` entries."""
        value = self._check(key, default, lambda v: isinstance(v, list), "a list")
        if value is not default and len(value) < min_items:
            raise self.document.error(
                self.at(key), f"must have at least {min_items} item(s), got {len(value)}"
            )
        return value

    def object(self, key: str, default: Any = _MISSING) -> Any:
        """A nested object field as a ``JsonObject`` (or ``default`` when absent)."""
        value = self._get(key, default)
        return value if value is default else JsonObject(self.document, value, self.at(key))

    def numbers(self, key: str, length: int, default: Any = _MISSING) -> Any:
        """A list of exactly ``length`` finite numbers, as a tuple of floats."""
        value = self.list(key, default)
        if value is default:
            return value
        if len(value) != length:
            raise self.document.error(self.at(key), f"expected {length} numbers, got {len(value)}")
        for index, item in enumerate(value):
            if isinstance(item, bool) or not isinstance(item, int | float) or not math.isfinite(item):
                raise self.document.error(
                    f"{self.at(key)}[{index}]", f"expected a finite number, got {item!r}"
                )
        return tuple(float(item) for item in value)

    def reference(self, key: str, collection: str, default: Any = _MISSING) -> Any:
        """An index field into the top-level list ``collection``, checked to be in range."""
        value = self.integer(key, default)
        if value is not default:
            self.document.check_index(collection, value, self.at(key))
        return value

    def references(self, key: str, collection: str, default: Any = _MISSING) -> Any:
        """A list of indices into ``collection``, each in range, none repeated."""
        value = self.list(key, default)
        if value is default:
            return value
        seen: set[int] = set()
        for position, index in enumerate(value):
            where = f"{self.at(key)}[{position}]"
            if isinstance(index, bool) or not isinstance(index, int):
                raise self.document.error(where, f"expected an integer index, got {describe(index)}")
            self.document.check_index(collection, index, where)
            if index in seen:
                raise self.document.error(where, f"index {index} is listed twice")
            seen.add(index)
        return list(value)


class GltfDocument:
    """A parsed glTF file: ``path``, the top-level JSON object and every buffer's bytes."""

    def __init__(self, path: Path, data: object, binary_chunk: bytes | None) -> None:
        self.path = path
        self.label = str(path)
        if not isinstance(data, dict):
            raise self.error("top level", f"expected an object, got {describe(data)}")
        self.root = JsonObject(self, data, "")
        self.binary_chunk = binary_chunk
        self._collections: dict[str, list[JsonObject]] = {}
        #: Accessors decoded so far (read-only arrays), and the bytes of those without a bufferView.
        self.decoded: dict[int, np.ndarray] = {}
        #: Running totals of what the file makes, against the loaders' limits on a whole file
        #: (``spend``): a small file can reuse one accessor, sampler or image any number of times.
        self.spent: dict[str, int] = {}
        nodes = data.get("nodes")
        if isinstance(nodes, list) and len(nodes) > MAX_NODES:
            raise self.error("nodes", f"{len(nodes)} nodes, more than the {MAX_NODES} a file may have")
        check_asset(self)
        self.buffers = [load_buffer(self, index, item) for index, item in enumerate(self.items("buffers"))]

    def error(self, location: str, reason: str) -> GltfFormatError:
        """A ``GltfFormatError`` naming this file, ``location`` and ``reason``."""
        return GltfFormatError(self.label, location, reason)

    def spend(
        self, budget: str, amount: int, limit: int, location: str, reason: str | Callable[[int], str]
    ) -> None:
        """Add ``amount`` to the file's running total of ``budget``; past ``limit``, raise the
        error at ``location`` with ``reason`` (or ``reason(total)``)."""
        total = self.spent.get(budget, 0) + amount
        self.spent[budget] = total
        if total > limit:
            raise self.error(location, reason(total) if callable(reason) else reason)

    def items(self, collection: str) -> list[JsonObject]:
        """The top-level list ``collection`` (``nodes``, ``accessors`` ...), each entry an object."""
        if collection not in self._collections:
            values = self.root.list(collection, [])
            self._collections[collection] = [
                JsonObject(self, value, f"{collection}[{index}]") for index, value in enumerate(values)
            ]
        return self._collections[collection]

    def item(self, collection: str, index: int) -> JsonObject:
        """Entry ``index`` of ``collection`` (the index must already be checked)."""
        return self.items(collection)[index]

    def check_index(self, collection: str, index: int, where: str) -> None:
        """Raise unless ``index`` points into the top-level list ``collection``."""
        count = len(self.items(collection))
        if not 0 <= index < count:
            raise self.error(where, f"{collection} index {index} is out of range ({count} {collection})")

    def count(self, collection: str) -> int:
        """Number of entries of ``collection`` (0 when absent)."""
        return len(self.items(collection))

    # -- external resources ---------------------------------------------------------------
    def resolve_uri(self, uri: str, where: str) -> Path:
        """The file a relative URI names, confined to the model's folder (see module docstring)."""
        scheme = _SCHEME.match(uri)
        if scheme:
            raise self.error(
                where,
                f"URI scheme {scheme.group(1)!r} is not supported (only relative file paths and "
                f"data: URIs): {uri[:80]!r}",
            )
        try:
            decoded = urllib.parse.unquote(uri, errors="strict")
        except UnicodeDecodeError:
            raise self.error(where, f"URI {uri[:80]!r} percent-decodes to invalid UTF-8") from None
        if not decoded or "\x00" in decoded:
            raise self.error(where, f"URI {uri[:80]!r} is not a valid file name")
        if decoded.startswith(("/", "\\")) or PureWindowsPath(decoded).drive:
            raise self.error(where, f"absolute paths are not allowed: {decoded[:80]!r}")
        normal = posixpath.normpath(decoded.replace("\\", "/"))
        if normal == ".." or normal.startswith("../"):
            raise self.error(where, f"URI {decoded[:80]!r} escapes the model's folder")
        try:
            folder = self.path.parent.resolve()
            target = (folder / decoded).resolve()
        except (OSError, RuntimeError) as failure:
            raise self.error(where, f"cannot resolve URI {decoded[:80]!r}: {failure}") from None
        if not target.is_relative_to(folder):
            raise self.error(where, f"URI {decoded[:80]!r} resolves outside the model's folder ({target})")
        return target

    def read_external(
        self, uri: str, where: str, length: int | None = None, limit: int = MAX_BINARY_BYTES
    ) -> bytes:
        """The bytes of the confined file ``uri`` (its first ``length`` bytes when given); a file
        larger than ``limit`` bytes is refused before it is read, and the folder check is made
        again on the opened file (a path swapped for a symlink out in between is caught)."""
        file = self.resolve_uri(uri, where)
        data = read_regular_file(file, f"{self.label}: {where}: ", limit, length, self.path.parent.resolve())
        if length is not None and len(data) < length:
            raise self.error(
                where, f"byteLength {length} is larger than the file {file.name!r} ({len(data)} bytes)"
            )
        return data


def parse_json_bytes(data: bytes, label: str, location: str) -> Any:
    """Strict JSON (UTF-8, no duplicate fields, no NaN) from bytes, errors located in ``location``."""
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as failure:
        raise GltfFormatError(label, f"{location} byte {failure.start}", "not valid UTF-8 text") from None
    return parse_json(text, label, GltfFormatError, location)


def split_glb(data: bytes, label: str) -> tuple[Any, bytes | None]:
    """The JSON content and the BIN chunk (or None) of a GLB file, every length checked."""
    if len(data) < GLB_HEADER_BYTES:
        raise GltfFormatError(
            label, "header", f"file is {len(data)} bytes, shorter than the 12-byte GLB header"
        )
    magic, version, length = struct.unpack_from("<4sII", data, 0)
    if magic != GLB_MAGIC:
        raise GltfFormatError(label, "header.magic", f"expected b'glTF', got {magic!r}: not a GLB file")
    if version != GLB_VERSION:
        raise GltfFormatError(
            label, "header.version", f"GLB container version {version} is not supported (2)"
        )
    if length != len(data):
        raise GltfFormatError(
            label, "header.length", f"header says {length} bytes but the file has {len(data)}"
        )
    chunks = []
    offset = GLB_HEADER_BYTES
    while offset < length:
        where = f"chunks[{len(chunks)}]"
        if offset + CHUNK_HEADER_BYTES > length:
            raise GltfFormatError(
                label, where, f"chunk header at byte {offset} runs past the end of the file"
            )
        chunk_length, chunk_type = struct.unpack_from("<II", data, offset)
        start = offset + CHUNK_HEADER_BYTES
        if start + chunk_length > length:
            raise GltfFormatError(
                label,
                f"{where}.length",
                f"chunk of {chunk_length} bytes at byte {start} runs past the end of the file "
                f"({length} bytes)",
            )
        if chunk_length % 4:
            raise GltfFormatError(label, f"{where}.length", f"{chunk_length} is not a multiple of 4 bytes")
        chunks.append((chunk_type, data[start : start + chunk_length]))
        offset = start + chunk_length
    if not chunks or chunks[0][0] != CHUNK_JSON:
        raise GltfFormatError(label, "chunks[0]", "the first chunk must be the JSON chunk")
    for index, (chunk_type, _) in enumerate(chunks):
        if (chunk_type == CHUNK_JSON and index) or (chunk_type == CHUNK_BIN and index != 1):
            raise GltfFormatError(
                label, f"chunks[{index}]", "only one JSON chunk (first) and one BIN chunk (second)"
            )
    binary = chunks[1][1] if len(chunks) > 1 and chunks[1][0] == CHUNK_BIN else None
    return parse_json_bytes(chunks[0][1], label, "chunks[0] (JSON)"), binary


def check_asset(document: GltfDocument) -> None:
    """``asset.version`` must be 2.x (``minVersion`` at most 2.0); required extensions supported."""
    asset = document.root.object("asset")
    version = asset.string("version")
    if not _VERSION.match(version):
        raise document.error(asset.at("version"), f"glTF version {version!r} is not supported (2.x)")
    minimum = asset.string("minVersion", None)
    if minimum is not None and minimum != "2.0":
        raise document.error(asset.at("minVersion"), f"needs glTF {minimum!r}; this reader implements 2.0")
    required = document.root.list("extensionsRequired", [])
    for index, name in enumerate(required):
        if not isinstance(name, str):
            raise document.error(
                f"extensionsRequired[{index}]",
                f"must be an extension name (a string), not {type(name).__name__}",
            )
        if name not in SUPPORTED_REQUIRED_EXTENSIONS:
            raise document.error(
                f"extensionsRequired[{index}]", f"required extension {name!r} is not supported"
            )


def decode_data_uri(
    document: GltfDocument,
    uri: str,
    where: str,
    media_types: tuple[str, ...] | None,
    length: int | None,
    limit: int = MAX_BINARY_BYTES,
) -> bytes:
    """The bytes of a base64 ``data:`` URI; size-checked against ``length`` (buffers) and
    ``limit`` before decoding.

    ``media_types`` None accepts any ``image/*`` type and ``application/octet-stream`` (images).
    """
    header, comma, payload = uri.partition(",")
    media = header[len("data:") :].removesuffix(";base64")
    if not comma or not header.endswith(";base64"):
        raise document.error(where, "only base64 data: URIs are supported")
    if media_types is None:
        allowed = media.startswith("image/") or media == "application/octet-stream"
    else:
        allowed = media in media_types
    if not allowed:
        raise document.error(where, f"data: URI media type {media!r} is not supported here")
    estimate = len(payload) * 3 // 4  # the decoded size, or up to 2 bytes (padding) more
    if estimate > limit + 2:
        raise document.error(
            where, f"base64 data holds about {estimate} bytes, more than the {limit}-byte limit"
        )
    if length is not None and not length <= estimate <= length + DATA_URI_SLACK:
        raise document.error(where, f"base64 data holds about {estimate} bytes but byteLength is {length}")
    try:
        decoded = base64.b64decode(payload, validate=True)
    except (binascii.Error, ValueError) as failure:
        raise document.error(where, f"invalid base64 data: {failure}") from None
    if length is not None and len(decoded) < length:
        raise document.error(
            where, f"base64 data decodes to {len(decoded)} bytes, less than byteLength {length}"
        )
    return decoded if length is None else decoded[:length]


def load_buffer(document: GltfDocument, index: int, buffer: JsonObject) -> bytes:
    """Buffer ``index``'s bytes: the GLB BIN chunk, a data: URI or a confined external file."""
    length = buffer.integer("byteLength", minimum=1)
    uri = buffer.string("uri", None)
    if uri is None:
        if index != 0 or document.binary_chunk is None:
            raise document.error(
                buffer.at("uri"), "missing: only buffer 0 of a .glb file with a BIN chunk may omit the uri"
            )
        if len(document.binary_chunk) < length:
            raise document.error(
                buffer.at("byteLength"),
                f"{length} is larger than the GLB BIN chunk ({len(document.binary_chunk)} bytes)",
            )
        return document.binary_chunk[:length]
    if uri.startswith("data:"):
        return decode_data_uri(document, uri, buffer.at("uri"), BUFFER_MEDIA_TYPES, length)
    return document.read_external(uri, buffer.at("uri"), length)


def load_document(path: str | os.PathLike[str]) -> GltfDocument:
    """Parse a ``.glb`` or ``.gltf`` file and load its buffers (by extension; else by magic bytes)."""
    file = Path(path)
    label = str(path)
    suffix = file.suffix.lower()
    if suffix == ".gltf":
        return GltfDocument(file, read_json(file, GltfFormatError), None)
    data = read_regular_file(file, limit=MAX_BINARY_BYTES)
    if suffix == ".glb" or data[:4] == GLB_MAGIC:
        content, binary = split_glb(data, label)
        return GltfDocument(file, content, binary)
    return GltfDocument(file, parse_json_bytes(data.removeprefix(b"\xef\xbb\xbf"), label, "JSON"), None)
