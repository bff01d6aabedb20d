"""Where rendered frames go: a PNG sequence, a single PNG still, an MP4 (H.264) or a GIF.

``open_sink(out, fps, frame_count)`` picks the form from the output name and returns a
``FrameSink``; frames are (H, W, 3) uint8 arrays, top row first. Every file is written to a
hidden temporary file in its own folder and renamed into place only when complete (a PNG per
frame, an MP4 or GIF at ``close``), so an interrupted render leaves no half-written file.

- Existing files are refused unless ``force=True`` (for a PNG sequence every name is checked
  when the sink opens); a directory in the way, a folder that cannot be created or written
  raise ``InvalidArgumentError`` up front.
- PNG and GIF output is byte-identical for the same frames (same Pillow and zlib): no
  timestamps or other varying metadata. Frames already renamed into place stay when a PNG
  sequence is interrupted: each one is complete.
- MP4: libx264, yuv420p, CRF 18, preset ``medium``, a fixed thread count (x264's output
  depends on it, and the default follows the CPU count), BT.709 tagged, ``+bitexact`` muxing,
  ``+faststart``. With the same ffmpeg build (the one bundled with imageio-ffmpeg) the same
  frames give byte-identical files, on any number of cores. yuv420p needs an even width and
  height: an odd size is padded by repeating the last column / row, so such a video is one
  pixel wider or taller than the frames. An aborted MP4 lets ffmpeg finish the frames it
  holds (about a second at 720p) before its temporary file is deleted.
- GIF: each frame quantized to 256 colours by median cut (no dithering, so still areas do not
  shimmer), looping forever. GIF delays are whole 1/100 s: frame delays alternate (3, 4, 3, ...
  at 30 fps) so the total time follows ``fps``; every delay is at least 2/100 s, because
  viewers slow down shorter ones, so above 50 fps a GIF plays at 50 fps. Pillow merges a frame
  identical to the one before into it (the total time is kept). Frames stay in memory
  (1 byte a pixel) until ``close``.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import re
import string
import tempfile
import time
from collections.abc import Callable, Iterator
from contextlib import AbstractContextManager
from numbers import Real
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
from PIL import Image

from player import interrupts
from player.atomic_write import check_replaceable, create_temporary, output_path, publish
from player.errors import InvalidArgumentError, OutputExistsError, PlayerError

SUPPORTED_FORMS = (
    "a PNG pattern with one frame-number field (frames/frame_{:04d}.png or shot_{}.png), "
    "a single .png still (one frame), a .mp4 video or a .gif"
)
PNG_COMPRESS_LEVEL = 6
MP4_CRF = 18
MP4_PRESET = "medium"
MP4_THREADS = 4
GIF_MIN_DELAY_CS = 2
#: Longest GIF frame delay in 1/100 s (a 16-bit field).
GIF_MAX_DELAY_CS = 65535
#: Frame rates ffmpeg's raw-video input reads as given (it fails or misparses far outside).
MP4_FPS = (0.001, 100_000.0)
GIF_MAX_SIZE = 65535
#: The environment variable that sends ffmpeg's log to a file (``Mp4Sink._ffmpeg_report``).
FFREPORT = "FFREPORT"

_FIELD_TYPES = ("", "d", "x", "X", "o", "b")
_FIELD_TEXT = re.compile(r"[0-9A-Za-z_+\-,]+")


def open_sink(
    out: str | os.PathLike[str], fps: float, frame_count: int, force: bool = False, first_frame: int = 0
) -> FrameSink:
    """Open the sink that ``out`` names (see ``SUPPORTED_FORMS``) for ``frame_count`` frames at ``fps``.

    Checks the name, the folder and existing files now, so a render fails before it starts. A PNG
    pattern numbers its files from ``first_frame`` (the number of the first frame rendered).
    """
    text = os.fspath(output_path(out))
    fps = _check_fps(fps)
    frame_count = _check_frame_count(frame_count)
    if not isinstance(force, bool):
        raise InvalidArgumentError("force must be True or False", field="force")
    if isinstance(first_frame, bool) or not isinstance(first_frame, int) or first_frame < 0:
        raise InvalidArgumentError(
            f"first_frame must be a whole number >= 0, got {first_frame!r}", field="first_frame"
        )
    if not text:
        raise InvalidArgumentError(f"the output name is empty; give {SUPPORTED_FORMS}", field="out")
    pattern = _parse_pattern(text)
    if pattern is not None:
        prefix, spec, suffix = pattern
        return PngSink(
            lambda i: Path(prefix + _format_field(first_frame + i, spec, text) + suffix),
            fps,
            frame_count,
            force,
            first_frame,
        )
    extension = Path(text).suffix.lower()
    if extension == ".png":
        if frame_count != 1:
            raise InvalidArgumentError(
                f"{text}: a single PNG holds one frame, not {frame_count}; use a pattern with a "
                f"frame-number field such as {Path(text).stem}_{{:04d}}.png",
                field="out",
            )
        return PngSink(lambda i: Path(text), fps, frame_count, force)
    if extension == ".mp4":
        return Mp4Sink(Path(text), fps, frame_count, force, first_frame)
    if extension == ".gif":
        return GifSink(Path(text), fps, frame_count, force, first_frame)
    raise InvalidArgumentError(f"{text}: unsupported output; give {SUPPORTED_FORMS}", field="out")


class FrameSink:
    """Receives frames one by one and writes them safely; use it as a context manager.

    Leaving the ``with`` block normally closes (finishes) the output; leaving it through any
    exception, KeyboardInterrupt included, aborts: temporary files are removed.
    """

    _closed = True  # until every check has passed there is nothing to clean up

    def __init__(self, folder: Path, fps: float, frame_count: int, force: bool, first_frame: int = 0) -> None:
        #: The number of the first frame written (``open_sink``'s ``first_frame``): messages
        #: about a frame name it as the command line numbers it.
        self.first_frame = first_frame
        self.fps = fps
        self.frame_count = frame_count
        self.force = force
        self._paths: list[Path] = []
        self._shape: tuple[int, ...] | None = None
        self._written = 0
        self._temporaries: set[Path] = set()
        self._created_folders = _make_folder(folder)
        self._closed = False
        try:
            self._open()
        except BaseException:
            self.abort()
            raise

    @property
    def paths(self) -> tuple[Path, ...]:
        """The files written and renamed into place so far (an MP4 or GIF only after ``close``)."""
        return tuple(self._paths)

    @property
    def frames_written(self) -> int:
        """How many frames ``write`` has accepted."""
        return self._written

    @property
    def closed(self) -> bool:
        """Whether the sink was closed or aborted (it takes no more frames)."""
        return self._closed

    def write(self, frame: np.ndarray) -> None:
        """Check ``frame`` ((H, W, 3) uint8, the same size as the first) and write or queue it."""
        if self._closed:
            raise InvalidArgumentError("the frame sink is closed", field="frame")
        if self._written >= self.frame_count:
            raise InvalidArgumentError(
                f"more frames than the {self.frame_count} announced to the sink", field="frame"
            )
        frame = _check_frame(frame, self._shape, self._written)
        self._check_size(frame.shape)
        self._write(frame, self._written)
        self._shape = frame.shape
        self._written += 1

    def close(self, commit: Callable[[], AbstractContextManager[None]] = interrupts.held) -> None:
        """Finish the output (rename MP4/GIF into place); on failure clean up and raise. The
        rename runs inside ``commit()``: by default ``interrupts.held``, so a signal waits until
        the file is in place (the command line gives ``interrupts.final``: then it is done)."""
        if self._closed:
            return
        if self._written == 0:
            self.abort()
            raise InvalidArgumentError("no frames were written; nothing to save", field="frame")
        try:
            self._finish(commit)
        except BaseException:
            self.abort()
            raise
        self._closed = True

    def abort(self) -> None:
        """Stop without finishing: remove temporary files and folders this sink created empty."""
        if self._closed:
            return
        self._closed = True
        try:
            self._discard()
        finally:
            for path in list(self._temporaries):
                _remove(path)
            self._temporaries.clear()
            for folder in reversed(self._created_folders):
                try:
                    folder.rmdir()
                except OSError:
                    break

    def __enter__(self) -> FrameSink:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()

    def __del__(self) -> None:
        with contextlib.suppress(Exception):  # a finalizer must not raise
            self.abort()

    # The forms fill these in.
    def _open(self) -> None:
        """Create what the form needs once the folder exists (fails early when it is not writable)."""

    def _check_size(self, shape: tuple[int, ...]) -> None:
        """Refuse a frame size the form cannot hold."""

    def _write(self, frame: np.ndarray, index: int) -> None:
        raise NotImplementedError

    def _finish(self, commit: Callable[[], AbstractContextManager[None]]) -> None:
        """Complete the output once every frame is in (its rename inside ``commit()``)."""

    def _discard(self) -> None:
        """Stop any work in progress before the temporaries are removed."""

    def _temporary(self, target: Path) -> tuple[int, Path]:
        """Create an empty hidden file beside ``target`` (normal permissions) and track it; an
        interrupt waits until it is tracked (``interrupts.held``), so ``abort`` removes it."""
        handle = None
        try:
            with interrupts.held():
                handle, path = _create_temporary(target)
                self._temporaries.add(path)
        except BaseException:
            if handle is not None:  # the interrupt, raised once the file was tracked
                os.close(handle)
            raise
        return handle, path

    def _publish(self, temporary: Path, target: Path) -> None:
        """Rename a complete temporary file onto ``target`` (checking it again without ``force``)."""
        try:
            publish(temporary, target, replace=self.force)  # checked again: it may have appeared
        except OutputExistsError:
            raise OutputExistsError(f"{target} appeared while rendering") from None
        except OSError as error:
            raise _write_error(target, error) from error
        self._temporaries.discard(temporary)
        self._paths.append(target)


class PngSink(FrameSink):
    """A PNG per frame (a sequence from a pattern, or one still), each renamed into place when written."""

    def __init__(
        self, name_of: Callable[[int], Path], fps: float, frame_count: int, force: bool, first_frame: int = 0
    ) -> None:
        self.name_of = name_of
        first = name_of(0)
        existing = 0
        numbered: dict[Path, int] = {}
        for index in range(frame_count):  # every name up front: fail before rendering anything
            target = first if index == 0 else name_of(index)
            _check_name(target)
            if numbered.setdefault(target, index) != index:  # e.g. {:0<2}: frames 1 and 10 give 10
                raise InvalidArgumentError(
                    f"{target}: the pattern gives frames {first_frame + numbered[target]} and "
                    f"{first_frame + index} the same name; use a zero-padded field such as {{:04d}}",
                    field="out",
                )
            if not force and os.path.lexists(target):
                if not existing:
                    first_existing = target
                existing += 1
        if existing:
            more = f" (and {existing - 1} more of the {frame_count} frames)" if existing > 1 else ""
            raise OutputExistsError(f"{first_existing} exists{more}")
        self._first = first
        super().__init__(first.parent, fps, frame_count, force, first_frame)

    def _open(self) -> None:
        handle, probe = self._temporary(self._first)  # fail now if the folder is not writable
        os.close(handle)
        _remove(probe)
        self._temporaries.discard(probe)

    def _write(self, frame: np.ndarray, index: int) -> None:
        target = self.name_of(index)
        handle, temporary = self._temporary(target)
        try:
            with os.fdopen(handle, "wb") as stream:
                Image.fromarray(frame).save(stream, format="PNG", compress_level=PNG_COMPRESS_LEVEL)
        except OSError as error:
            _remove(temporary)
            self._temporaries.discard(temporary)
            raise _write_error(target, error) from error
        self._publish(temporary, target)


class Mp4Sink(FrameSink):
    """An H.264 MP4 through imageio-ffmpeg, encoded while frames arrive, renamed into place at close."""

    def __init__(self, target: Path, fps: float, frame_count: int, force: bool, first_frame: int = 0) -> None:
        self._encoder: Any = None
        self._log: Path | None = None  # ffmpeg's errors, read for the reason it failed
        try:
            import imageio_ffmpeg
        except ImportError as error:
            raise PlayerError("MP4 output needs imageio-ffmpeg: pip install imageio-ffmpeg") from error
        try:
            imageio_ffmpeg.get_ffmpeg_exe()
        except RuntimeError as error:
            raise PlayerError(
                f"MP4 output needs ffmpeg, which imageio-ffmpeg cannot find: {error}"
            ) from error
        self._write_frames = imageio_ffmpeg.write_frames
        self.target = target
        if not MP4_FPS[0] <= fps <= MP4_FPS[1]:  # ffmpeg cannot parse rates far outside (and prints)
            raise InvalidArgumentError(
                f"{target}: MP4 frame rates run from {MP4_FPS[0]:g} to {MP4_FPS[1]:g} fps, not {fps:g}",
                field="fps",
            )
        _check_target(target, force)
        super().__init__(target.parent, fps, frame_count, force, first_frame)

    def _open(self) -> None:
        handle, self._file = self._temporary(self.target)
        os.close(handle)

    def _write(self, frame: np.ndarray, index: int) -> None:
        height, width = frame.shape[:2]
        if height % 2 or width % 2:  # yuv420p needs even sizes: repeat the last row / column
            frame = np.pad(frame, ((0, height % 2), (0, width % 2), (0, 0)), mode="edge")
        if self._encoder is None:
            self._start(frame.shape[1], frame.shape[0])
        try:
            # Sent whole (``interrupts.held``): a SIGTERM halfway through a frame left ffmpeg
            # with part of one, and it printed two lines of complaint beside the command's one.
            with interrupts.held():
                self._encoder.send(frame.tobytes())
        except OSError as error:
            # imageio-ffmpeg's error holds the whole ffmpeg command over many lines: the reason
            # is ffmpeg's own first complaint (a full disk), else the pipe's
            reason = self._ffmpeg_said() or error.strerror or "it exited"
            raise PlayerError(
                f"cannot write {self.target}: ffmpeg stopped while encoding frame "
                f"{self.first_frame + index} ({reason})"
            ) from error

    def _start(self, width: int, height: int) -> None:
        """Start ffmpeg for frames of this size. Held whole (``interrupts.held``): a Ctrl-C inside
        ``subprocess.Popen`` left ffmpeg running unwatched, and it wrote the temporary file anew
        after the sink had removed it."""
        with interrupts.held(), self._ffmpeg_report() as log_level:
            self._encoder = self._write_frames(
                str(self._file),
                (width, height),
                pix_fmt_in="rgb24",
                pix_fmt_out="yuv420p",
                fps=self.fps,
                quality=None,
                codec="libx264",
                macro_block_size=1,
                ffmpeg_log_level=log_level,
                output_params=_mp4_parameters(),
            )
            self._encoder.send(None)

    @contextlib.contextmanager
    def _ffmpeg_report(self) -> Iterator[str]:
        """While ffmpeg starts, have it write its errors to a temporary file instead of standard
        error (yields the log level for ``-v``): its complaints (seven lines on a full disk) went
        to the terminal beside the command's one line; the reason is read from that file. ffmpeg
        takes the file from ``FFREPORT`` in its environment (imageio-ffmpeg gives it no other
        way in); where no temporary file can be made, it keeps writing to standard error."""
        try:
            handle, name = tempfile.mkstemp(prefix="player-ffmpeg-", suffix=".log")
        except OSError:
            yield "error"
            return
        os.close(handle)
        self._log = Path(name)
        escaped = name.replace("\\", "\\\\").replace(":", "\\:").replace("'", "\\'").replace("%", "%%")
        before = os.environ.get(FFREPORT)
        os.environ[FFREPORT] = f"file={escaped}:level=16"  # AV_LOG_ERROR
        try:
            yield "quiet"
        finally:
            if before is None:
                os.environ.pop(FFREPORT, None)
            else:
                os.environ[FFREPORT] = before

    def _ffmpeg_said(self) -> str:
        """ffmpeg's first complaint (the cause; the rest follow from it), without its
        ``[muxer @ 0x...]`` prefix; "" if it said nothing. The report begins with its command."""
        if self._log is None:
            return ""
        try:
            with open(self._log, "rb") as stream:
                lines = stream.read(16384).decode("utf-8", "replace").splitlines()
        except OSError:
            return ""
        if lines and lines[0].startswith("Command line:"):
            lines = lines[2:]
        said = next((line.strip() for line in lines if line.strip()), "")
        return re.sub(r"^(\[[^\]]*\]\s*)+", "", said)

    def _close_log(self) -> None:
        log, self._log = self._log, None
        if log is not None:
            with contextlib.suppress(OSError):
                log.unlink()

    def _finish(self, commit: Callable[[], AbstractContextManager[None]]) -> None:
        encoder, self._encoder = self._encoder, None
        encoder.close()  # waits for ffmpeg to write the rest
        if self._file.stat().st_size == 0:
            said = self._ffmpeg_said()
            reason = f" ({said})" if said else ""
            raise PlayerError(f"cannot write {self.target}: ffmpeg wrote nothing{reason}")
        # imageio-ffmpeg does not report how ffmpeg exited: one that failed (a full disk, a
        # file size limit) left a truncated file without its index, which was published with
        # exit 0. The file must hold every frame sent, in boxes that fill it exactly.
        stored = mp4_frame_count(self._file)
        if stored != self._written:
            held = "no readable video" if stored is None else f"{stored} of the {self._written} frames"
            reason = self._ffmpeg_said() or "is the disk full?"
            raise PlayerError(
                f"cannot write {self.target}: ffmpeg did not finish the file (it holds {held}; {reason})"
            )
        self._close_log()
        with commit():
            self._publish(self._file, self.target)

    def _discard(self) -> None:
        encoder, self._encoder = self._encoder, None
        if encoder is not None:
            # Let ffmpeg finish the few frames it holds (a second or two) and exit; killing it
            # instead would leave the process unreaped. The file is deleted afterwards.
            # Interrupted before its first frame, imageio-ffmpeg would warn that the video is
            # invalid: it is being deleted, and the command says why in its one line.
            imageio_ffmpeg = logging.getLogger("imageio_ffmpeg")
            was_disabled, imageio_ffmpeg.disabled = imageio_ffmpeg.disabled, True
            try:
                with contextlib.suppress(Exception):
                    encoder.close()
            finally:
                imageio_ffmpeg.disabled = was_disabled
        self._close_log()


class GifSink(FrameSink):
    """An animated GIF through Pillow, looping forever; frames are quantized as they arrive.

    Pillow stores identical frames in a row as one frame lasting as long as they do together
    (the picture is the same); ``gif_frames`` counts the frames the file holds, and a run of
    identical frames longer than one GIF frame can last (655.35 s) is refused as soon as it is
    rendered, not after the whole sequence.
    """

    def __init__(self, target: Path, fps: float, frame_count: int, force: bool, first_frame: int = 0) -> None:
        self.target = target
        if not 100.0 / fps < GIF_MAX_DELAY_CS - 1:  # a frame's 16-bit delay (rounded totals add 1)
            raise InvalidArgumentError(
                f"{target}: a GIF frame lasts at most {GIF_MAX_DELAY_CS / 100:g} s, so its frame rate "
                f"must be at least {100 / (GIF_MAX_DELAY_CS - 1):.4g} fps, not {fps:g}",
                field="fps",
            )
        self._frames: list[Image.Image] = []
        #: Frames the GIF holds so far (identical frames in a row are one).
        self.gif_frames = 0
        self._run_delay = 0  # the current run of identical frames, in 1/100 s
        _check_target(target, force)
        super().__init__(target.parent, fps, frame_count, force, first_frame)

    def _open(self) -> None:
        handle, self._file = self._temporary(self.target)
        os.close(handle)

    def _check_size(self, shape: tuple[int, ...]) -> None:
        if shape[0] > GIF_MAX_SIZE or shape[1] > GIF_MAX_SIZE:
            raise InvalidArgumentError(
                f"a GIF is at most {GIF_MAX_SIZE} pixels a side, not {shape[1]}×{shape[0]}", field="frame"
            )

    def _write(self, frame: np.ndarray, index: int) -> None:
        image = Image.fromarray(frame).quantize(colors=256, method=Image.Quantize.MEDIANCUT)
        delay = gif_delay(index, self.fps)
        if self._frames and _same_gif_picture(self._frames[-1], image):
            self._run_delay += delay
            if self._run_delay > GIF_MAX_DELAY_CS:
                raise InvalidArgumentError(
                    f"{self.target}: identical frames in a row (up to frame {self.first_frame + index}) "
                    "last longer at "
                    f"{self.fps:g} fps than the {GIF_MAX_DELAY_CS / 100:g} s one GIF frame can hold; "
                    "raise the frame rate or write an MP4",
                    field="fps",
                )
        else:
            self.gif_frames += 1
            self._run_delay = delay
        self._frames.append(image)

    def _finish(self, commit: Callable[[], AbstractContextManager[None]]) -> None:
        first, *rest = self._frames
        try:
            with open(self._file, "wb") as stream:
                first.save(
                    stream,
                    format="GIF",
                    save_all=True,
                    append_images=rest,
                    duration=[cs * 10 for cs in gif_delays(len(self._frames), self.fps)],
                    loop=0,
                )
        except OSError as error:
            raise _write_error(self.target, error) from error
        self._frames.clear()
        with commit():
            self._publish(self._file, self.target)

    def _discard(self) -> None:
        self._frames.clear()


def _same_gif_picture(previous: Image.Image, image: Image.Image) -> bool:
    """True where Pillow's GIF writer merges ``image`` into the frame before: the same palette
    and pixels, or other palettes giving the same colours."""
    if bytes(previous.getpalette() or b"") == bytes(image.getpalette() or b""):
        return previous.tobytes() == image.tobytes()
    return previous.convert("RGBA").tobytes() == image.convert("RGBA").tobytes()


def gif_delays(count: int, fps: float) -> list[int]:
    """Per-frame GIF delays in 1/100 s whose running total follows ``fps`` (each at least 2)."""
    return [gif_delay(index, fps) for index in range(count)]


def gif_delay(index: int, fps: float) -> int:
    """Frame ``index``'s GIF delay in 1/100 s (see ``gif_delays``)."""
    return max(GIF_MIN_DELAY_CS, round(100 * (index + 1) / fps) - round(100 * index / fps))


