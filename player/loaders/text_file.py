"""Reading a user-supplied text or JSON file with clear, file-naming errors."""

from __future__ import annotations

import json
import os
import re
import stat
import sys
from pathlib import Path
from typing import Any

import numpy as np

from player.errors import FileReadError, FormatError, InvalidArgumentError

try:
    import fcntl
except ImportError:  # Windows
    fcntl = None

#: Largest text file read whole; beyond this a file is refused rather than loaded into memory.
MAX_TEXT_BYTES = 256 * 1024 * 1024


def as_path(value: object, field: str = "path") -> Path:
    """A file name given as ``str`` or ``os.PathLike`` (not bytes, None or a number) as a Path."""
    if isinstance(value, bytes) or not isinstance(value, str | os.PathLike):
        raise InvalidArgumentError(f"{field} must be a file name (str or Path), got {value!r}", field=field)
    path = Path(value)
    if "\0" in str(path):  # os calls would raise a bare ValueError
        raise FileReadError(f"{str(path)[:200]!r}: not a valid file name (it holds a NUL character)")
    return path


def name_without(file: str | Path, suffixes: tuple[str, ...]) -> str:
    """A file's name less the first of ``suffixes`` it ends with (any case), else its name: the
    default name of what it holds (``walk.v2.clip.json`` → ``walk.v2``, never empty)."""
    name = Path(file).name
    for suffix in suffixes:
        if name.lower().endswith(suffix) and len(name) > len(suffix):
            return name[: -len(suffix)]
    return name


def os_failure(file: Path, failure: OSError, prefix: str = "") -> FileReadError:
    """A one-line ``FileReadError`` for an OS error reading ``file`` (``prefix`` says who asked)."""
    if isinstance(failure, FileNotFoundError):
        return FileReadError(f"{prefix}{file}: no such file")
    if isinstance(failure, PermissionError):
        return FileReadError(f"{prefix}{file}: permission denied")
    if isinstance(failure, IsADirectoryError):
        return FileReadError(f"{prefix}{file}: is a directory, not a file")
    return FileReadError(f"{prefix}{file}: cannot read ({failure.strerror or failure})")


#: How a file is opened: never blocking (a FIFO opened to read would wait for a writer), never
#: inherited by child processes.
_OPEN_FLAGS = (
    os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0) | getattr(os, "O_BINARY", 0)
)


def opened_path(descriptor: int) -> Path | None:
    """The real path of the file an open descriptor refers to, where the OS says (Linux's
    ``/proc/self/fd``, macOS's ``F_GETPATH``); None elsewhere."""
    try:
        return Path(os.readlink(f"/proc/self/fd/{descriptor}"))
    except OSError:
        pass
    get_path = getattr(fcntl, "F_GETPATH", None) if fcntl is not None else None
    if get_path is not None:
        try:
            name = fcntl.fcntl(descriptor, get_path, bytes(1024))
            return Path(os.fsdecode(name.split(b"\0", 1)[0]))
        except OSError:
            pass
    return None


def _check_inside(file: Path, descriptor: int, folder: Path, prefix: str) -> None:
    """Raise unless the open file lies in ``folder``: the check is made on what was opened, so a
    path swapped for a symlink out after it was resolved is still caught."""
    real = opened_path(descriptor)
    if real is None:  # no way to ask the OS: the opened file must be the one the path names now
        try:
            same = os.path.samestat(os.fstat(descriptor), os.stat(file))
        except OSError:
            same = False
        if same and _within(file.resolve(), folder):
            return
        raise FileReadError(f"{prefix}{file}: the file changed while it was opened")
    if not _within(real, folder):
        raise FileReadError(f"{prefix}{file}: resolves outside the folder {folder} (to {real})")


def _within(real: Path, folder: Path) -> bool:
    """True when ``folder`` is ``real`` or one of its parents, by path or by identity (a
    case-insensitive disk may spell the OS's path in other letters than the user typed)."""
    if real.is_relative_to(folder):
        return True
    try:
        target = os.stat(folder)
        return any(os.path.samestat(os.stat(parent), target) for parent in real.parents)
    except OSError:
        return False


def refuse_unless_regular(file: Path, mode: int, prefix: str) -> None:
    """Raise the clear error for a folder or a special file (``mode`` from a stat of it)."""
    if stat.S_ISDIR(mode):
        raise FileReadError(f"{prefix}{file}: is a directory, not a file")
    if not stat.S_ISREG(mode):
        raise FileReadError(f"{prefix}{file}: not a regular file (a FIFO, device or socket)")


