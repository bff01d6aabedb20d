"""Frame sinks: PNG sequences and stills, MP4 and GIF; safe writes, overwrite rules, determinism."""

from __future__ import annotations

import gc
import hashlib
import os
import signal
import subprocess
import sys
import time
import warnings
from collections.abc import Callable
from pathlib import Path

import imageio_ffmpeg
import numpy as np
import pytest
from PIL import Image
from signals import (
    AFTER_THE_COMMAND,
    AT_FIRST_CALL,
    HALFWAY_THROUGH_A_FRAME,
    LIBRARY_RENDER,
    STOPPED,
    TWICE_WHILE_FFMPEG_HANGS,
    WHILE_FFMPEG_STARTS,
    assert_stopped,
    run_signalled,
)

from player.apps import cli
from player.apps import render as render_module
from player.errors import InvalidArgumentError, OutputExistsError, PlayerError
from player.rendering import output
from player.rendering.output import gif_delays, open_sink

BVH = Path(__file__).resolve().parents[1].parent / "shared" / "samples" / "bvh" / "sinusoidal.bvh"


def frames(count: int = 5, height: int = 48, width: int = 64) -> list[np.ndarray]:
    """Smooth gradients (no wrap-around edges) that move a little every frame."""
    y, x = np.mgrid[0:height, 0:width]
    result = []
    for i in range(count):
        frame = np.empty((height, width, 3), np.uint8)
        frame[..., 0] = np.clip(x * 180 // max(width - 1, 1) + i * 8, 0, 255)
        frame[..., 1] = np.clip(y * 180 // max(height - 1, 1) + i * 5, 0, 255)
        frame[..., 2] = np.clip((x + y) * 2 + 20 + i * 3, 0, 255)
        result.append(frame)
    return result


def render(
    out: Path | str, images: list[np.ndarray], fps: float = 30.0, force: bool = False
) -> output.FrameSink:
    """Write ``images`` through a sink and return it (closed)."""
    with open_sink(out, fps, len(images), force=force) as sink:
        for image in images:
            sink.write(image)
    return sink


def listing(folder: Path) -> list[str]:
    """Every file and folder under ``folder``, relative, sorted (temporaries would show up here)."""
    return sorted(str(path.relative_to(folder)) for path in folder.rglob("*"))


def digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def read_mp4(path: Path) -> tuple[tuple[int, int], list[np.ndarray]]:
    """The size and decoded RGB frames of an MP4, through imageio-ffmpeg."""
    with warnings.catch_warnings():
        # read_frames leaves ffmpeg's pipes open when ffmpeg has already exited at the end
        warnings.simplefilter("ignore", ResourceWarning)
        reader = imageio_ffmpeg.read_frames(str(path))
        meta = next(reader)
        width, height = meta["size"]
        decoded = [np.frombuffer(data, np.uint8).reshape(height, width, 3) for data in reader]
        del reader
        gc.collect()
    return (width, height), decoded


def read_gif(path: Path) -> tuple[list[np.ndarray], list[int], int | None]:
    with Image.open(path) as image:
        loop = image.info.get("loop")
        pixels, durations = [], []
        for index in range(image.n_frames):
            image.seek(index)
            pixels.append(np.asarray(image.convert("RGB")))
            durations.append(image.info["duration"])
    return pixels, durations, loop


# PNG ---------------------------------------------------------------------------------------------


def test_png_sequence_round_trip(tmp_path: Path) -> None:
    images = frames()
    sink = render(tmp_path / "out" / "nested" / "frame_{:04d}.png", images)
    names = [f"frame_{i:04d}.png" for i in range(5)]
    assert [p.name for p in sink.paths] == names
    assert listing(tmp_path) == ["out", "out/nested", *[f"out/nested/{n}" for n in names]]
    for path, image in zip(sink.paths, images, strict=True):
        with Image.open(path) as read:
            assert read.mode == "RGB"
            np.testing.assert_array_equal(np.asarray(read), image)


def test_png_plain_field_and_zero_index_field(tmp_path: Path) -> None:
    assert [p.name for p in render(tmp_path / "shot_{}.png", frames(3)).paths] == [
        "shot_0.png",
        "shot_1.png",
        "shot_2.png",
    ]
    assert render(tmp_path / "b_{0:03d}.png", frames(2)).paths[1].name == "b_001.png"
    assert render(tmp_path / "c{{x}}_{:x}.png", frames(2)).paths[1].name == "c{x}_1.png"


def test_png_still(tmp_path: Path) -> None:
    image = frames(1)[0]
    sink = render(tmp_path / "still.png", [image])
    assert sink.paths == (tmp_path / "still.png",)
    with Image.open(tmp_path / "still.png") as read:
        np.testing.assert_array_equal(np.asarray(read), image)
    with pytest.raises(InvalidArgumentError, match=r"one frame.*still_\{:04d\}\.png"):
        open_sink(tmp_path / "still.png", 30, 2, force=True)


def test_png_non_contiguous_frame(tmp_path: Path) -> None:
    wide = frames(1, 48, 128)[0]
    view = wide[:, ::2]
    render(tmp_path / "v.png", [view])
    with Image.open(tmp_path / "v.png") as read:
        np.testing.assert_array_equal(np.asarray(read), view)


# MP4 ---------------------------------------------------------------------------------------------


def test_mp4_frames_size_and_pixels(tmp_path: Path) -> None:
    images = frames(6)
    sink = render(tmp_path / "clip.mp4", images, fps=24)
    assert sink.paths == (tmp_path / "clip.mp4",)
    assert listing(tmp_path) == ["clip.mp4"]
    size, decoded = read_mp4(tmp_path / "clip.mp4")
    assert size == (64, 48)
    assert len(decoded) == 6
    for got, want in zip(decoded, images, strict=True):
        assert np.abs(got.astype(int) - want).mean() < 6


def test_mp4_odd_size_is_padded(tmp_path: Path) -> None:
    images = frames(3, 47, 63)
    render(tmp_path / "odd.mp4", images)
    size, decoded = read_mp4(tmp_path / "odd.mp4")
    assert size == (64, 48)
    assert len(decoded) == 3
    for got, want in zip(decoded, images, strict=True):
        assert np.abs(got[:47, :63].astype(int) - want).mean() < 6
        assert np.abs(got[47, :63].astype(int) - want[46]).mean() < 8  # the repeated last row


def test_mp4_is_byte_identical(tmp_path: Path) -> None:
    images = frames(8)
    render(tmp_path / "a.mp4", images)
    render(tmp_path / "b.mp4", images)
    assert digest(tmp_path / "a.mp4") == digest(tmp_path / "b.mp4")


def collect_ffmpeg_pipes() -> None:
    """imageio-ffmpeg leaves its pipe to an ffmpeg that exited first open; collect it here, not
    as an unraisable ResourceWarning in a later test."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ResourceWarning)
        gc.collect()


def ffmpeg_limited_to(monkeypatch: pytest.MonkeyPatch, limit: int) -> None:
    """Start the sinks' ffmpeg with a file size limit of ``limit`` bytes: it dies (SIGXFSZ) part
    way through the file, as it stops on a full disk, with a truncated file left behind."""
    import resource

    real = imageio_ffmpeg.write_frames

    def limited(*args: object, **kwargs: object):  # type: ignore[no-untyped-def]
        encoder = real(*args, **kwargs)
        soft, hard = resource.getrlimit(resource.RLIMIT_FSIZE)
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, hard))  # inherited by ffmpeg only
        try:
            encoder.send(None)  # ffmpeg starts here
        finally:
            resource.setrlimit(resource.RLIMIT_FSIZE, (soft, hard))
        try:
            yield
            while True:
                encoder.send((yield))
        finally:
            encoder.close()

    monkeypatch.setattr(imageio_ffmpeg, "write_frames", limited)


@pytest.mark.filterwarnings("ignore::ResourceWarning")  # imageio-ffmpeg's pipe to an exited ffmpeg
@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")
def test_mp4_that_ffmpeg_could_not_finish_is_an_error(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """ffmpeg stopped by a full disk (here a file size limit) left a truncated MP4 without its
    index; the sink published it and the command said it wrote every frame, exit 0."""
    ffmpeg_limited_to(monkeypatch, 4096)
    noisy = [np.random.default_rng(i).integers(0, 256, (240, 320, 3), np.uint8) for i in range(10)]
    stopped = r"clip\.mp4: ffmpeg (did not finish the file|stopped while encoding)"
    with pytest.raises(PlayerError, match=stopped):
        render(tmp_path / "clip.mp4", noisy)
    collect_ffmpeg_pipes()
    assert listing(tmp_path) == []  # neither the file nor its temporary


@pytest.mark.filterwarnings("ignore::ResourceWarning")  # imageio-ffmpeg's pipe to an exited ffmpeg
@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")
def test_mp4_on_a_full_disk_says_why_in_one_line(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capfd: pytest.CaptureFixture[str]
) -> None:
    """ffmpeg's own complaints on a full disk (seven lines, "Error muxing a packet" and the
    like) went to standard error beside the command's one line; its reason is in that line."""
    real = imageio_ffmpeg.write_frames

    def full_disk(path: str, *args: object, **kwargs: object):  # type: ignore[no-untyped-def]
        return real("/dev/full", *args, **kwargs)  # every write: No space left on device

    monkeypatch.setattr(imageio_ffmpeg, "write_frames", full_disk)
    noisy = [np.random.default_rng(i).integers(0, 256, (240, 320, 3), np.uint8) for i in range(10)]
    with pytest.raises(PlayerError, match=r"cannot write .*clip\.mp4: .*No space left on device") as failure:
        render(tmp_path / "clip.mp4", noisy)
    assert "\n" not in str(failure.value)
    del failure
    collect_ffmpeg_pipes()
    assert capfd.readouterr().err == ""
    assert listing(tmp_path) == []


def test_mp4_frame_count_reads_the_index(tmp_path: Path) -> None:
    render(tmp_path / "clip.mp4", frames(7))
    assert output.mp4_frame_count(tmp_path / "clip.mp4") == 7
    data = (tmp_path / "clip.mp4").read_bytes()
    (tmp_path / "cut.mp4").write_bytes(data[: len(data) - 10])
    assert output.mp4_frame_count(tmp_path / "cut.mp4") is None
    (tmp_path / "none.mp4").write_bytes(b"")
    assert output.mp4_frame_count(tmp_path / "none.mp4") is None


# GIF ---------------------------------------------------------------------------------------------


def test_gif_frames_durations_and_loop(tmp_path: Path) -> None:
    images = frames(7)
    sink = render(tmp_path / "anim.gif", images, fps=30)
    assert sink.paths == (tmp_path / "anim.gif",)
    pixels, durations, loop = read_gif(tmp_path / "anim.gif")
    assert len(pixels) == 7
    assert durations == [30, 40, 30, 30, 40, 30, 30]
    assert loop == 0
    for got, want in zip(pixels, images, strict=True):
        assert got.shape == want.shape
        assert np.abs(got.astype(int) - want).mean() < 6


def test_gif_exact_colours_and_slow_rate(tmp_path: Path) -> None:
    images = [np.full((8, 10, 3), (10 * i, 200, 40), np.uint8) for i in range(3)]
    render(tmp_path / "flat.gif", images, fps=10)
    pixels, durations, _ = read_gif(tmp_path / "flat.gif")
    assert durations == [100, 100, 100]
    for got, want in zip(pixels, images, strict=True):
        np.testing.assert_array_equal(got, want)


def test_gif_delays_follow_fps() -> None:
    assert sum(gif_delays(300, 30)) == 1000
    assert sum(gif_delays(240, 24)) == 1000
    assert sum(gif_delays(1001, 29.97)) == round(100 * 1001 / 29.97)
    assert gif_delays(5, 100) == [2, 2, 2, 2, 2]  # viewers slow down shorter delays


# Determinism -------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["f_{:03d}.png", "anim.gif", "still.png"])
def test_same_frames_same_bytes(tmp_path: Path, name: str) -> None:
    images = frames(1 if name == "still.png" else 4)
    first = render(tmp_path / "a" / name, images).paths
    second = render(tmp_path / "b" / name, images).paths
    assert [digest(p) for p in first] == [digest(p) for p in second]


# Overwriting -------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["f_{:02d}.png", "still.png", "clip.mp4", "anim.gif"])
def test_overwrite_needs_force(tmp_path: Path, name: str) -> None:
    count = 1 if name == "still.png" else 3
    first = render(tmp_path / name, frames(count))
    before = [digest(p) for p in first.paths]
    with pytest.raises(OutputExistsError, match="force=True"):
        open_sink(tmp_path / name, 30, count)
    assert [digest(p) for p in first.paths] == before
    brighter = [np.clip(image.astype(int) + 40, 0, 255).astype(np.uint8) for image in frames(count)]
    second = render(tmp_path / name, brighter, force=True)
    assert second.paths == first.paths
    assert [digest(p) for p in second.paths] != before
    assert len(listing(tmp_path)) == len(first.paths)


def test_png_sequence_checks_every_name_up_front(tmp_path: Path) -> None:
    (tmp_path / "f_0003.png").write_bytes(b"keep")
    with pytest.raises(OutputExistsError, match=r"f_0003\.png exists.*force=True") as caught:
        open_sink(tmp_path / "f_{:04d}.png", 30, 5)
    assert caught.value.field == "out" and caught.value.situation.startswith(str(tmp_path / "f_0003.png"))
    assert listing(tmp_path) == ["f_0003.png"]
    render(tmp_path / "f_{:04d}.png", frames(3))  # the existing frame is beyond these three
    assert (tmp_path / "f_0003.png").read_bytes() == b"keep"


def test_directory_in_the_way(tmp_path: Path) -> None:
    (tmp_path / "clip.mp4").mkdir()
    (tmp_path / "f_1.png").mkdir()
    with pytest.raises(InvalidArgumentError, match="is a directory"):
        open_sink(tmp_path / "clip.mp4", 30, 3, force=True)
    with pytest.raises(InvalidArgumentError, match="is a directory"):
        open_sink(tmp_path / "f_{}.png", 30, 3, force=True)


def test_folder_that_cannot_be_created(tmp_path: Path) -> None:
    (tmp_path / "file").write_text("not a folder")
    with pytest.raises(InvalidArgumentError, match="cannot create the folder") as raised:
        open_sink(tmp_path / "file" / "frames" / "f_{}.png", 30, 2)
    assert str(raised.value).endswith(f"{tmp_path / 'file'} is not a folder")  # not "File exists"


def test_unwritable_folder(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    real_open = os.open

    def refuse_temporaries(path: object, *args: object, **kwargs: object) -> int:
        if str(path).endswith(".tmp"):
            raise PermissionError(13, "Permission denied", str(path))
        return real_open(path, *args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(output.os, "open", refuse_temporaries)
    for name in ["f_{}.png", "clip.mp4", "anim.gif"]:
        with pytest.raises(InvalidArgumentError, match=r"cannot write .*Permission denied") as caught:
            open_sink(tmp_path / name, 30, 2)
        assert isinstance(caught.value, PlayerError)
    assert listing(tmp_path) == []


# Interrupted renders -----------------------------------------------------------------------------


class Boom(Exception):
    pass


@pytest.mark.parametrize("name", ["clip.mp4", "anim.gif", "f_{:02d}.png"])
@pytest.mark.parametrize("error", [Boom, KeyboardInterrupt])
def test_exception_leaves_no_output(tmp_path: Path, name: str, error: type[BaseException]) -> None:
    images = frames(4)
    with pytest.raises(error), open_sink(tmp_path / "new" / name, 30, 4) as sink:
        if not name.endswith(".png"):  # a PNG sequence keeps the frames already complete
            sink.write(images[0])
            sink.write(images[1])
        raise error()
    assert listing(tmp_path) == []  # no file, no temporary, not even the folder it created
    assert sink.closed


def test_png_interrupted_keeps_complete_frames_only(tmp_path: Path) -> None:
    images = frames(4)
    with pytest.raises(Boom), open_sink(tmp_path / "f_{}.png", 30, 4) as sink:
        sink.write(images[0])
        sink.write(images[1])
        raise Boom()
    assert listing(tmp_path) == ["f_0.png", "f_1.png"]
    with Image.open(tmp_path / "f_1.png") as read:
        np.testing.assert_array_equal(np.asarray(read), images[1])


def test_interrupted_overwrite_keeps_the_old_file(tmp_path: Path) -> None:
    render(tmp_path / "clip.gif", frames(2))
    before = digest(tmp_path / "clip.gif")
    with pytest.raises(Boom), open_sink(tmp_path / "clip.gif", 30, 2, force=True) as sink:
        sink.write(frames(2)[1])
        raise Boom()
    assert digest(tmp_path / "clip.gif") == before
    assert listing(tmp_path) == ["clip.gif"]


def test_close_without_frames_and_abort(tmp_path: Path) -> None:
    sink = open_sink(tmp_path / "clip.mp4", 30, 3)
    with pytest.raises(InvalidArgumentError, match="no frames"):
        sink.close()
    assert listing(tmp_path) == []
    sink = open_sink(tmp_path / "anim.gif", 30, 3)
    sink.write(frames(1)[0])
    sink.abort()
    assert listing(tmp_path) == []
    with pytest.raises(InvalidArgumentError, match="closed"):
        sink.write(frames(1)[0])


# Interrupted renders through the command line ---------------------------------------------------


def interrupting(monkeypatch: pytest.MonkeyPatch, error: type[BaseException], after: int) -> None:
    """Make ``render_images`` raise ``error`` instead of yielding frame ``after`` (as Ctrl+C would)."""
    real = render_module.render_images

    def images(*args, **kwargs):
        frames = real(*args, **kwargs)
        try:
            for index, image in enumerate(frames):
                if index == after:
                    raise error()
                yield image
        finally:
            frames.close()

    monkeypatch.setattr(render_module, "render_images", images)


def render_command(out: Path, *extra: str) -> int:
    """``player render`` of the small BVH into ``out`` (five frames, a still for a plain .png)."""
    frames = ["--time", "0.2"] if out.suffix == ".png" and "{" not in out.name else ["--frames", "0:5"]
    return cli.main(["render", str(BVH), *frames, "--size", "32x24", "--out", str(out), "--quiet", *extra])


@pytest.mark.parametrize("name", ["clip.mp4", "anim.gif", "still.png"])
def test_an_output_that_is_a_symbolic_link_is_replaced_not_written_through(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], name: str
) -> None:
    """As the README says: a link counts as existing (a dangling one too), and --force puts the
    new file in the link's place, never writing through it to its target."""
    target, link, dangling = tmp_path / "target.txt", tmp_path / name, tmp_path / ("gone" + name)
    target.write_bytes(b"keep me")
    link.symlink_to(target)
    dangling.symlink_to(tmp_path / "nowhere")
    for out in (link, dangling):
        assert render_command(out) == 2
        assert "--force" in capsys.readouterr().err and out.is_symlink()
    assert render_command(link, "--force") == 0
    assert not link.is_symlink() and link.stat().st_size > 0 and target.read_bytes() == b"keep me"


@pytest.mark.parametrize("name", ["clip.mp4", "anim.gif", "still.png", "f_{:02d}.png"])
@pytest.mark.parametrize("error", [Boom, KeyboardInterrupt])
def test_interrupted_render_command_leaves_no_partial_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], name: str, error
) -> None:
    interrupting(monkeypatch, error, after=0 if name == "still.png" else 2)
    out = tmp_path / "new" / name
    if error is KeyboardInterrupt:
        assert render_command(out) == 130
        assert "interrupted" in capsys.readouterr().err
    else:
        with pytest.raises(Boom):
            render_command(out)
    if name.startswith("f_"):  # the two complete frames stay; nothing else
        assert listing(tmp_path) == ["new", "new/f_00.png", "new/f_01.png"]
    else:  # no file, no temporary, not even the folder the sink created
        assert listing(tmp_path) == []