#: MP4 boxes that hold other boxes, on the way from ``moov`` to the sample sizes (``stsz``).
_MP4_CONTAINERS = (b"moov", b"trak", b"mdia", b"minf", b"stbl")


def mp4_frame_count(path: Path) -> int | None:
    """The number of video samples in the MP4 at ``path`` (one track), or None where the file is
    not a complete MP4: its top-level boxes must fill it exactly and ``moov`` must index the
    samples. Reads only the box headers and ``moov``, not the video data."""
    try:
        with open(path, "rb") as stream:
            size = os.fstat(stream.fileno()).st_size
            offset, moov = 0, None
            while offset < size:
                stream.seek(offset)
                box = _mp4_box(stream.read(16), size - offset)
                if box is None:
                    return None
                length, kind, start = box
                if kind == b"moov":
                    stream.seek(offset + start)
                    moov = stream.read(length - start)
                offset += length
    except OSError:
        return None
    if moov is None:
        return None
    return _mp4_samples(moov)


def _mp4_box(header: bytes, room: int) -> tuple[int, bytes, int] | None:
    """Length, kind and header size of the MP4 box whose first (up to 16) bytes are ``header``
    (a 64-bit length where the 32-bit one is 1), or None where it is cut short or its length
    does not fit in the ``room`` bytes left."""
    if len(header) < 8:
        return None
    length, kind, start = int.from_bytes(header[:4], "big"), header[4:8], 8
    if length == 1:
        if len(header) < 16:
            return None
        length, start = int.from_bytes(header[8:16], "big"), 16
    if length < start or length > room:
        return None
    return length, kind, start