def read_regular_file(
    file: Path,
    prefix: str = "",
    limit: int | None = None,
    length: int | None = None,
    inside: Path | None = None,
) -> bytes:
    """The bytes of ``file`` (its first ``length`` when given), which must be a regular file
    (not a folder, FIFO, device or socket: reading those could block forever or never end) of at
    most ``limit`` bytes and, when ``inside`` is given, lie in that folder.

    Every check is made on the open file (``fstat`` of its descriptor), not on the path before
    it is opened, so nothing can be swapped in between. Failures raise ``FileReadError``
    naming the file, ``prefix`` first (who asked).
    """
    try:
        descriptor = os.open(file, _OPEN_FLAGS)
    except (OSError, ValueError) as failure:
        if isinstance(failure, ValueError):  # an embedded NUL character
            raise FileReadError(f"{prefix}{file!s:.200}: not a valid file name") from None
        try:  # a socket fails to open (ENXIO): say what it is
            mode = os.stat(file).st_mode
        except OSError:
            mode = stat.S_IFREG
        refuse_unless_regular(file, mode, prefix)
        raise os_failure(file, failure, prefix) from None
    try:
        status = os.fstat(descriptor)
        refuse_unless_regular(file, status.st_mode, prefix)
        if inside is not None:
            _check_inside(file, descriptor, inside, prefix)
        if limit is not None and status.st_size > limit:
            raise FileReadError(
                f"{prefix}{file}: file is {status.st_size} bytes, larger than the {limit}-byte limit"
            )
        wanted = status.st_size + 1 if length is None else min(length, status.st_size)
        with os.fdopen(os.dup(descriptor), "rb") as stream:  # a regular file: reads until EOF
            data = stream.read(wanted)
    except FileReadError:
        raise
    except OSError as failure:
        raise os_failure(file, failure, prefix) from None
    finally:
        os.close(descriptor)
    if length is None and len(data) != status.st_size:
        raise FileReadError(f"{prefix}{file}: the file changed while it was read")
    return data


def decode_text(
    data: bytes, file: Path, error: type[FormatError] = FormatError, by_line: bool = False
) -> str:
    """UTF-8 text (an optional byte-order mark dropped); invalid bytes raise ``error`` located at
    the first bad byte, counted from after the mark (``by_line``: at its line, the byte after)."""
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as failure:
        where = f"byte {failure.start}"
        if not by_line:
            raise error(str(file), where, "not valid UTF-8 text") from None
        before = data[: failure.start + (3 if data.startswith(b"\xef\xbb\xbf") else 0)]
        line = before.replace(b"\r\n", b"\n").replace(b"\r", b"\n").count(b"\n") + 1
        raise error(str(file), f"line {line}", f"not valid UTF-8 text ({where})") from None


def read_text(
    path: str | os.PathLike[str], error: type[FormatError] = FormatError, limit: int = MAX_TEXT_BYTES
) -> str:
    """The file's text (UTF-8, optional BOM); missing, unreadable, special, larger than ``limit``
    or non-UTF-8 files raise."""
    file = as_path(path)
    return decode_text(read_regular_file(file, limit=limit), file, error)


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


class JsonConstant:
    """A ``NaN``, ``Infinity`` or ``-Infinity`` literal read with ``parse_json(marked=True)``: not
    a number (it is no ``int``/``float``), so a reader that checks its numbers refuses it where
    it stands."""

    __slots__ = ("name",)

    def __init__(self, name: str) -> None:
        self.name = name

    def __repr__(self) -> str:
        return self.name

    @property
    def reason(self) -> str:
        return f"{self.name} is not a valid JSON number"


class JsonHugeInteger(JsonConstant):
    """An integer literal of more digits than Python converts (``sys.get_int_max_str_digits``),
    read with ``parse_json(marked=True)``: far past float64's range, refused where it stands."""

    __slots__ = ()

    @property
    def reason(self) -> str:
        return f"number {self.name} is not finite"


def shown_literal(text: str) -> str:
    """A number's literal as an error message shows it: a long one cut to its ends, with its
    digit count (a 400-digit number filled the line)."""
    if len(text) <= 24:
        return text
    return f"{text[:10]}...{text[-4:]} ({sum(c.isdigit() for c in text)} digits)"


def _mark_huge_integer(text: str) -> int | JsonHugeInteger:
    """JSON integer hook (``marked``): an integer Python will not convert is marked, to be
    refused at its field, instead of failing the whole document with no place."""
    limit = sys.get_int_max_str_digits()
    if limit and len(text.lstrip("-")) > limit:
        return JsonHugeInteger(shown_literal(text))
    return int(text)


