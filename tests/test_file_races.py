"""Files swapped while they are read: every check is made on the opened file, not on its path.

A loader that checks a path (regular file? inside the model's folder?) and then opens it by
name can be fooled in between: a symlink out of the folder, or a FIFO that blocks the open
forever. These tests make the swap happen right after the path was checked.
"""

from __future__ import annotations

import os
import shutil
import threading
from pathlib import Path

import numpy as np
import pytest
from conftest import SAMPLES

from player.errors import FileReadError
from player.loaders import text_file
from player.loaders.gltf import container, load_gltf
from player.loaders.text_file import read_regular_file, read_text

BOX_ANIMATED = SAMPLES / "gltf" / "BoxAnimated" / "glTF"
BUFFER = "BoxAnimated0.bin"


@pytest.fixture
def model(tmp_path: Path) -> Path:
    """BoxAnimated (.gltf with an external buffer) in ``tmp_path/model``; a same-sized decoy
    buffer of zeros lies outside that folder."""
    folder = tmp_path / "model"
    shutil.copytree(BOX_ANIMATED, folder)
    (tmp_path / "outside.bin").write_bytes(bytes((folder / BUFFER).stat().st_size))
    return folder / "BoxAnimated.gltf"


def swap_after_the_check(monkeypatch: pytest.MonkeyPatch, swap) -> None:
    """Make ``swap(path)`` run right after the URI was resolved and found inside the folder."""
    resolve = container.GltfDocument.resolve_uri

    def resolve_then_swap(self, uri: str, where: str) -> Path:
        target = resolve(self, uri, where)
        swap(target)
        return target

    monkeypatch.setattr(container.GltfDocument, "resolve_uri", resolve_then_swap)


def test_the_sample_loads_from_its_copy(model: Path) -> None:
    """The fixture itself is sound: the copied model loads, keyed from its own buffer."""
    loaded = load_gltf(model)
    assert loaded.clips and np.isfinite(next(iter(loaded.clips.values())).end)


def test_a_buffer_swapped_for_a_symlink_out_of_the_folder_is_refused(
    model: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    def to_symlink(target: Path) -> None:
        target.unlink()
        target.symlink_to(model.parent.parent / "outside.bin")

    swap_after_the_check(monkeypatch, to_symlink)
    with pytest.raises(FileReadError, match=r"resolves outside the folder") as caught:
        load_gltf(model)
    assert BUFFER in str(caught.value) and "buffers[0].uri" in str(caught.value)


def test_a_folder_swapped_for_a_symlink_out_is_refused(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A folder on the path replaced after the check: the opened file's real path is outside."""
    folder = tmp_path / "model"
    (folder / "data").mkdir(parents=True)
    outside = tmp_path / "elsewhere"
    outside.mkdir()
    (folder / "data" / "a.bin").write_bytes(b"inside")
    (outside / "a.bin").write_bytes(b"outside")
    os.replace(folder / "data", tmp_path / "moved")
    (folder / "data").symlink_to(outside)
    with pytest.raises(FileReadError, match="resolves outside the folder"):
        read_regular_file(folder / "data" / "a.bin", inside=folder)
    assert read_regular_file(tmp_path / "moved" / "a.bin", inside=tmp_path) == b"inside"


def test_a_buffer_swapped_for_a_fifo_is_refused_without_blocking(
    model: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    def to_fifo(target: Path) -> None:
        target.unlink()
        os.mkfifo(target)

    swap_after_the_check(monkeypatch, to_fifo)
    outcome: list[BaseException] = []

    def load() -> None:
        try:
            load_gltf(model)
        except BaseException as failure:  # handed to the test thread
            outcome.append(failure)

    worker = threading.Thread(target=load, daemon=True)
    worker.start()
    worker.join(timeout=20)
    if worker.is_alive():  # unblock the open so the thread can end, then fail
        with open(model.parent / BUFFER, "wb"):
            pass
        pytest.fail("opening a FIFO blocked")
    assert len(outcome) == 1 and isinstance(outcome[0], FileReadError)
    assert "not a regular file" in str(outcome[0])


def test_a_file_that_changes_size_while_read_is_refused(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    file = tmp_path / "clip.json"
    file.write_text("{}")
    real_fstat = os.fstat

    def stale_fstat(descriptor: int) -> os.stat_result:  # the size as it was before a write
        status = real_fstat(descriptor)
        return os.stat_result((*status[:6], status.st_size - 1, *status[7:]))

    monkeypatch.setattr(text_file.os, "fstat", stale_fstat)
    with pytest.raises(FileReadError, match="changed while it was read"):
        read_text(file)


def test_without_an_os_path_query_the_opened_file_must_be_the_checked_one(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Where the OS cannot name an open file's path, its identity is compared with the path's."""
    monkeypatch.setattr(text_file, "opened_path", lambda descriptor: None)
    (tmp_path / "inside.bin").write_bytes(b"ok")
    (tmp_path / "outside.bin").write_bytes(b"no")
    folder = tmp_path / "folder"
    folder.mkdir()
    shutil.copy(tmp_path / "inside.bin", folder / "inside.bin")
    (folder / "link.bin").symlink_to(tmp_path / "outside.bin")
    assert read_regular_file(folder / "inside.bin", inside=folder) == b"ok"
    with pytest.raises(FileReadError):
        read_regular_file(folder / "link.bin", inside=folder)


def test_the_opened_path_is_the_real_one(tmp_path: Path) -> None:
    """The OS query this relies on names the file behind a symlink (Linux here)."""
    (tmp_path / "real.bin").write_bytes(b"x")
    (tmp_path / "link.bin").symlink_to(tmp_path / "real.bin")
    descriptor = os.open(tmp_path / "link.bin", os.O_RDONLY)
    try:
        assert text_file.opened_path(descriptor) == (tmp_path / "real.bin").resolve()
    finally:
        os.close(descriptor)


def test_refusals_are_worded_once(tmp_path: Path) -> None:
    """The checks made on the open file are not wrapped again as an OS error."""
    (tmp_path / "folder.bvh").mkdir()
    os.mkfifo(tmp_path / "pipe.bvh")
    for name, reason in (("folder.bvh", "is a directory, not a file"), ("pipe.bvh", "not a regular file")):
        with pytest.raises(FileReadError) as caught:
            read_text(tmp_path / name)
        assert str(caught.value) == f"{tmp_path / name}: {reason}" + (
            " (a FIFO, device or socket)" if name == "pipe.bvh" else ""
        )


def test_a_socket_is_called_a_special_file(tmp_path: Path) -> None:
    import socket

    path = tmp_path / "s.json"
    server = socket.socket(socket.AF_UNIX)
    try:
        server.bind(str(path))
        with pytest.raises(FileReadError, match=r"s\.json: not a regular file \(a FIFO, device or socket\)$"):
            read_text(path)
    finally:
        server.close()


def test_the_folder_check_goes_by_identity_too(tmp_path: Path) -> None:
    """A path the OS spells differently (case, a bind mount) still counts as inside."""
    folder = tmp_path / "folder"
    (folder / "sub").mkdir(parents=True)
    (tmp_path / "alias").symlink_to(folder)
    assert text_file._within(folder / "sub" / "a.bin", tmp_path / "alias")
    assert not text_file._within(tmp_path / "a.bin", folder)