def _mp4_samples(data: bytes) -> int | None:
    """The sample count of the first ``stsz`` box among the boxes ``data`` holds (searching the
    boxes on the way to it, ``_MP4_CONTAINERS``), or None."""
    offset = 0
    while offset < len(data):
        box = _mp4_box(data[offset : offset + 16], len(data) - offset)
        if box is None:
            return None
        length, kind, start = box
        body = data[offset + start : offset + length]
        if kind == b"stsz" and len(body) >= 12:
            return int.from_bytes(body[8:12], "big")
        if kind in _MP4_CONTAINERS:
            found = _mp4_samples(body)
            if found is not None:
                return found
        offset += length
    return None


def _mp4_parameters() -> list[str]:
    """ffmpeg output options for a stable, widely playable H.264 MP4."""
    color = "scale=out_color_matrix=bt709:out_range=tv,"
    color += "setparams=colorspace=bt709:color_primaries=bt709:color_trc=bt709:range=tv"
    return [
        "-f", "mp4",
        "-crf", str(MP4_CRF),
        "-preset", MP4_PRESET,
        "-threads", str(MP4_THREADS),
        "-vf", color,
        "-fflags", "+bitexact",
        "-flags:v", "+bitexact",
        "-movflags", "+faststart",
    ]  # fmt: skip


