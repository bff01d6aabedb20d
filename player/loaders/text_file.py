"""Reading a user-supplied text or JSON file with clear, file-naming errors."""

from __future__ import annotations

import json
import os
import stat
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


def regular_file_size(file: Path, prefix: str = "", limit: int | None = None) -> int:
    """The size of ``file``, which must be a regular file (not a folder, FIFO, device or socket:
    reading those could block forever or never end) of at most ``limit`` bytes."""
    try:
        status = file.stat()
    except (OSError, ValueError) as failure:
        if isinstance(failure, ValueError):  # an embedded NUL character
            raise FileReadError(f"{prefix}{file!s:.200}: not a valid file name") from None
        raise os_failure(file, failure, prefix) from None
    if stat.S_ISDIR(status.st_mode):
        raise FileReadError(f"{prefix}{file}: is a directory, not a file")
    if not stat.S_ISREG(status.st_mode):
        raise FileReadError(f"{prefix}{file}: not a regular file (a FIFO, device or socket)")
    if limit is not None and status.st_size > limit:
        raise FileReadError(
            f"{prefix}{file}: file is {status.st_size} bytes, larger than the {limit}-byte limit"
        )
    return status.st_size


def read_text(
    path: str | os.PathLike[str], error: type[FormatError] = FormatError, limit: int = MAX_TEXT_BYTES
) -> str:
    """The file's text (UTF-8, optional BOM); missing, unreadable, special, larger than ``limit``
    or non-UTF-8 files raise."""
    file = Path(path)
    regular_file_size(file, limit=limit)
    data = read_bytes(file)
    if len(data) > limit:
        raise FileReadError(f"{file}: file grew past the {limit}-byte limit while it was read")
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
        reason = str(failure)
        if "integer string conversion" in reason:
            reason = "an integer has more digits than the 4300 Python converts"
        raise error(str(path), location, f"invalid JSON: {reason}") from None
    except RecursionError:
        raise error(str(path), location, "invalid JSON: nested too deeply") from None


def read_json(path: str | os.PathLike[str], error: type[FormatError] = FormatError) -> Any:
    """Parse a JSON file strictly (see ``parse_json``); missing or non-UTF-8 files raise too."""
    return parse_json(read_text(path, error), str(path), error)
