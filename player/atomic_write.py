"""Writing an output file whole or not at all: a hidden temporary file beside it, then a rename.

Readers never see half a file, a failed or interrupted write leaves the old file (or none),
and the new file gets the permissions any file would (0666 less the umask; ``mkstemp``'s
0600 would hide outputs from other users).
"""

from __future__ import annotations

import errno
import os
import secrets
import stat
from pathlib import Path

from player import interrupts
from player.errors import InvalidArgumentError, OutputExistsError


def output_path(value: object, field: str = "out") -> Path:
    """An output file name given as ``str`` or ``os.PathLike`` as a Path; anything else, or a
    name holding a NUL (which os calls refuse with a bare ValueError), ``InvalidArgumentError``."""
    try:
        text = os.fspath(value)  # type: ignore[arg-type]
    except TypeError:
        text = None
    if not isinstance(text, str):
        raise InvalidArgumentError(f"the output name must be a str or Path, not {value!r}", field=field)
    if "\0" in text:
        raise InvalidArgumentError(
            f"{text[:200]!r} is not a valid file name (it holds a NUL character)", field=field
        )
    return Path(text)


def create_temporary(target: Path) -> tuple[int, Path]:
    """A new, empty hidden file beside ``target`` opened for writing: its descriptor and path.

    OS failures (a missing folder, no permission) raise ``OSError`` for the caller to word.
    """
    if not target.name or target.name in (".", ".."):
        raise IsADirectoryError(21, "Is a directory", str(target))
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0) | getattr(os, "O_CLOEXEC", 0)
    for _ in range(100):
        path = target.with_name(f".{target.name}.{secrets.token_hex(4)}.tmp")
        try:
            return os.open(path, flags, 0o666), path
        except FileExistsError:
            continue
    raise FileExistsError(f"no free temporary name beside {target}")


def check_replaceable(target: Path) -> None:
    """Raise ``OSError`` unless ``target`` is absent, a regular file or a symbolic link: a
    rename over a device node, FIFO or socket would silently replace it with a plain file
    (``/dev/null`` too, for root). A name too long for the file system raises too."""
    try:
        mode = os.lstat(target).st_mode
    except OSError as error:
        if error.errno == errno.ENAMETOOLONG:  # no file can have this name
            raise
        return  # absent (or unreadable: the write itself reports it)
    if stat.S_ISDIR(mode):
        raise IsADirectoryError(errno.EISDIR, "Is a directory", str(target))
    if not (stat.S_ISREG(mode) or stat.S_ISLNK(mode)):
        raise FileExistsError(
            errno.EEXIST, "not a regular file (a device, FIFO or socket): it is not replaced", str(target)
        )


def _check_target(target: Path, replace: bool) -> None:
    """Raise unless ``target`` may be written: ``check_replaceable``'s ``OSError`` (a folder,
    a name too long), and without ``replace`` ``OutputExistsError`` for any other existing name
    (a device or FIFO too)."""
    try:
        check_replaceable(target)
    except FileExistsError:
        if replace:
            raise
        raise OutputExistsError(f"{target} exists") from None
    if not replace and os.path.lexists(target):
        raise OutputExistsError(f"{target} exists")


def publish(temporary: Path, target: Path, replace: bool = True) -> None:
    """Give the complete file ``temporary`` the name ``target``: renamed over whatever is there,
    or with ``replace=False`` only if nothing is (``OutputExistsError`` otherwise, also for a
    file that appeared while the output was being made). A hard link does that atomically;
    where the file system has none, the name is checked and then renamed."""
    _check_target(target, replace)
    if replace:
        os.replace(temporary, target)
        return
    try:
        os.link(temporary, target)
    except FileExistsError:
        raise OutputExistsError(f"{target} exists") from None
    except OSError as error:  # no hard links here (FAT, some network and FUSE file systems)
        if error.errno not in (errno.EPERM, errno.ENOTSUP, errno.EOPNOTSUPP, errno.EXDEV, errno.EMLINK):
            raise
        _check_target(target, replace)
        os.replace(temporary, target)
        return
    temporary.unlink()


def write_atomically(target: Path, data: bytes, replace: bool = True) -> None:
    """Write ``data`` to ``target`` through a temporary file, flushed to disk, renamed over it
    (``publish``; with ``replace=False`` an existing ``target`` raises ``OutputExistsError``);
    on any failure (``OSError``, or an interrupt) the temporary file is removed and the error
    goes on. A name that is a folder (``""``, ``"."``) raises ``IsADirectoryError``, a device,
    FIFO or socket ``FileExistsError`` (``check_replaceable``)."""
    _check_target(target, replace)
    temporary = stream = None
    try:
        with interrupts.held():  # an interrupt waits until the file is known here, to be removed
            descriptor, temporary = create_temporary(target)
            stream = os.fdopen(descriptor, "wb")
        with stream:
            stream.write(data)
            stream.flush()
            os.fsync(stream.fileno())  # on disk before the rename makes it the file
        publish(temporary, target, replace)
    except BaseException:
        if stream is not None:
            stream.close()
        if temporary is not None:
            temporary.unlink(missing_ok=True)
        raise