def _parse_pattern(text: str) -> tuple[str, str, str] | None:
    """Split a PNG pattern into (prefix, format spec, suffix), or None for a name without braces.

    The field is formatted with ``format(int, spec)`` only, never ``str.format`` on the
    pattern, and must be one positional int field in the file name: ``{}`` or ``{:04d}``.
    """
    if "{" not in text and "}" not in text:
        return None
    try:
        parts = list(string.Formatter().parse(text))
    except ValueError as error:
        raise InvalidArgumentError(
            f"{text}: bad braces in the output pattern ({error})", field="out"
        ) from error
    fields = [i for i, part in enumerate(parts) if part[1] is not None]
    if not fields:
        raise InvalidArgumentError(
            f"{text}: braces belong only to a PNG pattern's frame-number field such as {{:04d}}", field="out"
        )
    if len(fields) != 1:
        raise InvalidArgumentError(
            f"{text}: the pattern has {len(fields)} fields; give exactly one, for the frame number",
            field="out",
        )
    index = fields[0]
    _, name, spec, conversion = parts[index]
    if name not in ("", "0"):
        raise InvalidArgumentError(
            f"{text}: the frame-number field must be positional ({{}} or {{:04d}}), not {{{name}}}",
            field="out",
        )
    if conversion is not None:
        raise InvalidArgumentError(f"{text}: the frame-number field takes no !{conversion}", field="out")
    spec = spec or ""
    if "{" in spec or "}" in spec:
        raise InvalidArgumentError(f"{text}: the frame-number field cannot hold another field", field="out")
    kind = spec[-1] if spec and (spec[-1].isalpha() or spec[-1] == "%") else ""
    if kind not in _FIELD_TYPES:
        raise InvalidArgumentError(
            f"{text}: the frame-number field must format an integer ({{}}, {{:d}}, {{:04d}}, x, X, o or b), "
            f"not {{:{spec}}}",
            field="out",
        )
    try:
        format(0, spec)
    except ValueError as error:
        raise InvalidArgumentError(
            f"{text}: {{:{spec}}} does not format a frame number ({error})", field="out"
        ) from error
    prefix = "".join(part[0] for part in parts[: index + 1])
    suffix = "".join(part[0] for part in parts[index + 1 :])
    separators = {"/", os.sep, os.altsep or "/"}
    if any(separator in suffix for separator in separators):
        raise InvalidArgumentError(
            f"{text}: the frame-number field must be in the file name, not in a folder", field="out"
        )
    if not suffix.lower().endswith(".png"):
        raise InvalidArgumentError(
            f"{text}: a frame-number field is only for PNG sequences; the name must end in .png", field="out"
        )
    return prefix, spec, suffix