class JsonObject(dict[str, Any]):
    """A JSON object read with ``parse_json(marked=True)``: ``repeated`` lists the fields it gave
    more than once (in order; the first value is kept), for the reader to refuse at its place."""

    repeated: tuple[str, ...] = ()


def _mark_duplicates(pairs: list[tuple[str, Any]]) -> JsonObject:
    """JSON object hook (``marked``): a field given twice is recorded, not silently overridden."""
    result = JsonObject()
    repeated: list[str] = []
    for key, value in pairs:
        if key in result:
            if key not in repeated:
                repeated.append(key)
            continue
        result[key] = value
    if repeated:
        result.repeated = tuple(repeated)
    return result


def parse_json(
    text: str,
    path: str,
    error: type[FormatError] = FormatError,
    location: str = "",
    *,
    marked: bool = False,
) -> Any:
    """Parse JSON text strictly (no NaN/Infinity, no duplicate fields); errors name the line.

    ``location`` prefixes the place in the error (e.g. the GLB chunk the text came from).
    With ``marked`` NaN/Infinity and repeated fields do not raise here: they come back as
    ``JsonConstant`` values (``JsonHugeInteger`` for an integer of more digits than Python
    converts) and ``JsonObject.repeated``, which the caller must refuse (at the field they stand
    in, which only it can name); every object is then a ``JsonObject``.
    """
    prefix = f"{location} " if location else ""
    hooks: dict[str, Any] = (
        {
            "object_pairs_hook": _mark_duplicates,
            "parse_constant": JsonConstant,
            "parse_int": _mark_huge_integer,
        }
        if marked
        else {"object_pairs_hook": _no_duplicates, "parse_constant": _refuse_constant}
    )
    try:
        return json.loads(text, **hooks)
    except json.JSONDecodeError as failure:
        where = f"{prefix}line {failure.lineno} column {failure.colno}"
        raise error(str(path), where, f"invalid JSON: {failure.msg}") from None
    except ValueError as failure:
        where, reason = location, str(failure)
        if "integer string conversion" in reason:
            where, reason = _huge_integer(text, prefix)
        raise error(str(path), where, f"invalid JSON: {reason}") from None
    except RecursionError:
        raise error(
            str(path), *nested_too_deeply(json_outside_strings(text), prefix, "invalid JSON")
        ) from None


def json_outside_strings(text: str) -> str:
    """JSON ``text`` with each string replaced by as many ``x``s: what is left is structure."""
    return re.sub(r'"(?:[^"\\]|\\.)*"', lambda match: "x" * len(match[0]), text)


def nested_too_deeply(structure: str, prefix: str, kind: str) -> tuple[str, str]:
    """Where and why for a document nested deeper than its parser recurses: the line and
    column of the deepest opening bracket of ``structure`` (the text with its strings blanked,
    offsets unchanged), after ``prefix``."""
    codes = np.frombuffer(structure.encode("utf-32-le"), dtype="<u4")
    steps = np.isin(codes, _OPENING).astype(np.int32) - np.isin(codes, _CLOSING)
    reason = f"{kind}: nested too deeply"
    if not steps.any():
        return prefix.strip(), reason
    return prefix + line_and_column(structure, int(np.argmax(np.cumsum(steps)))), reason


_OPENING = np.array([ord("["), ord("{")], dtype="<u4")
_CLOSING = np.array([ord("]"), ord("}")], dtype="<u4")


def line_and_column(text: str, offset: int) -> str:
    """``line L column C`` of character ``offset`` of ``text`` (both counted from 1)."""
    line = text.count("\n", 0, offset) + 1
    return f"line {line} column {offset - text.rfind(chr(10), 0, offset)}"


def too_many_digits(digits: int) -> str:
    """Why an integer literal is refused: Python converts at most ``sys.get_int_max_str_digits``."""
    return f"an integer of {digits} digits is more than the {sys.get_int_max_str_digits()} Python converts"


def _huge_integer(text: str, prefix: str) -> tuple[str, str]:
    """Where and why for an integer of more digits than Python converts (the parser says
    neither where nor, usefully, why): the first such run of digits outside the strings."""
    long_integer = re.search(rf"\d{{{sys.get_int_max_str_digits() + 1},}}", json_outside_strings(text))
    if long_integer is None:
        return prefix.strip(), "an integer has more digits than Python converts"
    return prefix + line_and_column(text, long_integer.start()), too_many_digits(len(long_integer[0]))


def read_json(
    path: str | os.PathLike[str], error: type[FormatError] = FormatError, *, marked: bool = False
) -> Any:
    """Parse a JSON file strictly (see ``parse_json``, ``marked`` too); missing or non-UTF-8
    files raise too."""
    return parse_json(read_text(path, error), str(path), error, marked=marked)