@pytest.mark.parametrize("name", ["clip.mp4", "f_{:02d}.png"])
def test_render_command_keeps_existing_files(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], name: str
) -> None:
    existing = tmp_path / ("clip.mp4" if name == "clip.mp4" else "f_03.png")
    existing.write_bytes(b"keep me")
    assert render_command(tmp_path / name) == 2  # refused before anything is rendered
    assert "--force" in capsys.readouterr().err
    assert listing(tmp_path) == [existing.name] and existing.read_bytes() == b"keep me"
    interrupting(monkeypatch, KeyboardInterrupt, after=2)
    assert render_command(tmp_path / name, "--force") == 130  # forced, but interrupted
    assert existing.read_bytes() == b"keep me"  # an MP4 is renamed into place only when complete
    expected = ["clip.mp4"] if name == "clip.mp4" else ["f_00.png", "f_01.png", "f_03.png"]
    assert listing(tmp_path) == expected


def _interrupted(
    arguments: list[str], wait: Callable[[subprocess.Popen], None], sent: int = signal.SIGINT
) -> tuple[int, str]:
    """Run ``python -m player ARGUMENTS``, send ``sent`` (Ctrl-C) once ``wait`` returns: status and stderr."""
    process = subprocess.Popen(
        [sys.executable, "-m", "player", *arguments],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        wait(process)
        process.send_signal(sent)
        _, errors = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    return process.returncode, errors


def test_ctrl_c_during_a_real_render_leaves_no_file(tmp_path: Path) -> None:
    def rendering(process: subprocess.Popen) -> None:
        deadline = time.monotonic() + 60
        while not list(tmp_path.glob(".clip.mp4.*.tmp")) and time.monotonic() < deadline:
            time.sleep(0.02)  # the sink's temporary file exists once the render has begun
        time.sleep(1.0)  # frames are being drawn and encoded
        assert process.poll() is None, "the render ended before it could be interrupted"

    arguments = [
        "render",
        str(BVH),
        "--frames",
        "0:5000",
        "--size",
        "64x48",
        "--out",
        str(tmp_path / "clip.mp4"),
    ]
    status, errors = _interrupted([*arguments, "--quiet"], rendering)
    assert status == 130 and "interrupted" in errors, errors
    assert listing(tmp_path) == []


@pytest.mark.parametrize("delay", [0.2, 0.35, 0.5, 0.8])
@pytest.mark.parametrize("sent", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_while_the_command_starts_is_one_line(tmp_path: Path, delay: float, sent: int) -> None:
    """Ctrl-C in the first second (numpy, numba and moderngl still importing) printed a Python
    traceback from inside the imports, and SIGTERM killed the process without a word; now it is
    "player: interrupted" and 130 (terminated, 143) at any point."""
    arguments = ["render", "--frames", "0:300", "--quiet", "--out", str(tmp_path / "a.mp4")]
    status, errors = _interrupted(arguments, lambda _: time.sleep(delay), sent)
    # or killed by the signal after the line: what Python does when a Ctrl-C passed through a C
    # extension's code (a shell reports that as 130 too)
    expected, line = STOPPED[sent]
    assert status in (expected, -sent) and errors.strip() == line, errors
    assert listing(tmp_path) == []


def test_a_ctrl_c_before_the_handlers_are_in_is_one_line(tmp_path: Path) -> None:
    """A Ctrl-C while the entry point imported ``player.interrupts`` (its first
    ``contextmanager``), before its handlers were in place, printed a traceback."""
    arguments = ["render", "--frames", "0:3", "--out", str(tmp_path / "a.mp4")]
    done = run_signalled(AT_FIRST_CALL, signal.SIGINT, arguments, module="contextlib", path="contextmanager")
    assert_stopped(done, signal.SIGINT)
    assert listing(tmp_path) == []


@pytest.mark.parametrize(
    ("module", "path", "extra"),
    [
        # Python functions moderngl's C code calls while it builds a program
        ("_moderngl", "resolve_includes", ["--frames", "0:30", "--out", "a.mp4"]),
        ("_moderngl", "make_uniform", ["--frames", "0:30", "--out", "a.mp4"]),
        ("_moderngl", "make_storage_block", ["--time", "0", "--gpu-animation", "--out", "a.png"]),
        # the first frame's read: the signal is kept until moderngl returns, then that frame
        # is not written (a PNG sequence keeps the frames written before the signal)
        ("moderngl", "Framebuffer.read", ["--frames", "0:3", "--out", "f_{:04d}.png"]),
        # the context's release after the last frame: the finished MP4 is not published
        ("moderngl", "Context.release", ["--frames", "0:3", "--out", "a.mp4"]),
    ],
)
@pytest.mark.parametrize("sent", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_inside_moderngl_is_one_line(
    tmp_path: Path, module: str, path: str, extra: list[str], sent: int
) -> None:
    """moderngl stores what its Python callbacks return without checking: a Ctrl-C raised in one
    (0.8 s into a render, while the shaders compiled) was a segfault with nothing on stderr."""
    arguments = ["render", "--quiet", *extra[:-1], str(tmp_path / extra[-1])]
    assert_stopped(run_signalled(AT_FIRST_CALL, sent, arguments, module=module, path=path), sent)
    assert listing(tmp_path) == []


@pytest.mark.parametrize("nth", [4, 8])
@pytest.mark.parametrize("sent", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_while_numba_loads_its_cache_is_one_line(tmp_path: Path, sent: int, nth: int) -> None:
    """A Ctrl-C raised in LLVM's object-cache callback (the nth library numba loads from its
    cache) was dropped by ctypes, which returned no machine code, and numba then wrote
    through a null symbol address: a segfault (seen 1 in 400 runs with the signal at random)."""
    command = [
        sys.executable,
        "-m",
        "player",
        "render",
        "--frames",
        "0:1",
        "--out",
        str(tmp_path / "warm.png"),
    ]
    warm = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert warm.returncode == 0, warm.stderr  # the cache is there to load
    arguments = ["render", "--quiet", "--frames", "0:3", "--out", str(tmp_path / "a.mp4")]
    path = "CPUCodeLibrary._object_getbuffer_hook"
    done = run_signalled(AT_FIRST_CALL, sent, arguments, module="numba.core.codegen", path=path, nth=nth)
    assert_stopped(done, sent)
    assert listing(tmp_path) == ["warm.png"]


def test_a_signal_while_numba_compiles_stops_the_compiling(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Only llvmlite's execution engine keeps a signal for later: one in numba's type inference
    (a first run after installing compiles for about 10 s) stops the command there, and no loop
    gets compiled and cached after it (keeping it for the next frame compiled them all first)."""
    cache = tmp_path / "cache"
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(cache))  # nothing cached: every loop compiles
    arguments = ["render", "--quiet", "--frames", "0:3", "--out", str(tmp_path / "a.mp4")]
    path = "NopythonTypeInference.run_pass"
    done = run_signalled(AT_FIRST_CALL, signal.SIGINT, arguments, module="numba.core.typed_passes", path=path)
    assert done.returncode in (130, -signal.SIGINT) and done.stderr.strip() == "player: interrupted", (
        done.stderr
    )
    assert list(cache.rglob("*.nbi")) == []
    assert [name for name in listing(tmp_path) if not name.startswith("cache")] == []


@pytest.mark.parametrize("sent", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_while_ffmpeg_starts_leaves_no_file_and_no_ffmpeg(tmp_path: Path, sent: int) -> None:
    """A Ctrl-C inside ``subprocess.Popen`` (1.5 s into a render) left ffmpeg running unwatched,
    and it wrote the temporary MP4 again after the sink had removed it (a 225-byte hidden file)."""
    arguments = ["render", "--frames", "0:30", "--quiet", "--out", str(tmp_path / "a.mp4")]
    done = run_signalled(WHILE_FFMPEG_STARTS, sent, arguments)
    assert_stopped(done, sent)
    assert done.stdout.strip() == "no child is left"  # ffmpeg was waited for before the file went
    time.sleep(0.5)  # an ffmpeg left running would write its file by now
    assert listing(tmp_path) == []


@pytest.mark.parametrize("sent", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_halfway_through_a_frame_is_one_line(tmp_path: Path, sent: int) -> None:
    """A SIGTERM while a frame went through ffmpeg's pipe left ffmpeg half a frame, and ffmpeg
    printed "Invalid buffer size, packet size 131072 < expected frame_size 2764800" and a second
    line before "player: terminated" (seen in random-signal runs); frames now go whole."""
    arguments = [
        "render",
        "--frames",
        "0:30",
        "--size",
        "640x360",
        "--quiet",
        "--out",
        str(tmp_path / "a.mp4"),
    ]
    assert_stopped(run_signalled(HALFWAY_THROUGH_A_FRAME, sent, arguments), sent)
    assert listing(tmp_path) == []


@pytest.mark.parametrize("sent", [signal.SIGINT, signal.SIGTERM])
def test_a_second_signal_breaks_a_start_of_ffmpeg_that_hangs(tmp_path: Path, sent: int) -> None:
    """ffmpeg starts whole (a signal waits for its start), so while a start hung only SIGKILL
    ended the command; the second signal now ends it at once."""
    arguments = ["render", "--frames", "0:30", "--quiet", "--out", str(tmp_path / "a.mp4")]
    # The start hangs for 200 s, past run_signalled's 120 s timeout, so the run ends in time
    # only if the second signal breaks it (a 25 s bound on a 30 s hang failed a loaded machine).
    done = run_signalled(TWICE_WHILE_FFMPEG_HANGS, sent, arguments)
    assert_stopped(done, sent)
    assert listing(tmp_path) == []


@pytest.mark.parametrize("injected", ["moderngl's callback", "ffmpeg's start"])
def test_the_library_used_directly_is_interrupted_cleanly_too(tmp_path: Path, injected: str) -> None:
    """Without the command's handlers (Python's own Ctrl-C handler), a Ctrl-C in moderngl's
    callbacks still segfaulted and one inside ffmpeg's start still left its file behind."""
    out = str(tmp_path / "a.mp4")
    if injected == "moderngl's callback":
        done = run_signalled(
            AT_FIRST_CALL, signal.SIGINT, [], LIBRARY_RENDER, module="_moderngl", path="make_uniform", out=out
        )
    else:
        done = run_signalled(WHILE_FFMPEG_STARTS, signal.SIGINT, [], LIBRARY_RENDER, out=out)
    printed = done.stdout.splitlines()
    assert done.returncode == 0 and printed[0] == "KeyboardInterrupt", (done.returncode, done.stderr)
    assert printed[1:] in ([], ["no child is left"]), printed  # ffmpeg was waited for
    time.sleep(0.5)  # an ffmpeg left running would write its file by now
    assert listing(tmp_path) == []


def test_a_signal_while_fit_plots_leaves_neither_file(tmp_path: Path) -> None:
    """fit wrote its clip before making the plot (1.3 s of a 3.7 s run): a Ctrl-C during the
    plot left the clip behind. Now the plot comes first and the clip follows it whole."""
    clip, plot = tmp_path / "f.clip.json", tmp_path / "f.png"
    arguments = ["fit", str(BVH), "--out", str(clip), "--plot", str(plot)]
    done = run_signalled(
        AT_FIRST_CALL, signal.SIGINT, arguments, module="matplotlib.figure", path="Figure.savefig"
    )
    assert_stopped(done, signal.SIGINT)
    assert listing(tmp_path) == []


@pytest.mark.parametrize("sent", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_after_the_command_finished_changes_nothing(tmp_path: Path, sent: int) -> None:
    """Python puts the default handlers back while it exits: a signal then killed a finished
    command (exit -2 or -15 with nothing said, its output complete)."""
    out = tmp_path / "b.clip.json"
    arguments = ["bake", str(BVH), "--fps", "30", "--out", str(out)]
    done = run_signalled("import sys\n", sent, arguments, AFTER_THE_COMMAND)
    assert (done.returncode, done.stderr) == (0, "") and out.stat().st_size > 100


@pytest.mark.parametrize(
    ("command", "module", "outputs"),
    [
        (["bake", "--fps", "30", "--out", "b.clip.json"], "player.atomic_write", ["b.clip.json"]),
        (["fit", "--out", "f.clip.json", "--plot", "f.png"], "player.atomic_write", ["f.clip.json", "f.png"]),
        (["plot", "--out", "p.png"], "player.atomic_write", ["p.png"]),
        (
            ["render", "--frames", "0:3", "--size", "32x24", "--quiet", "--out", "r.mp4"],
            "player.rendering.output",
            ["r.mp4"],
        ),
    ],
)
@pytest.mark.parametrize("sent", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_as_the_last_output_is_published_finishes_the_command(
    tmp_path: Path, command: list[str], module: str, outputs: list[str], sent: int
) -> None:
    """A signal right after an output's rename was reported (130/143) with the output left
    in place (fit: its plot not written). Once the last output is in, the command is done."""
    arguments = [command[0], str(BVH), *command[1:]]
    arguments = [str(tmp_path / a) if a in outputs else a for a in arguments]
    done = run_signalled(AT_FIRST_CALL, sent, arguments, module=module, path="publish", after=True)
    assert (done.returncode, done.stderr) == (0, ""), done.stderr
    assert listing(tmp_path) == sorted(outputs)


# Bad arguments -----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "name",
    [
        "{0.__class__}.png",
        "{0.__class__.__init__.__globals__}.png",
        "{[0]}.png",
        "{name}.png",
        "{1}.png",
        "f_{}_{}.png",
        "f_{:s}.png",
        "f_{:c}.png",
        "f_{:f}.png",
        "f_{:n}.png",
        "f_{!r}.png",
        "f_{:{}}.png",
        "f_{:5d}.png",
        "f_{:/>5}.png",
        "f_{.png",
        "f_}.png",
        "f{{x}}.png",
        "shot_{}/frame.png",
        "f.png{}",
        "f_{}.mp4",
        "f_{}.gif",
    ],
)
def test_bad_patterns(tmp_path: Path, name: str) -> None:
    with pytest.raises(InvalidArgumentError):
        open_sink(tmp_path / name, 30, 3)
    assert listing(tmp_path) == []


@pytest.mark.parametrize("name", ["clip.avi", "frame.jpg", "noextension", "", "folder/"])
def test_unsupported_forms(tmp_path: Path, name: str) -> None:
    with pytest.raises(InvalidArgumentError, match=r"PNG pattern .*\.mp4.*\.gif"):
        open_sink(str(tmp_path / name) if name else name, 30, 3)


@pytest.mark.parametrize("fps", [0, -1, float("nan"), float("inf"), "30", True])
def test_bad_fps(tmp_path: Path, fps: object) -> None:
    with pytest.raises(InvalidArgumentError, match="fps"):
        open_sink(tmp_path / "a.gif", fps, 3)  # type: ignore[arg-type]


@pytest.mark.parametrize("count", [0, -2, 2.0, True])
def test_bad_frame_count(tmp_path: Path, count: object) -> None:
    with pytest.raises(InvalidArgumentError, match="frame_count"):
        open_sink(tmp_path / "a.gif", 30, count)  # type: ignore[arg-type]


@pytest.mark.parametrize("name", ["f_{}.png", "clip.mp4", "anim.gif"])
def test_bad_frames(tmp_path: Path, name: str) -> None:
    good = frames(2)
    with open_sink(tmp_path / name, 30, 2) as sink:
        sink.write(good[0])
        bad = [
            good[1].astype(np.float32),  # wrong dtype
            good[1].astype(np.uint16),
            frames(1, 48, 66)[0],  # another size
            frames(1, 50, 64)[0],
            good[1][..., :2].copy(),  # not three channels
            np.zeros((48, 64, 4), np.uint8),
            good[1][..., 0].copy(),  # not (H, W, 3)
            good[1].tolist(),  # not an array
        ]
        for frame in bad:
            with pytest.raises(InvalidArgumentError) as caught:
                sink.write(frame)  # type: ignore[arg-type]
            assert caught.value.field == "frame"
        sink.write(good[1])  # a refused frame changes nothing
        with pytest.raises(InvalidArgumentError, match="more frames"):
            sink.write(good[1])
    assert sink.frames_written == 2
    assert len(sink.paths) == (2 if name.endswith(".png") else 1)


def test_empty_frame_refused(tmp_path: Path) -> None:
    with open_sink(tmp_path / "s.png", 30, 1) as sink:
        with pytest.raises(InvalidArgumentError, match="shape"):
            sink.write(np.zeros((0, 4, 3), np.uint8))
        sink.write(frames(1)[0])


@pytest.mark.parametrize(
    ("name", "fps", "reason"),
    [
        (
            "slow.gif",
            0.0015,
            "a GIF frame lasts at most 655.35 s",
        ),  # before: Pillow's OverflowError at the end
        ("tiny.gif", 5e-324, "a GIF frame lasts at most 655.35 s"),  # 100 / fps is inf
        ("slow.mp4", 1e-7, "MP4 frame rates run from 0.001 to 100000 fps"),  # before: six lines of ffmpeg
        ("fast.mp4", 1e300, "MP4 frame rates run from"),
    ],
)
def test_frame_rates_a_format_cannot_hold_are_refused_up_front(
    tmp_path: Path, name: str, fps: float, reason: str
) -> None:
    with pytest.raises(InvalidArgumentError, match=reason) as caught:
        open_sink(tmp_path / name, fps, 3)
    assert caught.value.field == "fps" and not list(tmp_path.iterdir())


def test_slow_gifs_are_written_or_refused_whole(tmp_path: Path) -> None:
    with open_sink(tmp_path / "slow.gif", 0.002, 2) as sink:  # 500 s a frame
        for value in (0, 255):
            sink.write(np.full((4, 4, 3), value, dtype=np.uint8))
    with Image.open(tmp_path / "slow.gif") as gif:
        assert gif.info["duration"] == 500_000  # in ms
    # Pillow merges identical frames in a row: two of 500 s make one frame too long to hold,
    # refused as the second is written (it was refused once all were rendered).
    refused = pytest.raises(
        InvalidArgumentError, match=r"identical frames in a row \(up to frame 1\) last longer"
    )
    written = []
    with refused, open_sink(tmp_path / "still.gif", 0.002, 3) as sink:
        for index in range(3):
            sink.write(np.zeros((4, 4, 3), dtype=np.uint8))
            written.append(index)
    assert written == [0]
    assert sorted(path.name for path in tmp_path.iterdir()) == ["slow.gif"]  # nothing half-written


def test_a_gif_counts_the_frames_it_holds(tmp_path: Path) -> None:
    """Pillow stores identical frames in a row as one longer frame: ``gif_frames`` says how
    many the file holds (the command reported 30 frames for a GIF of 1)."""
    images = frames(3)
    sequence = [images[0], images[0], images[1], images[1], images[1], images[2], images[0]]
    sink = render(tmp_path / "runs.gif", sequence, fps=10)
    pixels, durations, _ = read_gif(tmp_path / "runs.gif")
    assert sink.gif_frames == len(pixels) == 4
    assert durations == [200, 300, 100, 100]