def _format_field(number: int, spec: str, pattern: str) -> str:
    """The frame number as the pattern's field writes it; only name-safe characters."""
    text = format(number, spec)
    if not _FIELD_TEXT.fullmatch(text):
        raise InvalidArgumentError(
            f"{pattern}: the frame-number field gives {text!r} for frame {number}; it may only "
            "give letters, digits, '_', '+', '-' and ','",
            field="out",
        )
    return text


def _check_fps(fps: float) -> float:
    """A finite, positive frame rate as a float."""
    if isinstance(fps, bool) or not isinstance(fps, Real) or not math.isfinite(fps) or fps <= 0:
        raise InvalidArgumentError(f"fps must be a finite number above 0, not {fps!r}", field="fps")
    return float(fps)


def _check_frame_count(frame_count: int) -> int:
    """A whole number of frames, at least one."""
    if isinstance(frame_count, bool) or not isinstance(frame_count, int | np.integer) or frame_count < 1:
        raise InvalidArgumentError(
            f"frame_count must be a whole number of at least 1, not {frame_count!r}", field="frame_count"
        )
    return int(frame_count)


def _check_frame(frame: np.ndarray, shape: tuple[int, ...] | None, index: int) -> np.ndarray:
    """A C-contiguous (H, W, 3) uint8 frame, the same shape as the first one."""
    if not isinstance(frame, np.ndarray):
        raise InvalidArgumentError(
            f"frame {index} must be a numpy array, not {type(frame).__name__}", field="frame", key=index
        )
    if frame.dtype != np.uint8:
        raise InvalidArgumentError(
            f"frame {index} must be uint8, not {frame.dtype}", field="frame", key=index
        )
    if frame.ndim != 3 or frame.shape[2] != 3 or frame.shape[0] < 1 or frame.shape[1] < 1:
        raise InvalidArgumentError(
            f"frame {index} must have shape (H, W, 3), not {frame.shape}", field="frame", key=index
        )
    if shape is not None and frame.shape != shape:
        raise InvalidArgumentError(
            f"frame {index} is {frame.shape[1]}×{frame.shape[0]}, but the first frame was "
            f"{shape[1]}×{shape[0]}; every frame must have the same size",
            field="frame",
            key=index,
        )
    return np.ascontiguousarray(frame)


