"""Reading a user-supplied text or JSON file with clear, file-naming errors."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from player.errors import FileReadError, FormatError

#: Largest text file read whole; beyond this a file is refused rather than loaded into memory.
MAX_TEXT_BYTES = 256 * 1024 * 1024


def os_failure(file: Path, failure: OSError, prefix: str = "") -> FileReadError:
    """A one-line ``FileReadError`` for an OS error reading ``file`` (``prefix`` says who asked)."""
    if isinstance(failure, FileNotFoundError):
        return FileReadError(f"{prefix}{file}: no such file")
    if isinstance(failure, PermissionError):
        return FileReadError(f"{prefix}{file}: permission denied")
    if isinstance(failure, IsADirectoryError):
        return FileReadError(f"{prefix}{file}: is a directory, not a file")
    return FileReadError(f"{prefix}{file}: cannot read ({failure.strerror or failure})")


def read_bytes(file: Path, length: int | None = None, prefix: str = "") -> bytes:
    """A file's bytes (at most ``length``); OS failures raise ``FileReadError`` naming the file."""
    try:
        with file.open("rb") as stream:
            return stream.read() if length is None else stream.read(length)
    except OSError as failure:
        raise os_failure(file, failure, prefix) from None


def read_text(path: str | os.PathLike[str], error: type[FormatError] = FormatError) -> str:
    """The file's text (UTF-8, optional BOM); missing, unreadable, huge or non-UTF-8 files raise."""
    file = Path(path)
    try:
        size = file.stat().st_size
    except OSError as failure:
        raise os_failure(file, failure) from None
    if file.is_dir():
        raise FileReadError(f"{file}: is a directory, not a file")
    if size > MAX_TEXT_BYTES:
        raise FileReadError(f"{file}: file is {size} bytes, larger than the {MAX_TEXT_BYTES}-byte limit")
    data = read_bytes(file)
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as failure:
        raise error(str(file), f"byte {failure.start}", "not valid UTF-8 text") from None


def _no_duplicates(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    """JSON object hook: a field given twice is an error, not a silent override."""
    result: dict[str, Any] = {}
    for key, value in pairs:
        if key in result:
            raise ValueError(f"field {key!r} appears twice in one object")
        result[key] = value
    return result


def _refuse_constant(name: str) -> float:
    """JSON hook for NaN/Infinity, which standard JSON does not allow."""
    raise ValueError(f"{name} is not a valid JSON number")


def parse_json(text: str, path: str, error: type[FormatError] = FormatError, location: str = "") -> Any:
    """Parse JSON text strictly (no NaN/Infinity, no duplicate fields); errors name the line.

    ``location`` prefixes the place in the error (e.g. the GLB chunk the text came from).
    """
    prefix = f"{location} " if location else ""
    try:
        return json.loads(text, object_pairs_hook=_no_duplicates, parse_constant=_refuse_constant)
    except json.JSONDecodeError as failure:
        where = f"{prefix}line {failure.lineno} column {failure.colno}"
        raise error(str(path), where, f"invalid JSON: {failure.msg}") from None
    except ValueError as failure:
        raise error(str(path), location, f"invalid JSON: {failure}") from None
    except RecursionError:
        raise error(str(path), location, "invalid JSON: nested too deeply") from None


def read_json(path: str | os.PathLike[str], error: type[FormatError] = FormatError) -> Any:
    """Parse a JSON file strictly (see ``parse_json``); missing or non-UTF-8 files raise too."""
    return parse_json(read_text(path, error), str(path), error)