def _check_name(target: Path) -> None:
    """Refuse an output name that no file can take: a directory, a device, FIFO or socket in
    the way (``check_replaceable``), or a name too long for the file system."""
    try:
        check_replaceable(target)
        directory = target.is_dir()  # also behind a symbolic link
    except OSError as error:
        directory = isinstance(error, IsADirectoryError)
        if not directory:
            raise _write_error(target, error) from None
    if directory:
        raise InvalidArgumentError(f"{target} is a directory; give a file name", field="out")


def _check_target(target: Path, force: bool) -> None:
    """Refuse a name no file can take (``_check_name``), or an existing file without ``force``."""
    _check_name(target)
    if os.path.lexists(target) and not force:
        raise OutputExistsError(f"{target} exists")


def _make_folder(folder: Path) -> list[Path]:
    """Create ``folder`` and any missing parents; return the ones created, outermost first."""
    missing = [path for path in _parents(folder) if not path.exists()]
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        blocking = next((path for path in _parents(folder) if path.exists() and not path.is_dir()), None)
        reason = f"{blocking} is not a folder" if blocking is not None else _reason(error)
        raise InvalidArgumentError(f"cannot create the folder {folder}: {reason}", field="out") from error
    return missing


def _parents(folder: Path) -> Iterator[Path]:
    """``folder`` and its parents, outermost first."""
    yield from reversed((folder, *folder.parents))


def _create_temporary(target: Path) -> tuple[int, Path]:
    """Open a new hidden file beside ``target`` with the permissions a normal file would get."""
    try:
        return create_temporary(target)
    except FileExistsError:
        raise InvalidArgumentError(f"cannot create a temporary file beside {target}", field="out") from None
    except OSError as error:
        raise _write_error(target, error) from error


def _remove(path: Path) -> None:
    """Delete a temporary file, retrying briefly where an exiting process still holds it open."""
    for attempt in range(20):
        try:
            path.unlink(missing_ok=True)
            return
        except PermissionError:
            if attempt == 19:
                raise
            time.sleep(0.05)


def _write_error(target: Path, error: OSError) -> InvalidArgumentError:
    """A clear error for a file that cannot be written (permission, a directory, a full disk)."""
    return InvalidArgumentError(f"cannot write {target}: {_reason(error)}", field="out")


def _reason(error: OSError) -> str:
    """The OS's words for an error, without the repeated file name."""
    return error.strerror or str(error)
